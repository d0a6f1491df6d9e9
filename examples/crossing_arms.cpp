// examples/crossing_arms.cpp — Fig. 1 of Ho & Komura 2009: crossed arms, interpolated in joint
// space (the forearms pass through each other) and in topology space (the writhe goes
// continuously from w_A to w_B = -w_A: the arms uncross, the hands pass each other in front of
// the body and the arms cross the other way; nothing touches).
//
//   crossing_arms                     the table and the RESULT line (well under a second)
//   crossing_arms --svg PATH          also a picture: a row of snapshots per motion
//   crossing_arms --frames PATH       also both motions as CSV "frame,chain,point,x,y,z":
//                                     PATH with its stem suffixed _joint and _topology
//                                     (out.csv -> out_joint.csv, out_topology.csv), each with
//                                     its sidecar (.json: names, radii)
//   crossing_arms --quiet             only the RESULT line
//
// The scene (examples/common/crossing_arms_scene.hpp, shared with planner_baseline). The body
// (metres, radians, x forward, y to the left, z up): a fixed torso chain pelvis ->
// chest -> neck -> head top (3 segments, a capsule of radius kTorsoRadius = 0.11 m), and two
// arms (capsules of radius kArmRadius = 0.04 m), each shoulder (gimbal: yaw, pitch, twist) ->
// elbow (revolute) -> wrist (universal) -> hand tip, i.e. 3 segments and 6 coordinates per arm,
// 12 in all; the right arm mirrors the left. Keyframe A: both forearms across the chest, the
// left one above the right, their axes 0.119 m apart (0.039 m between the capsules); keyframe B:
// the mirror image (right over left), so w_B = -w_A.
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
//                    q_B (track_segment's final q = q_end). Contact safety: the capsule radii,
//                    the step's distance guard with its defaults (every pair a task names:
//                    arm-arm, arm-torso) and every step certified on the forward kinematics
//                    (solve(q, points_at) through track_keyframes' points_at).
//
// Measured (Motion of examples/common/motion.hpp), never from the step's report: contacts =
// frame pairs whose swept motion (points moving linearly between the frames, as drawn) cannot be
// certified to keep the capsules apart (topocoords::swept_contact's lower bound <= r_a + r_b),
// over the arm-arm and both arm-torso pairs, the snap included; min_distance = the certified
// minimum arm-arm axis distance over the motion (contact below 2 kArmRadius = 0.08); final_error
// = max(|w - w_B|, |density_difference(d, d_B)|, |c - c_B|_2) at the topology motion's last
// *stepped* frame (before the snap); max_pose_gap = |q - q_B|_inf there. For comparison: the
// joint motion's contacts (capsules), its pass-throughs (the axes themselves meet: swept contact
// at radius 0) and the GLI-jump count of the earlier examples (a segment pair's GLI changing by
// more than 0.5 between frames).
//
// Last line: RESULT crossing_arms contacts=.. min_distance=.. min_clearance=.. final_error=..
//            joint_contacts=.. joint_pass_throughs=..
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/crossing_arms_scene.hpp"
#include "common/motion.hpp"
#include "common/sidecar.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/interpolate.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

using topocoords::TopologyCoordinates;
using VecX = Eigen::VectorXd;
using Coords = TopologyCoordinates<double>;
namespace ex = topocoords_examples;

// The scene and its topology motion: examples/common/crossing_arms_scene.hpp (shared with
// planner_baseline).
constexpr double kArmRadius = ex::kCrossingArmsArmRadius;
constexpr double kTorsoRadius = ex::kCrossingArmsTorsoRadius;
/// Chains of both motions: 0 = left arm, 1 = right arm, 2 = torso.
const std::vector<double>& kRadii = ex::kCrossingArmsRadii;
const std::vector<std::pair<std::size_t, std::size_t>>& kPairs = ex::kCrossingArmsPairs;
using Body = ex::CrossingArmsBody;
using TopologyRun = ex::CrossingArmsTopologyRun;
using FrameReport = ex::CrossingArmsFrameReport;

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

/// The sidecar of one motion: names, radii, the torso rigid, the arms' writhe.
ex::SidecarInfo sidecar(const ex::Motion& m, const std::string& title) {
  ex::SidecarInfo s = ex::sidecar_for(m, title, {"left arm", "right arm", "torso"}, {{0, 1}},
                                      {false, false, true});
  s.radii = kRadii;
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const ex::Options opt =
      ex::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (opt.help) return 0;
  if (!opt.ok) return 2;
  const auto t_start = std::chrono::steady_clock::now();

  Body body = ex::make_crossing_arms_body();
  // Keyframe A: left forearm over the right (left upper arm pitched less down: higher hand).
  const VecX qA = ex::crossing_arms_keyframe_a();
  const VecX qB = ex::crossing_arms_keyframe_b();
  const Coords cA = body.coords(qA), cB = body.coords(qB);

  // ---- joint-space motion ----
  const int joint_frames = 120;
  ex::Motion joint;
  for (int f = 0; f < joint_frames; ++f) {
    const double t = static_cast<double>(f) / (joint_frames - 1);
    joint.add_frame(body.points(topocoords::interpolate_joints(qA, qB, t)));
  }

  // ---- topology-space motion ----
  const TopologyRun run = ex::run_crossing_arms_topology(body, qA, qB, true);
  // For comparison: track_keyframe_segment's behaviour (eq. (4) targets of the interpolated
  // coordinates, no settling steps), whose final snap to q_B jumps max_pose_gap.
  const TopologyRun plain = ex::run_crossing_arms_topology(body, qA, qB, false);
  const ex::Motion& topo = run.motion;
  const auto& seg = run.segment;
  double max_track_w = 0;
  for (std::size_t f = 0; f < topo.frames(); ++f) {
    const double w = topocoords::writhe(topo.chain(f, 0), topo.chain(f, 1));
    max_track_w = std::max(max_track_w, std::abs(w - run.target_w[f]));
  }

  // ---- measurements (swept contacts of the recorded frames) ----
  const int contacts = topo.count_contacts(kPairs, kRadii);
  const int arm_contacts = topo.count_contacts(0, 1, 2 * kArmRadius);
  const double min_distance = topo.min_swept_distance(0, 1);
  const double min_clearance = topo.min_swept_clearance(kPairs, kRadii);
  const double torso_clearance = topo.min_swept_clearance({{0, 2}, {1, 2}}, kRadii);
  const auto joint_contact_events = joint.contact_events(0, 1, 2 * kArmRadius);
  const int joint_contacts = joint.count_contacts(kPairs, kRadii);
  const auto pass_events = joint.contact_events(0, 1, 0.0);  // the axes themselves meet
  const int joint_pass = static_cast<int>(pass_events.size());
  const int joint_gli_jumps = joint.count_penetrations(0, 1);
  const int topo_gli_jumps = topo.count_penetrations(kPairs);
  const double joint_min = joint.min_swept_distance(0, 1);
  const Coords c_last = body.coords(run.q_last_step);
  const double final_error = coord_error(c_last, cB);
  const double max_T_A =
      topocoords::writhe_matrix(body.points(qA)[0], body.points(qA)[1]).cwiseAbs().maxCoeff();
  const double plain_error = coord_error(body.coords(plain.q_last_step), cB);
  const int plain_contacts = plain.motion.count_contacts(kPairs, kRadii);
  const double plain_min = plain.motion.min_swept_distance(0, 1);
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
  // The topology motion's closest arm-arm frame (where the hands pass each other).
  std::size_t closest = 0;
  {
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t f = 0; f < topo.frames(); ++f) {
      const double d = topocoords::chain_distance(topo.chain(f, 0), topo.chain(f, 1));
      if (d < best) {
        best = d;
        closest = f;
      }
    }
  }

  if (!opt.quiet) {
    std::printf("crossing_arms: Fig. 1 of Ho & Komura 2009 (12 DOF: two arms of shoulder 3 + elbow 1 + "
                "wrist 2, fixed torso; capsules: arms r = %.2f m, torso r = %.2f m)\n",
                kArmRadius, kTorsoRadius);
    std::printf("keyframe A (left over right): w %+.4f  d %+.4f  c (%+.3f, %+.3f)   max|T_ij| %.3f   "
                "arm axes %.3f m apart\n",
                cA.writhe, cA.density, cA.center(0), cA.center(1), max_T_A,
                topocoords::chain_distance(joint.chain(0, 0), joint.chain(0, 1)));
    std::printf("keyframe B (right over left): w %+.4f  d %+.4f  c (%+.3f, %+.3f)\n\n", cB.writhe,
                cB.density, cB.center(0), cB.center(1));
    std::printf("        joint-space interpolation            | topology-space interpolation\n");
    std::printf("frame  w       d      c               dist  | w       d      c               dist  "
                "guard rows/active  status\n");
    auto row = [](const ex::Motion& m, std::size_t f) {
      char buf[96];
      const Coords c = topocoords::topology_coordinates(topocoords::writhe_matrix(m.chain(f, 0), m.chain(f, 1)));
      std::snprintf(buf, sizeof buf, "%s %5.3f", fmt_coords(c).c_str(),
                    topocoords::chain_distance(m.chain(f, 0), m.chain(f, 1)));
      return std::string(buf);
    };
    const std::size_t n = std::max(joint.frames(), topo.frames());
    for (std::size_t f = 0; f < n; ++f) {
      if (f % 10 != 0 && f + 1 != joint.frames() && f + 1 != topo.frames() && f != closest) continue;
      const std::string jl = f < joint.frames() ? row(joint, f) : std::string(37, ' ');
      std::string tl;
      if (f < topo.frames()) {
        const FrameReport& r = run.reports[f];
        char buf[64] = "";
        if (r.status[0] != '\0')
          std::snprintf(buf, sizeof buf, "  %5ld/%-6ld  %s", r.guard_rows, r.active_guard, r.status);
        tl = row(topo, f) + buf;
      }
      std::printf("%5zu  %s | %s%s%s\n", f, jl.c_str(), tl.c_str(),
                  f + 1 == topo.frames() ? "  (snap to q_B)" : "",
                  f == closest ? "  (closest: the hands pass)" : "");
    }
    std::printf("\njoint motion:    %zu frames; swept contacts (capsules) %d arm-arm, %d in all; the "
                "arm axes themselves meet in %d frame pair(s)",
                joint.frames(), static_cast<int>(joint_contact_events.size()), joint_contacts,
                joint_pass);
    if (!pass_events.empty())
      std::printf(" (frames %zu -> %zu, left segment %ld, right segment %ld)", pass_events[0].frame,
                  pass_events[0].frame + 1, static_cast<long>(pass_events[0].seg_a),
                  static_cast<long>(pass_events[0].seg_b));
    std::printf(";\n                 GLI jumps > 0.5: %d; min arm distance (swept) %.4f m; largest "
                "frame-to-frame writhe change %.3f\n",
                joint_gli_jumps, joint_min, joint_jump);
    std::printf("topology motion: %zu frames (start, %d steps of which %d settling, snap), %d not "
                "Solved, %d backtracks; swept contacts %d (arm-arm %d, arm-torso %d), GLI jumps %d\n",
                topo.frames(), seg.frames, seg.settle_frames, run.not_solved, run.backtracks,
                contacts, arm_contacts, contacts - arm_contacts, topo_gli_jumps);
    std::printf("                 min arm-arm distance (swept) %.4f m = 2 r + %.4f; min arm-torso "
                "clearance %.4f m\n",
                min_distance, min_distance - 2 * kArmRadius, torso_clearance);
    std::printf("                 largest frame-to-frame writhe change %.3f, max |w - w_target| "
                "%.3f, max penetration excess %.1e\n",
                topo_jump, max_track_w, run.max_penetration_excess);
    std::printf("                 max_pose_gap (|q - q_B|_inf before the snap) %.2e, final_error "
                "(before the snap) %.2e\n",
                seg.max_pose_gap, final_error);
    std::printf("for comparison, track_keyframe_segment's plain eq. (4) targets (no keyframe "
                "matrices, no settling), same weights:\n"
                "                 %d steps, max_pose_gap %.3f rad hidden by the snap, final_error "
                "(before the snap) %.3f, %d contacts (snap included), min arm distance %.4f m; "
                "writhe change of the snap %.3f (largest of the motion %.3f)\n",
                plain.segment.frames, plain.segment.max_pose_gap, plain_error, plain_contacts,
                plain_min, plain_snap_jump, plain_jump);
  }

  if (!opt.frames_path.empty()) {
    const std::string jp = ex::frames_path_with_suffix(opt.frames_path, "_joint");
    const std::string tp = ex::frames_path_with_suffix(opt.frames_path, "_topology");
    if (!ex::write_motion(jp, joint, sidecar(joint, "crossing_arms: joint-space interpolation")) ||
        !ex::write_motion(tp, topo, sidecar(topo, "crossing_arms: topology-space interpolation")))
      return 1;
    if (!opt.quiet) std::printf("wrote %s, %s (and their .json)\n", jp.c_str(), tp.c_str());
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title = "Crossed arms: joint-space vs topology-space interpolation (Ho & Komura 2009, Fig. 1)";
    char sub[220];
    std::snprintf(sub, sizeof sub,
                  "A: left forearm over the right (w %+.2f) -> B: the reverse (w %+.2f). Capsules "
                  "r = %.2f m. Joint space: %d contacts; topology space: %d.",
                  cA.writhe, cB.writhe, kArmRadius, joint_contacts, contacts);
    so.subtitle = sub;
    // The joint row shows the frames around its pass-through, the topology row the uncrossing,
    // the hands passing each other and the recrossing.
    const std::size_t pf = pass_events.empty() ? joint.frames() / 2 : pass_events.front().frame;
    so.row_frames = {{0, pf / 2, pf, pf + 1, (pf + 1 + joint.frames() - 1) / 2, joint.frames() - 1},
                     {0, closest / 2, std::max<std::size_t>(closest, 6) - 6, closest, closest + 6, (closest + topo.frames()) / 2,
                      topo.frames() - 1}};
    char t0[160], t1[160];
    std::snprintf(t0, sizeof t0,
                  "joint-space linear interpolation: the forearms pass through each other between "
                  "frames %zu and %zu",
                  pf, pf + 1);
    std::snprintf(t1, sizeof t1,
                  "topology-space interpolation (eq. 9 steps): w from %+.2f to %+.2f, the hands "
                  "pass %.3f m apart (frame %zu), nothing touches",
                  cA.writhe, cB.writhe, min_distance, closest);
    so.row_titles = {t0, t1};
    so.chain_names = {"left arm", "right arm", "torso"};
    so.snapshots = 6;
    // Front view from above: the viewer in front of the body, 35 degrees up, 15 to the left.
    so.view = ex::view_from(35, 15);
    if (!ex::svg_motions({&joint, &topo}, so).write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (!opt.quiet) std::printf("time %.3f s\n", secs);
  const bool ok = joint_contacts >= 1 && joint_pass >= 1 && contacts == 0 && final_error <= 0.05 &&
                  seg.ok;
  std::printf("RESULT crossing_arms contacts=%d min_distance=%.4f min_clearance=%.4f final_error=%.2e "
              "joint_contacts=%d joint_pass_throughs=%d\n",
              contacts, min_distance, min_clearance, final_error, joint_contacts, joint_pass);
  return ok ? 0 : 1;
}
