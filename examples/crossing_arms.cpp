// examples/crossing_arms.cpp — Fig. 1 of Ho & Komura 2009: crossed arms, interpolated in joint
// space (the forearms pass through each other) and in topology space (the writhe goes
// continuously from w_A to w_B = -w_A: the right arm swings out, the left forearm drops under
// it, the right forearm comes back over; nothing passes through anything).
//
//   crossing_arms                     the table and the RESULT line (well under a second)
//   crossing_arms --svg PATH          also a picture: a row of snapshots per motion
//   crossing_arms --frames PATH       also every frame as CSV "frame,chain,point,x,y,z"
//   crossing_arms --quiet             only the RESULT line
//
// The body (metres, radians, x forward, y to the left, z up): a fixed torso chain pelvis ->
// chest -> neck -> head top (3 segments), and two arms, each shoulder (gimbal: yaw, pitch,
// twist) -> elbow (revolute) -> wrist (universal) -> hand tip, i.e. 3 segments and 6
// coordinates per arm, 12 in all; the right arm mirrors the left. Keyframe A: both forearms
// across the chest, the left one above the right, 0.12 m apart (left over right); keyframe B: the
// mirror image (right over left). The two keyframes are mirror images, so w_B = -w_A.
//
//   joint motion     interpolate_joints(q_A, q_B, f / 119), f = 0 .. 119 (120 frames); halfway
//                    the forearms are at the same height where they cross: they pass through.
//   topology motion  track_keyframes: 120 steps of eq. (9) (TopologyStep) whose left-right pair
//                    target follows interpolate_coordinates(c_A, c_B, t) (writhe linear from w_A
//                    to w_B, density the short way, centre linear) as eq. (4)'s matrix corrected
//                    by the keyframes' own residuals (KeyframeTrackingOptions::keyframe_matrices,
//                    so the target is T(q_A) at t = 0 and T(q_B) at t = 1); tracking weight 20,
//                    penetration bound s = 0.2 on the pair, guard pairs arm-torso, joint limits,
//                    trust region 0.05 rad, a soft pose pull towards q_B (weight t^2); then up
//                    to 60 settling steps at t = 1 until |q - q_B|_inf <= 1e-4, then the snap to
//                    q_B (track_keyframe_segment's final q = q_end).
//
// Measured (Motion of examples/common/motion.hpp): penetrations = segment pairs (one per arm)
// whose GLI changes by more than 0.5 between consecutive frames, over every consecutive pair
// including the last (the snap); min distances between the arms over each motion; final_error
// = max(|w - w_B|, |density_difference(d, d_B)|, |c - c_B|_2) at the topology motion's last
// *stepped* frame (before the snap; the snapped frame is q_B itself, error 0); max_pose_gap =
// |q - q_B|_inf at that frame.
//
// --frames: frame f (0-based) holds chains 0 = left arm, 1 = right arm of the joint motion,
// 2 = left arm, 3 = right arm of the topology motion, 4 = the torso (4 points each). The joint
// motion has 120 frames; the topology motion 1 + steps + 1 (start, every step, the snap); the
// shorter one repeats its last frame.
//
// Last line: RESULT crossing_arms joint_penetrations=.. topology_penetrations=..
//            topology_min_distance=.. joint_min_distance=.. final_error=..
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/motion.hpp"
#include "common/sidecar.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/interpolate.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

using topocoords::TopologyCoordinates;
using Vec3 = Eigen::Vector3d;
using VecX = Eigen::VectorXd;
using Coords = TopologyCoordinates<double>;
namespace ex = topocoords_examples;

struct Body {
  topocoords::KinematicTree<double> tree;
  topocoords::PointChain<double> left, right, torso;
  topocoords::KinematicState<double> ks;

  /// Left arm, right arm, torso at q (3 x 4 each).
  std::vector<Eigen::Matrix3Xd> points(const VecX& q) {
    topocoords::forward_kinematics_into(tree, q, ks);
    return {topocoords::chain_points(ks, left), topocoords::chain_points(ks, right),
            topocoords::chain_points(ks, torso)};
  }
  Coords coords(const VecX& q) {
    const auto P = points(q);
    return topocoords::topology_coordinates(topocoords::writhe_matrix(P[0], P[1]));
  }
};

Body make_body() {
  Body b;
  auto& t = b.tree;
  const int pelvis = t.add_fixed(topocoords::kRootLink, Vec3(0, 0, 1.0), "pelvis");
  const int chest = t.add_fixed(pelvis, Vec3(0, 0, 0.45), "chest");
  const int neck = t.add_fixed(chest, Vec3(0, 0, 0.12), "neck");
  const int head = t.add_fixed(neck, Vec3(0, 0, 0.25), "head_top");
  b.torso = topocoords::point_path(t, pelvis, head);
  for (int side = 0; side < 2; ++side) {
    const double m = side == 0 ? 1.0 : -1.0;  // mirror through the xz-plane: axial x, z flip
    const std::string p = side == 0 ? "l_" : "r_";
    Eigen::Matrix3d sh;
    sh.col(0) = Vec3(0, 0, m);   // yaw: + turns the arm outwards
    sh.col(1) = Vec3(0, 1, 0);   // pitch: + turns the arm down
    sh.col(2) = Vec3(m, 0, 0);   // twist about the upper arm
    const int shoulder = t.add_gimbal(chest, Vec3(0, 0.2 * m, 0), sh, p + "shoulder");
    const int elbow = t.add_revolute(shoulder, Vec3(0.30, 0, 0), Vec3(0, 0, -m), p + "elbow");
    const int wrist = t.add_universal(elbow, Vec3(0.27, 0, 0), Vec3(0, 0, -m), Vec3(0, 1, 0),
                                      p + "wrist");
    const int tip = t.add_fixed(wrist, Vec3(0.09, 0, 0), p + "hand_tip");
    VecX lo(3), hi(3);
    lo << -1.2, -1.2, -1.0;
    hi << 1.2, 1.5, 1.0;
    t.set_limits(shoulder, lo, hi);
    VecX elo(1), ehi(1);
    elo << 0.0;
    ehi << 2.6;
    t.set_limits(elbow, elo, ehi);
    VecX wlo(2), whi(2);
    wlo << -1.0, -1.0;
    whi << 1.0, 1.0;
    t.set_limits(wrist, wlo, whi);
    (side == 0 ? b.left : b.right) = topocoords::point_path(t, shoulder, tip);
  }
  return b;
}

/// q of one arm pose: shoulder yaw, pitch, twist, elbow, wrist (2), left arm first.
VecX pose(double yaw_l, double pitch_l, double yaw_r, double pitch_r, double elbow) {
  VecX q = VecX::Zero(12);
  q.segment<6>(0) << yaw_l, pitch_l, 0, elbow, 0.15, 0;
  q.segment<6>(6) << yaw_r, pitch_r, 0, elbow, 0.15, 0;
  return q;
}

double coord_error(const Coords& a, const Coords& b) {
  return std::max({std::abs(a.writhe - b.writhe),
                   std::abs(topocoords::density_difference(a.density, b.density)),
                   (a.center - b.center).norm()});
}

std::string fmt_coords(const Coords& c) {
  char buf[80];
  std::snprintf(buf, sizeof buf, "%+7.3f %+6.3f (%+5.2f,%+5.2f)", c.writhe, c.density,
                c.center(0), c.center(1));
  return buf;
}

/// The topology-space motion from q_A to q_B: frame 0 = q_A, one frame per step, the snap to q_B.
struct TopologyRun {
  ex::Motion motion;
  topocoords::SegmentResult<double> segment;
  VecX q_last_step;           // after the last step, before the snap
  std::vector<double> target_w;  // per frame, the interpolated target writhe
  double max_penetration_excess = 0;
};

/// corrected: track_keyframes with the keyframes' own matrices and settling steps (the
/// example's motion); otherwise track_keyframe_segment's behaviour (eq. (4) targets of the
/// interpolated coordinates, no settling steps).
TopologyRun run_topology(Body& body, const VecX& qA, const VecX& qB, bool corrected) {
  const Eigen::Index nq = body.tree.num_coordinates();
  const Coords cA = body.coords(qA), cB = body.coords(qB);
  topocoords::TopologyStep<double> step(nq);
  const int cl = step.add_chain(body.left.size(), body.left.coordinates());
  const int cr = step.add_chain(body.right.size(), body.right.coordinates());
  const int ct = step.add_constant_chain(body.torso.size());
  const int pair = step.add_pair_tracking(cl, cr, 20.0);
  step.add_guard_pair(cl, ct);
  step.add_guard_pair(cr, ct);
  const int pose_task = step.add_kinematic_rows(nq, topocoords::KinematicMode::Soft, 0.0);
  step.set_joint_limits(body.tree.lower_limits(), body.tree.upper_limits());
  step.settings().max_step = 0.05;
  auto load = [&](const VecX& q) {
    topocoords::forward_kinematics_into(body.tree, q, body.ks);
    step.set_chain(cl, topocoords::chain_points(body.ks, body.left),
                   topocoords::chain_jacobian_compact(body.tree, body.ks, body.left));
    step.set_chain(cr, topocoords::chain_points(body.ks, body.right),
                   topocoords::chain_jacobian_compact(body.tree, body.ks, body.right));
    step.set_chain_points(ct, topocoords::chain_points(body.ks, body.torso));
  };
  TopologyRun run;
  run.motion.add_frame(body.points(qA));
  run.target_w.push_back(cA.writhe);
  const int frames = 120;
  auto record = [&](int, int f, const VecX& q) {
    run.q_last_step = q;
    run.motion.add_frame(body.points(q));
    const double t = std::min(1.0, static_cast<double>(f) / frames);
    run.target_w.push_back(topocoords::interpolate_coordinates(cA, cB, t).writhe);
    run.max_penetration_excess = std::max(run.max_penetration_excess, step.report().penetration_excess);
  };
  // Without the correction: the defaults, i.e. exactly track_keyframe_segment (eq. (4)
  // targets, no settling steps), with the same weights.
  topocoords::KeyframeTrackingOptions<double> kopt;
  kopt.frames = frames;
  kopt.pose_task = pose_task;
  kopt.pose_weight = 1.0;
  if (corrected) {
    kopt.settle_frames = 60;
    kopt.settle_tolerance = 1e-4;
    const auto PA = body.points(qA), PB = body.points(qB);
    kopt.keyframe_matrices = {{topocoords::writhe_matrix(PA[0], PA[1])},
                              {topocoords::writhe_matrix(PB[0], PB[1])}};
  }
  const auto results = topocoords::track_keyframes(step, std::vector<int>{pair},
                                                   std::vector<VecX>{qA, qB}, {{cA}, {cB}}, load,
                                                   kopt, record);
  if (!results.empty()) run.segment = results.front();
  run.motion.add_frame(body.points(qB));  // the snap
  run.target_w.push_back(cB.writhe);
  return run;
}

}  // namespace

int main(int argc, char** argv) {
  const ex::Options opt =
      ex::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (opt.help) return 0;
  if (!opt.ok) return 2;
  const auto t_start = std::chrono::steady_clock::now();

  Body body = make_body();
  // Keyframe A: left forearm over the right (left upper arm pitched less down: higher hand).
  const VecX qA = pose(-0.3, 0.2, -0.3, 0.55, 1.0);
  const VecX qB = pose(-0.3, 0.55, -0.3, 0.2, 1.0);
  const Coords cA = body.coords(qA), cB = body.coords(qB);

  // ---- joint-space motion ----
  const int joint_frames = 120;
  ex::Motion joint;
  for (int f = 0; f < joint_frames; ++f) {
    const double t = static_cast<double>(f) / (joint_frames - 1);
    joint.add_frame(body.points(topocoords::interpolate_joints(qA, qB, t)));
  }

  // ---- topology-space motion ----
  const TopologyRun run = run_topology(body, qA, qB, true);
  // For comparison: track_keyframe_segment's behaviour (eq. (4) targets of the interpolated
  // coordinates, no settling steps), whose final snap to q_B jumps max_pose_gap.
  const TopologyRun plain = run_topology(body, qA, qB, false);
  const ex::Motion& topo = run.motion;
  const auto& seg = run.segment;
  const double max_penetration_excess = run.max_penetration_excess;
  double max_track_w = 0;
  for (std::size_t f = 0; f < topo.frames(); ++f) {
    const double w = topocoords::writhe(topo.chain(f, 0), topo.chain(f, 1));
    max_track_w = std::max(max_track_w, std::abs(w - run.target_w[f]));
  }

  // ---- measurements ----
  const int joint_pen = joint.count_penetrations(0, 1);
  const int topo_pen = topo.count_penetrations(0, 1);
  const int topo_torso_pen = topo.count_penetrations({{0, 2}, {1, 2}});
  const int joint_torso_pen = joint.count_penetrations({{0, 2}, {1, 2}});
  const double joint_dist = joint.min_distance(0, 1);
  const double topo_dist = topo.min_distance(0, 1);
  const Coords c_last = body.coords(run.q_last_step);
  const double final_error = coord_error(c_last, cB);
  const double max_T_A =
      topocoords::writhe_matrix(body.points(qA)[0], body.points(qA)[1]).cwiseAbs().maxCoeff();
  const double plain_error = coord_error(body.coords(plain.q_last_step), cB);
  const int plain_pen = plain.motion.count_penetrations(0, 1);
  // Largest writhe change between consecutive frames (continuity of the twist).
  auto max_w_jump = [](const ex::Motion& m) {
    double j = 0;
    for (std::size_t f = 1; f < m.frames(); ++f)
      j = std::max(j, std::abs(topocoords::writhe(m.chain(f, 0), m.chain(f, 1)) -
                               topocoords::writhe(m.chain(f - 1, 0), m.chain(f - 1, 1))));
    return j;
  };
  const double joint_jump = max_w_jump(joint), topo_jump = max_w_jump(topo);
  const double plain_jump = max_w_jump(plain.motion);
  const std::size_t pl = plain.motion.frames() - 1;
  const double plain_snap_jump =
      std::abs(topocoords::writhe(plain.motion.chain(pl, 0), plain.motion.chain(pl, 1)) -
               topocoords::writhe(plain.motion.chain(pl - 1, 0), plain.motion.chain(pl - 1, 1)));
  const auto events = joint.penetration_events(0, 1);

  if (!opt.quiet) {
    std::printf("crossing_arms: Fig. 1 of Ho & Komura 2009 (12 DOF: two arms of shoulder 3 + elbow 1 + "
                "wrist 2, fixed torso)\n");
    std::printf("keyframe A (left over right): w %+.4f  d %+.4f  c (%+.3f, %+.3f)   max|T_ij| %.3f\n",
                cA.writhe, cA.density, cA.center(0), cA.center(1), max_T_A);
    std::printf("keyframe B (right over left): w %+.4f  d %+.4f  c (%+.3f, %+.3f)\n\n", cB.writhe,
                cB.density, cB.center(0), cB.center(1));
    std::printf("        joint-space interpolation            | topology-space interpolation\n");
    std::printf("frame  w       d      c               dist  | w       d      c               dist\n");
    auto row = [](const ex::Motion& m, std::size_t f) {
      char buf[96];
      const Coords c = topocoords::topology_coordinates(topocoords::writhe_matrix(m.chain(f, 0), m.chain(f, 1)));
      std::snprintf(buf, sizeof buf, "%s %5.3f", fmt_coords(c).c_str(),
                    topocoords::chain_distance(m.chain(f, 0), m.chain(f, 1)));
      return std::string(buf);
    };
    const std::size_t n = std::max(joint.frames(), topo.frames());
    for (std::size_t f = 0; f < n; ++f) {
      if (f % 10 != 0 && f + 1 != joint.frames() && f + 1 != topo.frames()) continue;
      const std::string jl = f < joint.frames() ? row(joint, f) : std::string(37, ' ');
      const std::string tl = f < topo.frames() ? row(topo, f) : std::string();
      std::printf("%5zu  %s | %s%s\n", f, jl.c_str(), tl.c_str(),
                  f + 1 == topo.frames() ? "  (snap to q_B)" : "");
    }
    std::printf("\njoint motion:    %zu frames, %d penetrations (arm-arm), %d arm-torso, largest "
                "frame-to-frame writhe change %.3f\n",
                joint.frames(), joint_pen, joint_torso_pen, joint_jump);
    for (std::size_t k = 0; k < events.size() && k < 4; ++k)
      std::printf("                 frames %zu -> %zu: left segment %ld, right segment %ld, GLI "
                  "jump %+.3f\n",
                  events[k].frame, events[k].frame + 1, static_cast<long>(events[k].seg_a),
                  static_cast<long>(events[k].seg_b), events[k].jump);
    std::printf("topology motion: %zu frames (start, %d steps of which %d settling, snap), %d "
                "failed steps, %d penetrations (arm-arm), %d arm-torso\n",
                topo.frames(), seg.frames, seg.settle_frames, seg.failed_steps, topo_pen,
                topo_torso_pen);
    std::printf("                 largest frame-to-frame writhe change %.3f, max |w - w_target| "
                "%.3f, max penetration excess %.1e\n",
                topo_jump, max_track_w, max_penetration_excess);
    std::printf("                 max_pose_gap (|q - q_B|_inf before the snap) %.2e, final_error "
                "(before the snap) %.2e\n",
                seg.max_pose_gap, final_error);
    std::printf("for comparison, track_keyframe_segment's plain eq. (4) targets (no keyframe "
                "matrices, no settling), same weights:\n"
                "                 %d steps, max_pose_gap %.3f rad hidden by the snap, final_error "
                "(before the snap) %.3f, %d penetrations (snap included); writhe change of the "
                "snap %.3f (largest of the motion %.3f)\n",
                plain.segment.frames, plain.segment.max_pose_gap, plain_error, plain_pen,
                plain_snap_jump, plain_jump);
  }

  if (!opt.frames_path.empty()) {
    ex::Motion arms;
    for (std::size_t f = 0; f < std::max(joint.frames(), topo.frames()); ++f) {
      const auto& J = joint.frame(std::min(f, joint.frames() - 1));
      const auto& T = topo.frame(std::min(f, topo.frames() - 1));
      arms.add_frame({J[0], J[1], T[0], T[1], T[2]});
    }
    if (!arms.write_frames_csv(opt.frames_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.frames_path.c_str());
      return 1;
    }
    ex::SidecarInfo side = ex::sidecar_for(
        arms, "crossing_arms: joint space (chains 0, 1), topology space (2, 3)",
        {"joint: left arm", "joint: right arm", "topology: left arm", "topology: right arm",
         "torso"},
        {{0, 1}, {2, 3}}, {false, false, false, false, true});
    side.writhe[0].name = "left / right, joint space";
    side.writhe[1].name = "left / right, topology space";
    if (!ex::write_frames_sidecar(opt.frames_path, side)) {
      std::fprintf(stderr, "cannot write %s.json\n", opt.frames_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.frames_path.c_str());
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title = "Crossed arms: joint-space vs topology-space interpolation (Ho & Komura 2009, Fig. 1)";
    char sub[200];
    std::snprintf(sub, sizeof sub,
                  "A: left forearm over the right (w %+.2f) -> B: the reverse (w %+.2f). Joint "
                  "space: %d penetrations; topology space: %d.",
                  cA.writhe, cB.writhe, joint_pen, topo_pen);
    so.subtitle = sub;
    // The joint row shows the frames around its first penetration, the topology row the middle
    // of the motion, where the arms go around each other, more densely.
    const std::size_t pf = events.empty() ? joint.frames() / 2 : events.front().frame;
    so.row_frames = {{0, pf / 2, pf, pf + 1, (pf + 1 + joint.frames() - 1) / 2, joint.frames() - 1},
                     {0, 40, 55, 62, 68, 80, topo.frames() - 1}};
    char t0[160], t1[160];
    std::snprintf(t0, sizeof t0,
                  "joint-space linear interpolation: the forearms pass through each other between "
                  "frames %zu and %zu",
                  pf, pf + 1);
    std::snprintf(t1, sizeof t1,
                  "topology-space interpolation (eq. 9 steps): w goes from %+.2f to %+.2f "
                  "continuously, nothing passes through",
                  cA.writhe, cB.writhe);
    so.row_titles = {t0, t1};
    so.chain_names = {"left arm", "right arm", "torso"};
    so.snapshots = 6;
    // Front view from above: the viewer in front of the body, 35 degrees up, 15 to the left.
    const double e = 35 * 3.14159265358979323846 / 180, a = 15 * 3.14159265358979323846 / 180;
    const Vec3 v(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
    const Vec3 right = Vec3::UnitZ().cross(v).normalized();
    const Vec3 up = v.cross(right);
    so.view.row(0) = right.transpose();
    so.view.row(1) = up.transpose();
    so.view.row(2) = v.transpose();
    if (!ex::svg_motions({&joint, &topo}, so).write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (!opt.quiet) std::printf("time %.3f s\n", secs);
  const bool ok = joint_pen >= 1 && topo_pen == 0 && topo_torso_pen == 0 && final_error <= 0.05 &&
                  seg.ok;
  std::printf("RESULT crossing_arms joint_penetrations=%d topology_penetrations=%d "
              "topology_min_distance=%.4f joint_min_distance=%.4f final_error=%.2e\n",
              joint_pen, topo_pen, topo_dist, joint_dist, final_error);
  return ok ? 0 : 1;
}
