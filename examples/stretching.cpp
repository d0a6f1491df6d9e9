// examples/stretching.cpp — Fig. 13a of Ho & Komura 2009: a character stretching, its arms
// tangled with each other and with its torso. Three self-tangled keyframes are authored in
// topology space (make_keyframe: only their writhes are given), then interpolated in topology
// space (track_keyframes: the full coordinates of the three path pairs) and, for comparison, in
// joint space.
//
//   stretching                     the table and the RESULT line
//   stretching --svg PATH          also a picture: one row per motion
//   stretching --frames PATH       also both motions as CSV "frame,chain,point,x,y,z": PATH with
//                                  its stem suffixed _joint and _topology, each with a sidecar
//   stretching --quiet             only the RESULT line
//
// The body: the library's humanoid (make_humanoid, 42 coordinates, pelvis fixed), its legs
// frozen (step limits 0: it stands). Paths (topocoords/paths.hpp): left arm and right arm
// (shoulder -> elbow -> wrist -> hand tip, capsules of radius 0.04 m) and the torso (pelvis ->
// spine -> chest -> neck -> head -> head top, radius 0.09 m). Path pairs: L-R, L-T, R-T, every
// pair guarded. The rest pose: arms hanging forward, elbows bent.
//
//   authoring     keyframe k from keyframe k - 1 (the first from the rest pose) by make_keyframe
//                 with writhe targets of the three pairs (writhe tasks, weight 10, bars 0.05),
//                 a soft pull towards the rest pose (weight 0.02), joint limits, trust region
//                 0.05 rad, every step certified on the forward kinematics.
//   topology      track_keyframes through rest -> K1 -> K2 -> K3, 60 steps a segment plus up to
//                 40 settling steps, pair tracking of the three pairs' full (w, d, c) with the
//                 keyframes' own matrices, a soft pose pull towards the segment's keyframe
//                 (weight 10 t^2), certified on the forward kinematics.
//   joint         interpolate_joints between the same keyframes, 60 frames a segment.
//
// Measured from the recorded frames (examples/common/motion.hpp), never from the step's report:
// contacts = frame pairs whose swept motion cannot be certified to keep two capsules apart
// (L-R, L-T, R-T); min_distance = the certified minimum clearance (surface to surface) over the
// motion; max_keyframe_error = the largest |w - w_k| over the three pairs at each keyframe's last
// stepped frame (before the segment's snap), bar 0.05 (density and centre errors are printed);
// synthesis_ms = the topology motion's computation (all steps), median of 5 runs.
//
// Last line: RESULT stretching keyframes=3 reached=.. max_keyframe_error=.. contacts=..
//            joint_contacts=.. min_distance=.. synthesis_ms=..
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/motion.hpp"
#include "common/sidecar.hpp"
#include "common/timing.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/interpolate.hpp"
#include "topocoords/keyframe.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/paths.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

using Coords = topocoords::TopologyCoordinates<double>;
using VecX = Eigen::VectorXd;
using P3 = Eigen::Matrix3Xd;
namespace ex = topocoords_examples;

constexpr double kArmRadius = 0.04;
constexpr double kTorsoRadius = 0.09;
const std::vector<double> kRadii = {kArmRadius, kArmRadius, kTorsoRadius};
/// The path pairs: 0 = left arm, 1 = right arm, 2 = torso.
const std::vector<std::pair<std::size_t, std::size_t>> kPairs = {{0, 1}, {0, 2}, {1, 2}};

struct Body {
  topocoords::KinematicTree<double> tree = topocoords::make_humanoid<double>();
  topocoords::Paths<double> paths{tree.num_coordinates()};
  std::vector<int> path;  // left arm, right arm, torso

  Body() {
    const int m = paths.add_model(tree, 0);
    const auto link = [this](const char* name) { return tree.find_link(name); };
    path = {paths.add_path(m, topocoords::point_path(tree, link("l_shoulder"), link("l_hand_tip"))),
            paths.add_path(m, topocoords::point_path(tree, link("r_shoulder"), link("r_hand_tip"))),
            paths.add_path(m, topocoords::point_path(tree, link("pelvis"), link("head_top")))};
  }
  Eigen::Index nq() const { return tree.num_coordinates(); }
  int coordinate(const char* link, int k) const {
    return tree.joint(tree.find_link(link)).first_coordinate + k;
  }
  std::vector<P3> points(const VecX& q) {
    paths.update(q);
    return {paths.points(path[0]), paths.points(path[1]), paths.points(path[2])};
  }
  std::vector<Coords> coords(const VecX& q) {
    const auto P = points(q);
    std::vector<Coords> c;
    for (const auto& p : kPairs) c.push_back(topocoords::topology_coordinates(topocoords::writhe_matrix(P[p.first], P[p.second])));
    return c;
  }
};

/// A step on the body's three paths: radii, guards on every pair (each pair is named by a task),
/// joint limits, frozen legs, trust region; chain c of the step is path c.
struct BodyStep {
  topocoords::TopologyStep<double> step;
  std::vector<int> chain;
  explicit BodyStep(Body& body) : step(body.nq()) {
    for (int p : body.path) chain.push_back(body.paths.add_chain_to(step, p));
    for (std::size_t c = 0; c < 3; ++c) step.set_chain_radius(chain[c], kRadii[c]);
    step.set_joint_limits(body.tree.lower_limits(), body.tree.upper_limits());
    VecX lo = VecX::Constant(body.nq(), -1e9), hi = VecX::Constant(body.nq(), 1e9);
    // the trunk (spine, chest, neck, head) and the legs stand still: the arms tangle
    for (Eigen::Index i = 0; i < body.coordinate("l_clavicle", 0); ++i) lo(i) = hi(i) = 0;
    for (Eigen::Index i = body.coordinate("l_hip", 0); i < body.nq(); ++i) lo(i) = hi(i) = 0;
    step.set_step_limits(lo, hi);
    step.settings().max_step = 0.05;
  }
};

VecX rest_pose(const Body& body) {
  VecX q = VecX::Zero(body.nq());
  for (const char* side : {"l_", "r_"}) {
    const std::string s(side);
    q(body.coordinate((s + "shoulder").c_str(), 0)) = -1.0;  // arms down
    q(body.coordinate((s + "shoulder").c_str(), 2)) = -0.9;  // and forward
    q(body.coordinate((s + "elbow").c_str(), 0)) = 1.2;      // elbows bent: hands in front
  }
  return q;
}

/// The topology-space motion through the keyframes: frame 0 = keys[0], one frame per step,
/// each segment's snap to its keyframe; the last stepped pose of each segment.
struct TopologyRun {
  ex::Motion motion;
  std::vector<VecX> last_stepped;
  std::vector<topocoords::SegmentResult<double>> segments;
  int not_solved = 0, backtracks = 0;
};

TopologyRun run_topology(Body& body, const std::vector<VecX>& keys) {
  BodyStep s(body);
  std::vector<int> tasks;
  for (const auto& p : kPairs) tasks.push_back(s.step.add_pair_tracking(s.chain[p.first], s.chain[p.second], 10.0));
  topocoords::KeyframeTrackingOptions<double> options;
  options.frames = 60;
  options.pose_task = s.step.add_kinematic_rows(body.nq(), topocoords::KinematicMode::Soft, 0.0);
  options.pose_weight = 10.0;
  options.settle_frames = 40;
  options.settle_tolerance = 1e-3;
  std::vector<std::vector<Coords>> coordinates;
  for (const VecX& q : keys) {
    coordinates.push_back(body.coords(q));
    const auto P = body.points(q);
    std::vector<Eigen::MatrixXd> T;
    for (const auto& p : kPairs) T.push_back(topocoords::writhe_matrix(P[p.first], P[p.second]));
    options.keyframe_matrices.push_back(T);
  }
  auto load = [&](const VecX& q) {
    body.paths.update(q);
    body.paths.set_chains(s.step);
  };
  auto points_at = [&](const VecX& q, std::vector<P3>& points) { body.paths.trial_points(q, points); };
  TopologyRun run;
  run.motion.add_frame(body.points(keys[0]));
  run.last_stepped.resize(keys.size() - 1);
  int segment_seen = 0;
  auto record = [&](int segment, int, const VecX& q) {
    if (segment != segment_seen) {  // the previous segment ended with its snap
      run.motion.add_frame(body.points(keys[static_cast<std::size_t>(segment)]));
      segment_seen = segment;
    }
    run.last_stepped[static_cast<std::size_t>(segment)] = q;
    run.motion.add_frame(body.points(q));
    const auto& r = s.step.report();
    if (r.status != topocoords::StepStatus::Solved) ++run.not_solved;
    run.backtracks += r.backtracks;
  };
  run.segments = topocoords::track_keyframes(s.step, tasks, keys, coordinates, load, options, record, points_at);
  run.motion.add_frame(body.points(keys.back()));  // the last snap
  return run;
}

std::string fmt(const Coords& c) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%+6.3f %+6.3f (%+5.2f,%+5.2f)", c.writhe, c.density, c.center(0), c.center(1));
  return buf;
}

ex::SidecarInfo sidecar(const ex::Motion& m, const std::string& title) {
  ex::SidecarInfo s = ex::sidecar_for(m, title, {"left arm", "right arm", "torso"}, {{0, 1}, {0, 2}, {1, 2}},
                                      {false, false, false});
  s.radii = kRadii;
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const ex::Options opt = ex::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (opt.help) return 0;
  if (!opt.ok) return 2;
  Body body;
  const VecX q_rest = rest_pose(body);

  // ---- authoring: three keyframes, each from the one before, from writhe targets only ----
  BodyStep author(body);
  std::vector<int> writhe_task;
  for (const auto& p : kPairs)
    writhe_task.push_back(author.step.add_writhe_tracking({{author.chain[p.first], author.chain[p.second]}}, {1.0}, 10.0));
  const int rest_task = author.step.add_kinematic_rows(body.nq(), topocoords::KinematicMode::Soft, 0.005);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(body.nq(), body.nq());
  auto load = [&](const VecX& q) {
    body.paths.update(q);
    body.paths.set_chains(author.step);
    author.step.set_kinematic_rows(rest_task, I, q_rest - q);
  };
  auto points_at = [&](const VecX& q, std::vector<P3>& points) { body.paths.trial_points(q, points); };
  // K1: the arms crossed; K2: each arm wrapped across the torso (the arms' own crossing free);
  // K3: the arms crossed the other way round (the torso pairs free: they stay wrapped).
  const std::vector<const char*> names = {"arms crossed", "arms wrapped across the torso",
                                          "crossed the other way, still wrapped"};
  // NaN: no target for that pair in that keyframe (its writhe task's weight is 0 meanwhile).
  const double free = std::numeric_limits<double>::quiet_NaN();
  const std::vector<std::vector<double>> targets = {{0.25, free, free}, {free, 0.2, -0.2}, {-0.25, free, free}};
  std::vector<VecX> keys = {q_rest};
  std::vector<topocoords::KeyframeResult<double>> authored;
  int reached = 0;
  for (const auto& w : targets) {
    std::vector<topocoords::KeyframeTarget<double>> t;
    for (std::size_t k = 0; k < 3; ++k) {
      const bool targeted = !std::isnan(w[k]);
      author.step.set_weight(writhe_task[k], targeted ? 10.0 : 0.0);
      author.step.set_writhe_target(writhe_task[k], targeted ? w[k] : 0.0);
      if (targeted) t.push_back(topocoords::KeyframeTarget<double>::writhe(writhe_task[k], w[k]));
    }
    authored.push_back(topocoords::make_keyframe(author.step, t, keys.back(), load,
                                                 topocoords::KeyframeAuthoringOptions<double>(),
                                                 [](int, const VecX&) {}, points_at));
    if (authored.back().status == topocoords::KeyframeStatus::Reached) ++reached;
    keys.push_back(authored.back().q);
  }

  // ---- joint-space motion ----
  ex::Motion joint;
  const int segment_frames = 60;
  joint.add_frame(body.points(keys[0]));
  for (std::size_t k = 0; k + 1 < keys.size(); ++k)
    for (int f = 1; f <= segment_frames; ++f)
      joint.add_frame(body.points(topocoords::interpolate_joints(keys[k], keys[k + 1], static_cast<double>(f) / segment_frames)));

  // ---- topology-space motion, timed: median of 5 runs ----
  TopologyRun run;
  const double synthesis_ms = ex::median_wall_ms(5, [&](int) { run = run_topology(body, keys); });
  const ex::Motion& topo = run.motion;

  // ---- measurements ----
  const int contacts = topo.count_contacts(kPairs, kRadii);
  const int joint_contacts = joint.count_contacts(kPairs, kRadii);
  const double min_distance = topo.min_swept_clearance(kPairs, kRadii);
  const double joint_min = joint.min_swept_clearance(kPairs, kRadii);
  double max_keyframe_error = 0, max_density_error = 0, max_center_error = 0;
  std::vector<std::vector<Coords>> at_key;
  for (std::size_t k = 0; k < run.last_stepped.size(); ++k) {
    const auto want = body.coords(keys[k + 1]);
    at_key.push_back(body.coords(run.last_stepped[k]));
    for (std::size_t p = 0; p < kPairs.size(); ++p) {
      max_keyframe_error = std::max(max_keyframe_error, std::abs(at_key[k][p].writhe - want[p].writhe));
      max_density_error = std::max(max_density_error,
                                   std::abs(topocoords::density_difference(at_key[k][p].density, want[p].density)));
      max_center_error = std::max(max_center_error, (at_key[k][p].center - want[p].center).cwiseAbs().maxCoeff());
    }
  }

  if (!opt.quiet) {
    std::printf("stretching: Fig. 13a of Ho & Komura 2009 (the humanoid, 42 DOF, legs frozen; paths: left arm, "
                "right arm, torso; capsules r = %.2f, %.2f, %.2f m)\n\n", kArmRadius, kArmRadius, kTorsoRadius);
    std::printf("keyframe                                      target w (L-R, L-T, R-T)   authored: status  frames  "
                "w L-R    w L-T    w R-T\n");
    const auto c0 = body.coords(keys[0]);
    std::printf("%-45s %27s   %-16s %6s  %+6.3f   %+6.3f   %+6.3f\n", "0 rest (arms forward, elbows bent)", "", "", "",
                c0[0].writhe, c0[1].writhe, c0[2].writhe);
    for (std::size_t k = 0; k < authored.size(); ++k) {
      const auto c = body.coords(keys[k + 1]);
      char tw[64];
      std::string tws;
      for (double v : targets[k]) {
        char one[16];
        std::snprintf(one, sizeof one, std::isnan(v) ? "   -- " : "%+5.2f ", v);
        tws += one;
      }
      std::snprintf(tw, sizeof tw, "%s", tws.c_str());
      std::printf("%zu %-43s %27s   %-16s %6d  %+6.3f   %+6.3f   %+6.3f\n", k + 1, names[k], tw,
                  topocoords::to_string(authored[k].status), authored[k].frames, c[0].writhe, c[1].writhe, c[2].writhe);
    }
    std::printf("\nat each keyframe's last stepped frame of the topology motion (w d c per pair; target = the keyframe's):\n");
    for (std::size_t k = 0; k < at_key.size(); ++k) {
      const auto want = body.coords(keys[k + 1]);
      for (std::size_t p = 0; p < kPairs.size(); ++p)
        std::printf("  K%zu %s  %s   target %s\n", k + 1, p == 0 ? "L-R" : p == 1 ? "L-T" : "R-T",
                    fmt(at_key[k][p]).c_str(), fmt(want[p]).c_str());
    }
    std::printf("\n                 frames  contacts (L-R, L-T, R-T)  min clearance (swept)\n");
    std::printf("joint space     %6zu  %4d %4d %4d            %+.4f m\n", joint.frames(),
                joint.count_contacts(0, 1, 2 * kArmRadius), joint.count_contacts(0, 2, kArmRadius + kTorsoRadius),
                joint.count_contacts(1, 2, kArmRadius + kTorsoRadius), joint_min);
    std::printf("topology space  %6zu  %4d %4d %4d            %+.4f m   (%d steps not Solved, %d backtracks)\n",
                topo.frames(), topo.count_contacts(0, 1, 2 * kArmRadius), topo.count_contacts(0, 2, kArmRadius + kTorsoRadius),
                topo.count_contacts(1, 2, kArmRadius + kTorsoRadius), min_distance, run.not_solved, run.backtracks);
    // where the joint motion's arm-arm contacts are: runs of consecutive frame pairs
    const std::string runs = joint.contact_runs({{0, 1}}, kRadii);
    std::printf("  joint space: arm-arm contacts between frames %s (keyframes at 60, 120, 180)\n", runs.c_str());
    for (std::size_t k = 0; k < run.segments.size(); ++k)
      std::printf("  segment %zu: %d steps (%d settling), gap to the keyframe before its snap %.1e rad\n", k + 1,
                  run.segments[k].frames, run.segments[k].settle_frames, run.segments[k].max_pose_gap);
    std::printf("keyframe errors (bars: writhe 0.05): writhe %.4f, density %.4f rad, centre %.3f segments; "
                "synthesis %.1f ms (median of 5)\n", max_keyframe_error, max_density_error, max_center_error, synthesis_ms);
  }
  if (!opt.frames_path.empty()) {
    const std::string jp = ex::frames_path_with_suffix(opt.frames_path, "_joint");
    const std::string tp = ex::frames_path_with_suffix(opt.frames_path, "_topology");
    if (!ex::write_motion(jp, joint, sidecar(joint, "stretching: joint-space interpolation")) ||
        !ex::write_motion(tp, topo, sidecar(topo, "stretching: topology-space interpolation")))
      return 1;
    if (!opt.quiet) std::printf("wrote %s, %s (and their .json)\n", jp.c_str(), tp.c_str());
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title = "Stretching: self-tangled keyframes authored in topology space (Ho & Komura 2009, Fig. 13a)";
    char sub[200];
    std::snprintf(sub, sizeof sub, "rest -> arms crossed -> wrapped across the torso -> crossed the other way. "
                  "Joint space: %d contacts; topology space: %d.", joint_contacts, contacts);
    so.subtitle = sub;
    // frame 0, then each segment's middle and its keyframe
    auto key_frames = [](const std::vector<std::size_t>& ends) {
      std::vector<std::size_t> f = {0};
      std::size_t prev = 0;
      for (std::size_t e : ends) {
        f.push_back((prev + e) / 2);
        f.push_back(e);
        prev = e;
      }
      return f;
    };
    std::vector<std::size_t> joint_ends, topo_ends;
    for (std::size_t k = 1; k < keys.size(); ++k) joint_ends.push_back(k * static_cast<std::size_t>(segment_frames));
    std::size_t at = 0;
    for (const auto& sgm : run.segments) {
      at += static_cast<std::size_t>(sgm.frames) + 1;  // the steps and the snap
      topo_ends.push_back(at);
    }
    so.row_frames = {key_frames(joint_ends), key_frames(topo_ends)};
    so.row_titles = {"joint-space linear interpolation of the keyframes",
                     "topology-space interpolation (eq. 9 steps): the arms re-cross without touching"};
    so.chain_names = {"left arm", "right arm", "torso"};
    so.view = ex::view_from(15, 0);  // from the front, a little above
    if (!ex::svg_motions({&joint, &topo}, so).write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }
  const bool ok = reached == 3 && contacts == 0 && joint_contacts > 0 && max_keyframe_error <= 0.05;
  std::printf("RESULT stretching keyframes=3 reached=%d max_keyframe_error=%.4f contacts=%d joint_contacts=%d "
              "min_distance=%.4f synthesis_ms=%.1f\n",
              reached, max_keyframe_error, contacts, joint_contacts, min_distance, synthesis_ms);
  return ok ? 0 : 1;
}
