// examples/octopus_human.cpp — Fig. 2c of Ho & Komura 2009: an octopus tangling its legs with a
// human. Two keyframes are authored in topology space (make_keyframe: only writhes of leg–limb
// pairs are given), then interpolated in topology space (track_keyframes), while no two legs of
// the octopus tangle with each other (|writhe| <= 0.5 for all 28 leg pairs, held on the actual
// writhe) and nothing passes through anything.
//
//   octopus_human                     the table and the RESULT line
//   octopus_human --svg PATH          also a picture of the topology-space motion (two views)
//   octopus_human --frames PATH       also the motion as CSV "frame,chain,point,x,y,z" (+ sidecar)
//   octopus_human --quiet             only the RESULT line
//   octopus_human --active K          who moves: 0 the octopus (default; the human constrained),
//                                     1 both characters (Characters::set_moving, section 4.1)
//
// Two characters in one q (topocoords/paths.hpp, two tree models): the octopus (make_octopus's
// model, 8 legs x 12 gimbal segments, mantle fixed) at q[0, 288), the library's humanoid
// (42 coordinates, pelvis fixed) at q[288, 330). topocoords::Characters says which one moves:
// the octopus is active, the human constrained (its block's step limits 0), so the human stands
// still while the octopus wraps it; --active 1 lets the human's arms move too (trunk and legs
// stay frozen by the caller's own limits either way).
//
// Paths (chains of the step): legs 0-7 (mantle -> tip, 13 points, capsules 0.015 m), the
// human's left arm, right arm (shoulder -> hand tip, 0.04 m), torso (pelvis -> head top,
// 0.09 m), left leg, right leg (hip -> toe tip, 0.06 m).
// Pairs: the 28 leg pairs (guard + writhe bound 0.5) and the 40 leg–human-path pairs (guard).
// Far-pair rule: far_distance = 0.1 m. Every step is certified on the forward kinematics
// (solve(q, points_at)).
//
//   authoring   K1 from the rest pose, K2 from K1, by make_keyframe with writhe targets of
//               leg–limb pairs (writhe tasks, weight 10, bars 0.05; a task without a target in a
//               keyframe has weight 0), no pull towards the rest pose (the legs no target names
//               stay where they are: the step's least-norm dq), joint limits, trust region
//               0.05 rad.
//   topology    track_keyframes rest -> K1 -> K2, 60 steps a segment plus up to 40 settling
//               steps (until 5e-3 rad), pair tracking (weight 10), with the keyframes' own
//               writhe matrices, of the 5 leg–human pairs the keyframes target and of the leg
//               pairs that a keyframe brings near each other (|w| > 0.15 at a keyframe: 5
//               pairs), a soft pose pull towards the segment's keyframe (weight 1 t^2); the
//               other leg–human pairs and leg pairs are guarded, all 28 leg pairs bounded.
//
// Measured from the recorded frames (examples/common/motion.hpp), never from the step's report:
// contacts = frame pairs whose swept motion cannot be certified to keep two capsules apart
// (topocoords::swept_contact), per group (leg–leg, leg–arm, leg–torso, leg–human leg);
// max_leg_pair_writhe = the largest |writhe| of any leg pair over all frames (the bound holds on
// the actual writhe: tolerance 0); keyframe errors = |w - w_k| of the 10 tracked pairs at each
// keyframe's last stepped frame (bar 0.05); step_ms_median = the median of report().time_total
// over the topology motion's steps; synthesis_ms = the whole topology motion (one run: the
// step's set-up, every step, the recording); steps = its steps.
// Exit 0 only when reached == 2, contacts == 0 and max_leg_pair_writhe <= 0.5.
//
// Last line: RESULT octopus_human keyframes=2 reached=.. contacts=.. max_leg_pair_writhe=..
//            step_ms_median=.. max_keyframe_error=.. min_clearance=.. synthesis_ms=.. steps=..
//            joint_contacts=.. (the joint-space interpolation of the same keyframes, for comparison)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/motion.hpp"
#include "common/sidecar.hpp"
#include "topocoords/characters.hpp"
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
using Pairs = std::vector<std::pair<std::size_t, std::size_t>>;
namespace ex = topocoords_examples;

constexpr int kLegs = 8;
constexpr double kLimit = 0.5;  // writhe bound of every leg pair
constexpr double kLegRadius = 0.015, kArmRadius = 0.04, kTorsoRadius = 0.09, kHumanLegRadius = 0.06;
constexpr double kFar = 0.1;  // far-pair rule, metres
// chains 0-7 the octopus's legs, then the human's paths
constexpr std::size_t kLArm = 8, kRArm = 9, kTorso = 10, kLLeg = 11, kRLeg = 12, kChains = 13;
const char* const kHumanNames[] = {"left arm", "right arm", "torso", "left leg", "right leg"};

std::vector<double> radii() {
  std::vector<double> r(kChains, kLegRadius);
  r[kLArm] = r[kRArm] = kArmRadius;
  r[kTorso] = kTorsoRadius;
  r[kLLeg] = r[kRLeg] = kHumanLegRadius;
  return r;
}

Pairs leg_pairs() {
  Pairs p;
  for (std::size_t a = 0; a < kLegs; ++a)
    for (std::size_t b = a + 1; b < kLegs; ++b) p.emplace_back(a, b);
  return p;
}
/// Leg–human pairs, leg-major: pair index 5 leg + (h - 8).
Pairs leg_human_pairs() {
  Pairs p;
  for (std::size_t l = 0; l < kLegs; ++l)
    for (std::size_t h = kLArm; h < kChains; ++h) p.emplace_back(l, h);
  return p;
}
std::size_t lh_index(std::size_t leg, std::size_t human) { return 5 * leg + (human - kLArm); }

/// Both characters and their paths over one q: the octopus at q[0, 288), the human after it.
struct Scene {
  topocoords::KinematicTree<double> octopus, human = topocoords::make_humanoid<double>();
  Eigen::Index n_oct = 0;
  topocoords::Paths<double> paths;
  std::vector<int> path;  // chain order: legs 0-7, left arm, right arm, torso, left leg, right leg

  static topocoords::KinematicTree<double> make_octopus_at(const Eigen::Vector3d& mantle) {
    topocoords::KinematicTree<double> t;
    topocoords::add_octopus<double>(t, topocoords::kRootLink, mantle);
    return t;
  }
  Scene()
      : octopus(make_octopus_at(Eigen::Vector3d(0.5, 0.0, 1.2))),
        n_oct(octopus.num_coordinates()),
        paths(octopus.num_coordinates() + human.num_coordinates()) {
    const int mo = paths.add_model(octopus, 0), mh = paths.add_model(human, n_oct);
    for (int i = 0; i < kLegs; ++i) {
      const std::string leg = "leg" + std::to_string(i) + "_";
      path.push_back(paths.add_path(mo, topocoords::point_path(octopus, octopus.find_link(leg + "0"),
                                                               octopus.find_link(leg + "tip"))));
    }
    const auto hp = [&](const char* a, const char* b) {
      path.push_back(paths.add_path(mh, topocoords::point_path(human, human.find_link(a), human.find_link(b))));
    };
    hp("l_shoulder", "l_hand_tip");
    hp("r_shoulder", "r_hand_tip");
    hp("pelvis", "head_top");
    hp("l_hip", "l_toe_tip");
    hp("r_hip", "r_toe_tip");
  }
  Scene(const Scene&) = delete;  // paths point at the trees
  Scene& operator=(const Scene&) = delete;
  Eigen::Index nq() const { return paths.num_coordinates(); }
  /// q index of coordinate k of the octopus's leg i, segment s.
  Eigen::Index leg_coordinate(int i, int s, int k) const {
    return octopus.joint(octopus.find_link("leg" + std::to_string(i) + "_" + std::to_string(s))).first_coordinate + k;
  }
  Eigen::Index human_coordinate(const char* link, int k) const {
    return n_oct + human.joint(human.find_link(link)).first_coordinate + k;
  }
  std::vector<P3> points(const VecX& q) {
    paths.update(q);
    std::vector<P3> P;
    for (int p : path) P.push_back(paths.points(p));
    return P;
  }
  VecX lower() const {
    VecX l(nq());
    l << octopus.lower_limits(), human.lower_limits();
    return l;
  }
  VecX upper() const {
    VecX u(nq());
    u << octopus.upper_limits(), human.upper_limits();
    return u;
  }
};

/// The rest pose: the human standing, arms lowered and a little forward, elbows slightly bent;
/// the octopus's legs spread and drooping, the three that point at the human (3, 4, 5) bent
/// down more steeply so that they stay clear of it.
VecX rest_pose(const Scene& s) {
  VecX q = VecX::Zero(s.nq());
  for (const char* side : {"l_", "r_"}) {
    const std::string p(side);
    q(s.human_coordinate((p + "shoulder").c_str(), 0)) = -0.7;   // lowered
    q(s.human_coordinate((p + "shoulder").c_str(), 2)) = -0.35;  // forward
    q(s.human_coordinate((p + "elbow").c_str(), 0)) = 0.3;
  }
  for (int i = 0; i < kLegs; ++i) {
    const bool towards_human = i >= 3 && i <= 5;
    q(s.leg_coordinate(i, 0, 2)) = towards_human ? 1.0 : 0.45;  // down at the mantle
    for (int k = 1; k < 12; ++k) q(s.leg_coordinate(i, k, 2)) = towards_human ? 0.02 : 0.06;
  }
  return q;
}

/// A step on the scene: chain c = path c, radii, guards on every leg pair and leg–human pair,
/// writhe bounds on the leg pairs, joint limits, the human's trunk and legs frozen, the
/// characters' setting applied, far-pair rule, trust region.
struct SceneStep {
  topocoords::TopologyStep<double> step;
  Scene* scene;
  std::vector<int> chain;
  explicit SceneStep(Scene& s, const topocoords::Characters<double>& cast) : step(s.nq()), scene(&s) {
    for (int p : s.path) chain.push_back(s.paths.add_chain_to(step, p));
    const auto r = radii();
    for (std::size_t c = 0; c < kChains; ++c) step.set_chain_radius(chain[c], r[c]);
    for (const auto& p : leg_pairs()) {
      step.add_guard_pair(chain[p.first], chain[p.second]);
      step.add_writhe_bound(chain[p.first], chain[p.second], kLimit);
    }
    for (const auto& p : leg_human_pairs()) step.add_guard_pair(chain[p.first], chain[p.second]);
    step.set_joint_limits(s.lower(), s.upper());
    const double inf = std::numeric_limits<double>::infinity();
    VecX lo = VecX::Constant(s.nq(), -inf), hi = VecX::Constant(s.nq(), inf);
    // the human's trunk and legs stand still whoever is active: only its arms may move
    for (Eigen::Index i = s.n_oct; i < s.human_coordinate("l_clavicle", 0); ++i) lo(i) = hi(i) = 0;
    for (Eigen::Index i = s.human_coordinate("l_hip", 0); i < s.nq(); ++i) lo(i) = hi(i) = 0;
    cast.apply(step, lo, hi);
    step.settings().max_step = 0.05;
    step.settings().far_distance = kFar;
  }
  void load(const VecX& q) {
    scene->paths.update(q);
    scene->paths.set_chains(step);
  }
  void trial_points(const VecX& q, std::vector<P3>& points) { scene->paths.trial_points(q, points); }
};

struct Wrap {
  std::size_t leg, human;
  double writhe;
};
struct Key {
  const char* name;
  std::vector<Wrap> wraps;
};
/// K1: legs 1 and 2 wrap the left arm, leg 6 the right arm (w = +-0.8: most of a turn each of
/// the short arm paths; the two legs on one arm come close to tangling: their bound matters);
/// K2: they keep their arms, leg 3 wraps the torso (from the human's left), leg 4 the right leg.
const std::vector<Key> kKeys = {
    {"legs 1, 2 round the left arm, 6 the right", {{1, kLArm, 0.8}, {2, kLArm, 0.8}, {6, kRArm, -0.8}}},
    {"+ leg 3 round the torso, 4 the right leg",
     {{1, kLArm, 0.8}, {2, kLArm, 0.8}, {6, kRArm, -0.8}, {3, kTorso, 0.5}, {4, kRLeg, -0.5}}},
};
/// Leg pairs whose |w| exceeds this at a keyframe are tracked in the interpolation too.
constexpr double kTrackLegPair = 0.15;

/// The leg–human pairs that some keyframe targets: tracked in the interpolation.
Pairs wrap_pairs() {
  Pairs p;
  for (const Key& k : kKeys)
    for (const Wrap& w : k.wraps)
      if (std::find(p.begin(), p.end(), std::make_pair(w.leg, w.human)) == p.end()) p.emplace_back(w.leg, w.human);
  return p;
}
/// The pairs tracked in the interpolation: the targeted leg–human pairs, then the leg pairs that
/// some keyframe brings near each other (|w| > kTrackLegPair): their keyframe writhe matrices
/// tell the interpolation how the legs lie against each other (without them the legs of one
/// arm meet their bound on another way than the authoring's and the segment does not settle).
Pairs tracked_pairs(Scene& scene, const std::vector<VecX>& keys) {
  Pairs p = wrap_pairs();
  for (const auto& lp : leg_pairs()) {
    double w = 0;
    for (const VecX& q : keys) {
      const auto P = scene.points(q);
      w = std::max(w, std::abs(topocoords::writhe(P[lp.first], P[lp.second])));
    }
    if (w > kTrackLegPair) p.push_back(lp);
  }
  return p;
}
constexpr int kSegmentFrames = 60, kSettleFrames = 40;
constexpr double kPoseWeight = 1.0;

/// "2-left arm" for a leg–human pair, "1-3" for a pair of legs.
std::string pair_name(const std::pair<std::size_t, std::size_t>& p) {
  return std::to_string(p.first) + "-" + (p.second >= kLArm ? kHumanNames[p.second - kLArm] : std::to_string(p.second));
}

std::vector<Coords> pair_coords(const std::vector<P3>& P, const Pairs& pairs) {
  std::vector<Coords> c;
  for (const auto& p : pairs) c.push_back(topocoords::topology_coordinates(topocoords::writhe_matrix(P[p.first], P[p.second])));
  return c;
}

double max_leg_writhe(const ex::Motion& m, std::pair<std::size_t, std::size_t>* worst, std::size_t* frame) {
  double best = 0;
  for (std::size_t f = 0; f < m.frames(); ++f)
    for (const auto& p : leg_pairs()) {
      const double w = std::abs(topocoords::writhe(m.chain(f, p.first), m.chain(f, p.second)));
      if (w > best) {
        best = w;
        *worst = p;
        *frame = f;
      }
    }
  return best;
}

struct TopologyRun {
  ex::Motion motion;
  std::vector<VecX> last_stepped;
  std::vector<std::size_t> key_frames;  // frame index of each keyframe's snap in the motion
  std::vector<topocoords::SegmentResult<double>> segments;
  std::vector<double> step_ms, qp_ms;
  int not_solved = 0, backtracks = 0;
  double synthesis_ms = 0, skipped = 0;
};

TopologyRun run_topology(Scene& scene, const topocoords::Characters<double>& cast, const std::vector<VecX>& keys) {
  const auto t0 = std::chrono::steady_clock::now();
  SceneStep s(scene, cast);
  const Pairs lh = tracked_pairs(scene, keys);
  std::vector<int> tasks;
  for (const auto& p : lh) tasks.push_back(s.step.add_pair_tracking(s.chain[p.first], s.chain[p.second], 10.0));
  topocoords::KeyframeTrackingOptions<double> options;
  options.frames = kSegmentFrames;
  options.pose_task = s.step.add_kinematic_rows(scene.nq(), topocoords::KinematicMode::Soft, 0.0);
  options.pose_weight = kPoseWeight;
  options.settle_frames = kSettleFrames;
  options.settle_tolerance = 5e-3;
  std::vector<std::vector<Coords>> coordinates;
  for (const VecX& q : keys) {
    const auto P = scene.points(q);
    coordinates.push_back(pair_coords(P, lh));
    std::vector<Eigen::MatrixXd> T;
    for (const auto& p : lh) T.push_back(topocoords::writhe_matrix(P[p.first], P[p.second]));
    options.keyframe_matrices.push_back(T);
  }
  auto load = [&](const VecX& q) { s.load(q); };
  auto points_at = [&](const VecX& q, std::vector<P3>& points) { s.trial_points(q, points); };
  TopologyRun run;
  run.motion.add_frame(scene.points(keys[0]));
  run.key_frames.push_back(0);
  run.last_stepped.resize(keys.size() - 1);
  int segment_seen = 0;
  auto record = [&](int segment, int, const VecX& q) {
    if (segment != segment_seen) {  // the previous segment ended with its snap
      run.key_frames.push_back(run.motion.frames());
      run.motion.add_frame(scene.points(keys[static_cast<std::size_t>(segment)]));
      segment_seen = segment;
    }
    run.last_stepped[static_cast<std::size_t>(segment)] = q;
    run.motion.add_frame(scene.points(q));
    const auto& r = s.step.report();
    run.step_ms.push_back(1e3 * r.time_total);
    run.qp_ms.push_back(1e3 * r.time_qp);
    if (r.status != topocoords::StepStatus::Solved) ++run.not_solved;
    run.backtracks += r.backtracks;
    run.skipped += static_cast<double>(r.skipped_pairs);
  };
  run.segments = topocoords::track_keyframes(s.step, tasks, keys, coordinates, load, options, record, points_at);
  run.key_frames.push_back(run.motion.frames());
  run.motion.add_frame(scene.points(keys.back()));  // the last snap
  run.synthesis_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!run.step_ms.empty()) run.skipped /= static_cast<double>(run.step_ms.size());
  return run;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

std::vector<std::string> chain_names() {
  std::vector<std::string> n;
  for (int i = 0; i < kLegs; ++i) n.push_back("leg " + std::to_string(i));
  for (const char* h : kHumanNames) n.push_back(std::string("human ") + h);
  return n;
}

}  // namespace

int main(int argc, char** argv) {
  long active = 0;
  const ex::Options opt = ex::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet] [--active 0|1]",
                                            {{"--active", &active}});
  if (opt.help) return 0;
  if (!opt.ok) return 2;
  if (active > 1) {
    std::fprintf(stderr, "%s: --active takes 0 (the octopus moves) or 1 (both move)\n", argv[0]);
    return 2;
  }
  Scene scene;
  const VecX q_rest = rest_pose(scene);
  topocoords::Characters<double> cast(scene.nq());
  const int octopus = cast.add(0, scene.n_oct);                         // the first added moves
  const int human = cast.add(scene.n_oct, scene.nq() - scene.n_oct);   // constrained by default
  (void)octopus;
  if (active == 1) cast.set_moving(human, true);

  // ---- authoring: two keyframes from writhe targets of leg–limb pairs ----
  const auto t_author = std::chrono::steady_clock::now();
  SceneStep author(scene, cast);
  const Pairs lh = leg_human_pairs();
  std::vector<int> writhe_task(lh.size(), -1);
  for (const Key& k : kKeys)
    for (const Wrap& w : k.wraps) {
      int& t = writhe_task[lh_index(w.leg, w.human)];
      if (t >= 0) continue;
      t = author.step.add_writhe_tracking({{author.chain[w.leg], author.chain[w.human]}}, {1.0}, 0.0);
      author.step.set_writhe_target(t, 0.0);  // every task needs a target, weighted or not
    }
  auto load = [&](const VecX& q) { author.load(q); };
  auto points_at = [&](const VecX& q, std::vector<P3>& points) { author.trial_points(q, points); };
  std::vector<VecX> keys = {q_rest};
  std::vector<double> author_step_ms;
  std::vector<topocoords::KeyframeResult<double>> authored;
  int reached = 0;
  for (const Key& k : kKeys) {
    std::vector<topocoords::KeyframeTarget<double>> t;
    for (int task : writhe_task)
      if (task >= 0) author.step.set_weight(task, 0.0);
    for (const Wrap& w : k.wraps) {
      const int task = writhe_task[lh_index(w.leg, w.human)];
      author.step.set_weight(task, 10.0);
      author.step.set_writhe_target(task, w.writhe);
      t.push_back(topocoords::KeyframeTarget<double>::writhe(task, w.writhe));
    }
    authored.push_back(topocoords::make_keyframe(author.step, t, keys.back(), load,
                                                 topocoords::KeyframeAuthoringOptions<double>(),
                                                 [&](int, const VecX&) { author_step_ms.push_back(1e3 * author.step.report().time_total); },
                                                 points_at));
    if (authored.back().status == topocoords::KeyframeStatus::Reached) ++reached;
    keys.push_back(authored.back().q);
  }
  const double author_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_author).count();

  // ---- topology-space motion ----
  const TopologyRun run = run_topology(scene, cast, keys);
  const ex::Motion& topo = run.motion;

  // ---- for comparison: joint-space interpolation of the same keyframes, as many frames ----
  ex::Motion joint;
  joint.add_frame(scene.points(keys[0]));
  for (std::size_t k = 0; k + 1 < keys.size(); ++k)
    for (int f = 1; f <= kSegmentFrames; ++f)
      joint.add_frame(scene.points(topocoords::interpolate_joints(keys[k], keys[k + 1], static_cast<double>(f) / kSegmentFrames)));

  // ---- measurements, from the recorded frames ----
  const auto R = radii();
  const Pairs ll = leg_pairs();
  Pairs leg_arm, leg_torso, leg_leg;
  for (const auto& p : lh) (p.second == kTorso ? leg_torso : p.second == kLArm || p.second == kRArm ? leg_arm : leg_leg).push_back(p);
  const int c_ll = topo.count_contacts(ll, R), c_la = topo.count_contacts(leg_arm, R);
  const int c_lt = topo.count_contacts(leg_torso, R), c_lg = topo.count_contacts(leg_leg, R);
  const int contacts = c_ll + c_la + c_lt + c_lg;
  const int j_ll = joint.count_contacts(ll, R), j_la = joint.count_contacts(leg_arm, R);
  const int j_lt = joint.count_contacts(leg_torso, R), j_lg = joint.count_contacts(leg_leg, R);
  const int joint_contacts = j_ll + j_la + j_lt + j_lg;
  std::pair<std::size_t, std::size_t> joint_worst{0, 0};
  std::size_t joint_worst_frame = 0;
  const double joint_max_w = max_leg_writhe(joint, &joint_worst, &joint_worst_frame);
  const double clear_ll = topo.min_swept_clearance(ll, R), clear_lh = topo.min_swept_clearance(lh, R);
  std::pair<std::size_t, std::size_t> worst{0, 0};
  std::size_t worst_frame = 0;
  const double max_w = max_leg_writhe(topo, &worst, &worst_frame);
  double max_keyframe_error = 0;
  const Pairs wp = tracked_pairs(scene, keys);
  for (std::size_t k = 0; k < run.last_stepped.size(); ++k) {
    const auto want = pair_coords(scene.points(keys[k + 1]), wp);
    const auto got = pair_coords(scene.points(run.last_stepped[k]), wp);
    for (std::size_t p = 0; p < wp.size(); ++p) max_keyframe_error = std::max(max_keyframe_error, std::abs(got[p].writhe - want[p].writhe));
  }
  const double step_ms_median = median(run.step_ms);
  const double step_ms_max = run.step_ms.empty() ? 0 : *std::max_element(run.step_ms.begin(), run.step_ms.end());

  if (!opt.quiet) {
    std::printf("octopus_human: Fig. 2c of Ho & Komura 2009 (octopus 8 legs x 12 gimbals = %ld DOF at q[0, %ld), "
                "humanoid 42 DOF at q[%ld, %ld); %s)\n\n",
                static_cast<long>(scene.n_oct), static_cast<long>(scene.n_oct), static_cast<long>(scene.n_oct),
                static_cast<long>(scene.nq()), active == 1 ? "both characters move (human: arms only)" : "octopus active, human constrained");
    std::printf("keyframe                                         targets (leg-path w)                       status       frames  reached w\n");
    {
      const auto c0 = pair_coords(scene.points(keys[0]), wp);
      std::string w0;
      for (std::size_t p = 0; p < c0.size(); ++p) {
        char b[64];
        std::snprintf(b, sizeof b, "%s %+.3f  ", pair_name(wp[p]).c_str(), c0[p].writhe);
        w0 += b;
      }
      std::printf("0  rest: %s\n", w0.c_str());
    }
    for (std::size_t k = 0; k < kKeys.size(); ++k) {
      std::string tg, got;
      const auto c = pair_coords(scene.points(keys[k + 1]), lh);
      for (const Wrap& w : kKeys[k].wraps) {
        char b[64];
        std::snprintf(b, sizeof b, "%zu-%s %+.2f  ", w.leg, kHumanNames[w.human - kLArm], w.writhe);
        tg += b;
        std::snprintf(b, sizeof b, "%+.3f ", c[lh_index(w.leg, w.human)].writhe);
        got += b;
      }
      std::printf("K%zu %-46s %-42s %-12s %6d  %s\n", k + 1, kKeys[k].name, tg.c_str(),
                  topocoords::to_string(authored[k].status), authored[k].frames, got.c_str());
    }
    double human_moved = 0;
    for (const VecX& q : keys) human_moved = std::max(human_moved, (q - q_rest).tail(scene.nq() - scene.n_oct).cwiseAbs().maxCoeff());
    std::printf("authoring: %.0f ms, %zu steps, step median %.3f ms; the human's joints moved by at most %.3f rad\n\n",
                author_ms, author_step_ms.size(), median(author_step_ms), human_moved);
    std::printf("topology-space motion: %zu frames, %zu steps (%d not Solved, %d certification halvings), "
                "far rule (D_far = %.2f m) skipped %.1f of 68 pairs per step\n",
                topo.frames(), run.step_ms.size(), run.not_solved, run.backtracks, kFar, run.skipped);
    for (std::size_t k = 0; k < run.segments.size(); ++k)
      std::printf("  segment %zu: %d steps (%d settling), gap to the keyframe before its snap %.1e rad\n", k + 1,
                  run.segments[k].frames, run.segments[k].settle_frames, run.segments[k].max_pose_gap);
    std::printf("\ncontacts (swept)   leg-leg %d   leg-arm %d   leg-torso %d   leg-human leg %d   total %d\n", c_ll, c_la,
                c_lt, c_lg, contacts);
    std::printf("  joint space (interpolate_joints, %d frames a segment): leg-leg %d   leg-arm %d   leg-torso %d   "
                "leg-human leg %d   total %d; max |leg-pair writhe| %.4f\n",
                kSegmentFrames, j_ll, j_la, j_lt, j_lg, joint_contacts, joint_max_w);
    for (const auto& p : lh) {
      const auto events = joint.contact_events(p.first, p.second, R[p.first] + R[p.second]);
      if (!events.empty())
        std::printf("    leg %zu - %s: %zu contacts, frames %zu-%zu (keyframes at %d, %d)\n", p.first,
                    kHumanNames[p.second - kLArm], events.size(), events.front().frame, events.back().frame + 1,
                    kSegmentFrames, 2 * kSegmentFrames);
    }
    std::printf("min clearance      leg-leg %+.4f m   leg-human %+.4f m (certified, surface to surface)\n", clear_ll, clear_lh);
    std::printf("max |leg-pair writhe| %.4f (legs %zu, %zu at frame %zu; bound %.1f, tolerance 0)\n", max_w, worst.first,
                worst.second, worst_frame, kLimit);
    std::printf("keyframe error (bar 0.05): %.4f; w at each keyframe's last stepped frame (keyframe's w):\n", max_keyframe_error);
    for (std::size_t k = 0; k < run.last_stepped.size(); ++k) {
      const auto want = pair_coords(scene.points(keys[k + 1]), wp);
      const auto got = pair_coords(scene.points(run.last_stepped[k]), wp);
      std::printf("  K%zu", k + 1);
      for (std::size_t p = 0; p < wp.size(); ++p)
        std::printf("   %s %+.3f (%+.3f)", pair_name(wp[p]).c_str(), got[p].writhe, want[p].writhe);
      std::printf("\n");
    }
    std::printf("timing: step median %.3f ms (its QP %.3f ms), max %.3f ms; synthesis %.0f ms (%zu steps)\n", step_ms_median,
                median(run.qp_ms), step_ms_max, run.synthesis_ms, run.step_ms.size());
  }
  if (!opt.frames_path.empty()) {
    ex::SidecarInfo side = ex::sidecar_for(topo, "octopus_human: topology-space interpolation", chain_names(), lh,
                                           std::vector<bool>(kChains, false));
    side.radii = R;
    if (!ex::write_motion(opt.frames_path, topo, side)) return 1;
    if (!opt.quiet) std::printf("wrote %s (and its .json)\n", opt.frames_path.c_str());
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title = "octopus_human: an octopus tangles its legs with a human (Ho & Komura 2009, Fig. 2c)";
    char sub[260];
    std::snprintf(sub, sizeof sub, "rest -> K1 (legs 1, 2 round the left arm, 6 round the right) -> K2 (+ leg 3 round the "
                  "torso, 4 round the right leg); %s. Contacts %d, max |leg-pair writhe| %.4f <= 0.5.",
                  active == 1 ? "both characters move" : "the human is constrained", contacts, max_w);
    so.subtitle = sub;
    // front: rest, K1, the middle of the second segment, K2; from above: K1 and K2
    const std::vector<std::size_t> f = {run.key_frames[0], run.key_frames[1], (run.key_frames[1] + run.key_frames[2]) / 2,
                                        run.key_frames[2]};
    so.row_frames = {f, {run.key_frames[1], run.key_frames[2]}};
    so.trail = 2;
    so.row_titles = {"from the front, on the human's left, a little above", "from above (the human faces down the page)"};
    so.panel = 280;
    so.chain_names = chain_names();
    so.colours.assign(kChains, 8);
    for (std::size_t c = 0; c < kLegs; ++c) so.colours[c] = c;
    so.chain_names[kLArm] = "human";
    so.view = ex::view_from(15, 35);
    // two rows of the same motion, two views: the SVG takes one view, so the second row is a
    // rotated copy of the motion (so.view * turn = the view from above)
    ex::Motion rotated;
    const Eigen::Matrix3d turn = so.view.transpose() * ex::view_from(80, 0);
    for (std::size_t fr = 0; fr < topo.frames(); ++fr) {
      ex::Motion::Frame chains;
      for (std::size_t c = 0; c < topo.chains(fr); ++c) chains.push_back(turn * topo.chain(fr, c));
      rotated.add_frame(chains);
    }
    if (!ex::svg_motions({&topo, &rotated}, so).write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }
  const bool ok = reached == 2 && contacts == 0 && max_w <= kLimit;
  std::printf("RESULT octopus_human keyframes=2 reached=%d contacts=%d max_leg_pair_writhe=%.4f step_ms_median=%.3f "
              "max_keyframe_error=%.4f min_clearance=%.4f synthesis_ms=%.0f steps=%zu joint_contacts=%d\n",
              reached, contacts, max_w, step_ms_median, max_keyframe_error, std::min(clear_ll, clear_lh),
              run.synthesis_ms, run.step_ms.size(), joint_contacts);
  return ok ? 0 : 1;
}
