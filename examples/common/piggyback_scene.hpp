// examples/common/piggyback_scene.hpp — the scene of the `piggyback` example (Fig. 13c of Ho &
// Komura 2009: one character carries another on its back), shared with any binary that wants
// the same problem (a global planner's comparison): bodies, paths, radii, contact pairs, joint
// limits, the coordinates that move, the authored keyframes and the topology-space synthesis.
// Never part of the library.
//
//   PiggyScene scene;                  // two humanoids in one q (84) and their 13 paths
//   scene.points(q)                    // the 13 chains at q (PiggyChain order)
//   scene.lower_limits(), upper_limits()   // joint limits (84 each)
//   scene.moving_coordinates()         // the 44 coordinates that move; the others stay at 0
//   piggy_radii(), piggy_pairs()       // capsule radius per chain; the 48 contact pairs
//   piggy_pair_groups()                // the same pairs in named groups
//   piggy_holds(), piggy_hold_pairs()  // the hold pairs and the keyframes between which they hold
//   piggy_keyframes(scene).q           // rest + K1 .. K4 (84 each), authored by make_keyframe
//   piggy_topology(scene, keys)        // the topology-space motion (Motion, per-frame segment)
//
// q[0, 42) is the carrier (make_humanoid: pelvis fixed at (0, 0, 0.95), facing +x), q[42, 84)
// the rider (add_humanoid, pelvis fixed at (-0.25, 0, 1.20): 0.25 m behind and 0.25 m above the
// carrier's, facing +x). Which coordinates move (piggy_step_limits): the carrier's arms
// (clavicle, shoulder, elbow, wrist: 8 a side), the rider's arms (8 a side) and legs (hip, knee,
// ankle: 6 a side); both trunks and heads, the carrier's legs and both toes are frozen (the
// carrier stands). Who moves in a step is topocoords::Characters (piggy_cast: 0 = carrier,
// 1 = rider): authoring moves one character at a time (section 4.1: the other is constrained),
// the topology-space interpolation moves both.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "common/motion.hpp"
#include "topocoords/characters.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/interpolate.hpp"
#include "topocoords/keyframe.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/paths.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace topocoords_examples {

constexpr double kPiggyArmRadius = 0.04;
constexpr double kPiggyTorsoRadius = 0.09;
constexpr double kPiggyLegRadius = 0.06;
constexpr Eigen::Index kPiggyCoordinates = 84;  ///< carrier q[0, 42), rider q[42, 84)
constexpr Eigen::Index kRiderFirst = 42;

/// The chains of the scene (path k = chain k of every step and of the recorded motions).
enum PiggyChain : std::size_t {
  kCarrierLeftArm,  ///< shoulder -> elbow -> wrist -> hand tip (0.04 m)
  kCarrierRightArm,
  kCarrierTrunk,    ///< pelvis -> spine -> chest -> neck base (0.09 m)
  kCarrierHead,     ///< neck base -> head -> head top (0.09 m)
  kCarrierLeftLeg,  ///< hip -> knee -> ankle -> toe -> toe tip (0.06 m; frozen: it stands)
  kCarrierRightLeg,
  kRiderLeftArm,  ///< as the carrier's
  kRiderRightArm,
  kRiderTorso,      ///< pelvis -> head top (0.09 m)
  kRiderLeftThigh,  ///< hip -> knee (0.06 m)
  kRiderRightThigh,
  kRiderLeftShin,  ///< knee -> ankle -> toe -> toe tip (0.06 m)
  kRiderRightShin,
  kPiggyChains
};

using PiggyPairs = std::vector<std::pair<std::size_t, std::size_t>>;

inline std::vector<std::string> piggy_chain_names() {
  return {"carrier L arm", "carrier R arm", "carrier trunk", "carrier neck/head", "carrier L leg",
          "carrier R leg", "rider L arm",   "rider R arm",   "rider torso",       "rider L thigh",
          "rider R thigh", "rider L shin",  "rider R shin"};
}

inline std::vector<double> piggy_radii() {
  const double a = kPiggyArmRadius, t = kPiggyTorsoRadius, l = kPiggyLegRadius;
  return {a, a, t, t, l, l, a, a, t, l, l, l, l};
}

/// The pairs that can touch, in groups (48 in all): the contact pairs of the measurements, the
/// guarded and tracked pairs of the steps. Left out: pairs of one body that meet at a joint
/// (trunk-head, leg-trunk, thigh-shin, the carrier's two legs) and pairs of frozen chains only.
inline std::vector<std::pair<std::string, PiggyPairs>> piggy_pair_groups() {
  using P = PiggyPairs;
  return {
      {"carrier's own", P{{kCarrierLeftArm, kCarrierRightArm},
                          {kCarrierLeftArm, kCarrierTrunk},
                          {kCarrierRightArm, kCarrierTrunk},
                          {kCarrierLeftArm, kCarrierHead},
                          {kCarrierRightArm, kCarrierHead},
                          {kCarrierLeftArm, kCarrierLeftLeg},
                          {kCarrierRightArm, kCarrierRightLeg}}},
      {"rider's own", P{{kRiderLeftArm, kRiderRightArm},
                        {kRiderLeftArm, kRiderTorso},
                        {kRiderRightArm, kRiderTorso},
                        {kRiderLeftArm, kRiderLeftThigh},
                        {kRiderRightArm, kRiderRightThigh},
                        {kRiderLeftArm, kRiderLeftShin},
                        {kRiderRightArm, kRiderRightShin},
                        {kRiderLeftThigh, kRiderRightThigh},
                        {kRiderLeftShin, kRiderRightShin}}},
      {"carrier arm - rider leg", P{{kCarrierLeftArm, kRiderLeftThigh},
                                    {kCarrierRightArm, kRiderRightThigh},
                                    {kCarrierLeftArm, kRiderRightThigh},
                                    {kCarrierRightArm, kRiderLeftThigh},
                                    {kCarrierLeftArm, kRiderLeftShin},
                                    {kCarrierRightArm, kRiderRightShin},
                                    {kCarrierLeftArm, kRiderRightShin},
                                    {kCarrierRightArm, kRiderLeftShin}}},
      {"rider arm - carrier trunk/neck", P{{kRiderLeftArm, kCarrierHead},
                                           {kRiderRightArm, kCarrierHead},
                                           {kRiderLeftArm, kCarrierTrunk},
                                           {kRiderRightArm, kCarrierTrunk}}},
      {"arm - arm", P{{kCarrierLeftArm, kRiderLeftArm},
                      {kCarrierLeftArm, kRiderRightArm},
                      {kCarrierRightArm, kRiderLeftArm},
                      {kCarrierRightArm, kRiderRightArm}}},
      {"torsos, rider legs - carrier body", P{{kCarrierLeftArm, kRiderTorso},
                                              {kCarrierRightArm, kRiderTorso},
                                              {kCarrierTrunk, kRiderTorso},
                                              {kCarrierHead, kRiderTorso},
                                              {kCarrierTrunk, kRiderLeftThigh},
                                              {kCarrierTrunk, kRiderRightThigh},
                                              {kCarrierTrunk, kRiderLeftShin},
                                              {kCarrierTrunk, kRiderRightShin},
                                              {kCarrierLeftLeg, kRiderLeftThigh},
                                              {kCarrierRightLeg, kRiderRightThigh},
                                              {kCarrierLeftLeg, kRiderRightThigh},
                                              {kCarrierRightLeg, kRiderLeftThigh},
                                              {kCarrierLeftLeg, kRiderLeftShin},
                                              {kCarrierRightLeg, kRiderRightShin},
                                              {kCarrierLeftLeg, kRiderRightShin},
                                              {kCarrierRightLeg, kRiderLeftShin}}},
  };
}

/// Every pair of piggy_pair_groups, in order.
inline PiggyPairs piggy_pairs() {
  PiggyPairs all;
  for (const auto& g : piggy_pair_groups()) all.insert(all.end(), g.second.begin(), g.second.end());
  return all;
}

/// Where the rider's pelvis is fixed (the carrier's is at (0, 0, 0.95)).
inline Eigen::Vector3d rider_pelvis() { return Eigen::Vector3d(-0.25, 0, 1.20); }

/// The two characters, their paths and their limits.
struct PiggyScene {
  topocoords::KinematicTree<double> carrier = topocoords::make_humanoid<double>(), rider;
  topocoords::Paths<double> paths{kPiggyCoordinates};
  std::vector<int> path;  // path of chain k (PiggyChain order)

  PiggyScene() {
    topocoords::add_humanoid<double>(rider, topocoords::kRootLink, Eigen::Matrix3d::Identity(),
                                     rider_pelvis());
    const int mc = paths.add_model(carrier, 0), mr = paths.add_model(rider, kRiderFirst);
    const auto add = [this](int m, const topocoords::KinematicTree<double>& t, const char* a,
                            const char* b) {
      path.push_back(paths.add_path(m, topocoords::point_path(t, t.find_link(a), t.find_link(b))));
    };
    add(mc, carrier, "l_shoulder", "l_hand_tip");
    add(mc, carrier, "r_shoulder", "r_hand_tip");
    add(mc, carrier, "pelvis", "neck");
    add(mc, carrier, "neck", "head_top");
    add(mc, carrier, "l_hip", "l_toe_tip");
    add(mc, carrier, "r_hip", "r_toe_tip");
    add(mr, rider, "l_shoulder", "l_hand_tip");
    add(mr, rider, "r_shoulder", "r_hand_tip");
    add(mr, rider, "pelvis", "head_top");
    add(mr, rider, "l_hip", "l_knee");
    add(mr, rider, "r_hip", "r_knee");
    add(mr, rider, "l_knee", "l_toe_tip");
    add(mr, rider, "r_knee", "r_toe_tip");
  }
  PiggyScene(const PiggyScene&) = delete;  // the Paths point at the trees
  PiggyScene& operator=(const PiggyScene&) = delete;

  static Eigen::Index nq() { return kPiggyCoordinates; }
  /// Coordinate k of link `link`'s joint: the carrier's (rider = false) or the rider's, in q.
  Eigen::Index coordinate(bool of_rider, const std::string& link, int k) const {
    const topocoords::KinematicTree<double>& t = of_rider ? rider : carrier;
    return (of_rider ? kRiderFirst : 0) + t.joint(t.find_link(link)).first_coordinate + k;
  }
  Eigen::VectorXd lower_limits() const {
    Eigen::VectorXd l(nq());
    l << carrier.lower_limits(), rider.lower_limits();
    return l;
  }
  Eigen::VectorXd upper_limits() const {
    Eigen::VectorXd u(nq());
    u << carrier.upper_limits(), rider.upper_limits();
    return u;
  }
  /// Every chain's points at q (PiggyChain order).
  std::vector<Eigen::Matrix3Xd> points(const Eigen::VectorXd& q) {
    paths.update(q);
    std::vector<Eigen::Matrix3Xd> P;
    for (int p : path) P.push_back(paths.points(p));
    return P;
  }
  /// The coordinates that may move: true for the carrier's arms, the rider's arms and legs.
  std::vector<bool> movable() const {
    std::vector<bool> m(static_cast<std::size_t>(nq()), false);
    const auto span = [&](bool of_rider, const std::string& first, const std::string& last,
                          int last_dof) {
      for (Eigen::Index i = coordinate(of_rider, first, 0);
           i <= coordinate(of_rider, last, last_dof - 1); ++i)
        m[static_cast<std::size_t>(i)] = true;
    };
    for (const char* s : {"l_", "r_"}) {
      const std::string side(s);
      span(false, side + "clavicle", side + "wrist", 2);
      span(true, side + "clavicle", side + "wrist", 2);
      span(true, side + "hip", side + "ankle", 2);
    }
    return m;
  }
  /// The indices of the coordinates that may move (44: 8 per arm, 6 per rider leg), ascending.
  std::vector<Eigen::Index> moving_coordinates() const {
    std::vector<Eigen::Index> idx;
    const std::vector<bool> m = movable();
    for (Eigen::Index i = 0; i < nq(); ++i)
      if (m[static_cast<std::size_t>(i)]) idx.push_back(i);
    return idx;
  }
  /// The rest pose: the carrier stands, its arms down and forward, elbows bent (hands in front
  /// of the chest); the rider sits high on its back, thighs forward and spread round the
  /// carrier's waist, knees bent (shins hanging), arms open to the sides and forward, elbows
  /// bent, ready to hug.
  Eigen::VectorXd rest_pose() const {
    Eigen::VectorXd q = Eigen::VectorXd::Zero(nq());
    for (const char* s : {"l_", "r_"}) {
      const std::string side(s);
      q(coordinate(false, side + "shoulder", 0)) = -1.2;  // arms down
      q(coordinate(false, side + "shoulder", 2)) = -0.5;  // and forward
      q(coordinate(false, side + "elbow", 0)) = 1.9;
      q(coordinate(true, side + "shoulder", 0)) = -0.6;
      q(coordinate(true, side + "shoulder", 2)) = -0.6;
      q(coordinate(true, side + "elbow", 0)) = 1.5;
      q(coordinate(true, side + "hip", 0)) = -1.3;  // thighs forward
      q(coordinate(true, side + "hip", 2)) = 0.35;  // and spread
      q(coordinate(true, side + "knee", 0)) = 1.3;  // shins hanging
    }
    return q;
  }
};

/// The step limits of the scene: 0 on every coordinate that never moves (PiggyScene::movable),
/// +-1e9 elsewhere; Characters::apply adds the constrained character's block.
inline std::pair<Eigen::VectorXd, Eigen::VectorXd> piggy_step_limits(const PiggyScene& s) {
  Eigen::VectorXd lo = Eigen::VectorXd::Constant(s.nq(), -1e9),
                  hi = Eigen::VectorXd::Constant(s.nq(), 1e9);
  const std::vector<bool> m = s.movable();
  for (Eigen::Index i = 0; i < s.nq(); ++i)
    if (!m[static_cast<std::size_t>(i)]) lo(i) = hi(i) = 0;
  return {lo, hi};
}

/// The characters of the scene's steps: 0 = the carrier (q[0, 42)), 1 = the rider (q[42, 84)).
inline topocoords::Characters<double> piggy_cast() {
  topocoords::Characters<double> cast(kPiggyCoordinates);
  cast.add(0, kRiderFirst);
  cast.add(kRiderFirst, kPiggyCoordinates - kRiderFirst);
  return cast;
}

/// A step on the scene: chain k = path k, radii, joint limits, the scene's step limits with the
/// characters' setting `cast` applied, trust region 0.05 rad. No task yet.
struct PiggyStep {
  topocoords::TopologyStep<double> step{kPiggyCoordinates};
  PiggyScene* scene;
  std::vector<int> chain;

  PiggyStep(PiggyScene& s, const topocoords::Characters<double>& cast) : scene(&s) {
    for (int p : s.path) chain.push_back(s.paths.add_chain_to(step, p));
    const std::vector<double> r = piggy_radii();
    for (std::size_t c = 0; c < chain.size(); ++c) step.set_chain_radius(chain[c], r[c]);
    step.set_joint_limits(s.lower_limits(), s.upper_limits());
    set_cast(cast);
    step.settings().max_step = 0.05;
  }
  /// Who moves: the scene's limits with cast's constrained characters frozen.
  void set_cast(const topocoords::Characters<double>& cast) {
    const auto lim = piggy_step_limits(*scene);
    cast.apply(step, lim.first, lim.second);
  }
  void load(const Eigen::VectorXd& q) {
    scene->paths.update(q);
    scene->paths.set_chains(step);
  }
  void trial_points(const Eigen::VectorXd& q, std::vector<Eigen::Matrix3Xd>& points) {
    scene->paths.trial_points(q, points);
  }
};

/// One authored keyframe: who moves while it is authored and its writhe targets (pair, w).
struct PiggyKeySpec {
  const char* name;
  int active;  ///< 0: the carrier moves (the rider constrained), 1: the rider moves
  std::vector<std::pair<std::pair<std::size_t, std::size_t>, double>> targets;
};

/// K1: the rider's arms round the carrier's neck (the rider moves); K2: the carrier's arms round
/// the rider's thighs (the carrier moves); K3: the rider's right arm slides down round the
/// carrier's chest, its left arm stays round the neck and the legs keep the carrier's hold (the
/// rider moves); K4: the carrier's arms wrap further round the thighs, its hands under them by
/// the knees (the carrier moves). Measured in docs/scenes.md ("piggyback").
inline std::vector<PiggyKeySpec> piggy_key_specs() {
  return {
      {"rider's arms round the carrier's neck",
       1,
       {{{kRiderLeftArm, kCarrierHead}, -0.35}, {{kRiderRightArm, kCarrierHead}, 0.35}}},
      {"carrier's arms round the rider's thighs",
       0,
       {{{kCarrierLeftArm, kRiderLeftThigh}, -0.35}, {{kCarrierRightArm, kRiderRightThigh}, 0.35}}},
      {"rider's right arm down round the chest",
       1,
       {{{kRiderLeftArm, kCarrierHead}, -0.35},
        {{kRiderRightArm, kCarrierTrunk}, 0.20},
        {{kCarrierLeftArm, kRiderLeftThigh}, -0.35},
        {{kCarrierRightArm, kRiderRightThigh}, 0.35}}},
      {"carrier's hands under the knees",
       0,
       {{{kCarrierLeftArm, kRiderLeftThigh}, -0.50}, {{kCarrierRightArm, kRiderRightThigh}, 0.50}}},
  };
}

/// A hold: a pair that should stay wrapped from keyframe `from` to keyframe `to` (1-based,
/// inclusive: the frames from K_from's to K_to's).
struct PiggyHold {
  std::pair<std::size_t, std::size_t> pair;
  int from, to;
};

/// The carrier's arms hold the thighs from K2 on; the rider's left arm holds the neck from K1
/// on, its right arm the neck from K1 to K2 and the chest from K3 on.
inline std::vector<PiggyHold> piggy_holds() {
  return {{{kCarrierLeftArm, kRiderLeftThigh}, 2, 4},
          {{kCarrierRightArm, kRiderRightThigh}, 2, 4},
          {{kRiderLeftArm, kCarrierHead}, 1, 4},
          {{kRiderRightArm, kCarrierHead}, 1, 2},
          {{kRiderRightArm, kCarrierTrunk}, 3, 4}};
}

/// The hold pairs, each once (the pairs whose writhe a planner comparison follows).
inline PiggyPairs piggy_hold_pairs() {
  PiggyPairs p;
  for (const PiggyHold& h : piggy_holds())
    if (std::find(p.begin(), p.end(), h.pair) == p.end()) p.push_back(h.pair);
  return p;
}

/// The keyframes: q[0] the rest pose, q[k] keyframe k (84 each), authored by make_keyframe with
/// the writhe targets of piggy_key_specs, each from the one before, with only the spec's active
/// character moving (Characters::set_active, section 4.1).
struct PiggyKeys {
  std::vector<Eigen::VectorXd> q;
  std::vector<topocoords::KeyframeResult<double>> authored;
  int reached = 0;
};

/// one_at_a_time = false: both characters move while every keyframe is authored (the setting
/// section 4.1 switches; the example's default is one at a time). q_rest_in: the rest pose
/// (empty: scene.rest_pose()).
inline PiggyKeys piggy_keyframes(PiggyScene& scene,
                                 const std::vector<PiggyKeySpec>& specs = piggy_key_specs(),
                                 const Eigen::VectorXd& q_rest_in = Eigen::VectorXd(),
                                 bool one_at_a_time = true) {
  topocoords::Characters<double> cast = piggy_cast();
  PiggyStep s(scene, cast);
  const PiggyPairs pairs = piggy_pairs();
  std::vector<int> task;  // one writhe task per pair (weight 0 unless a keyframe targets it)
  for (const auto& p : pairs) {
    task.push_back(s.step.add_writhe_tracking({{s.chain[p.first], s.chain[p.second]}}, {1.0}, 0.0));
    s.step.set_writhe_target(task.back(), 0.0);  // every writhe task needs a target to solve
  }
  const Eigen::VectorXd q_rest = q_rest_in.size() == scene.nq() ? q_rest_in : scene.rest_pose();
  const int rest_task =
      s.step.add_kinematic_rows(scene.nq(), topocoords::KinematicMode::Soft, 0.005);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(scene.nq(), scene.nq());
  auto load = [&](const Eigen::VectorXd& q) {
    s.load(q);
    s.step.set_kinematic_rows(rest_task, I, q_rest - q);
  };
  auto points_at = [&](const Eigen::VectorXd& q, std::vector<Eigen::Matrix3Xd>& P) {
    s.trial_points(q, P);
  };
  PiggyKeys keys;
  keys.q.push_back(q_rest);
  for (const PiggyKeySpec& spec : specs) {
    cast.set_active(spec.active);
    if (!one_at_a_time) cast.set_moving(1 - spec.active, true);
    s.set_cast(cast);
    for (int t : task) s.step.set_weight(t, 0.0);
    std::vector<topocoords::KeyframeTarget<double>> targets;
    for (const auto& tw : spec.targets) {
      std::size_t k = 0;
      while (pairs[k] != tw.first) ++k;
      s.step.set_weight(task[k], 10.0);
      targets.push_back(topocoords::KeyframeTarget<double>::writhe(task[k], tw.second));
    }
    keys.authored.push_back(topocoords::make_keyframe(
        s.step, targets, keys.q.back(), load, topocoords::KeyframeAuthoringOptions<double>(),
        [](int, const Eigen::VectorXd&) {}, points_at));
    if (keys.authored.back().status == topocoords::KeyframeStatus::Reached) ++keys.reached;
    keys.q.push_back(keys.authored.back().q);
  }
  return keys;
}

/// The topology-space motion through the keyframes (both characters move): frame 0 = keys[0],
/// one frame per step, each segment's snap to its keyframe; the last stepped pose of each
/// segment (the measurements' "keyframe frame") and its index in the motion.
struct PiggyTopology {
  Motion motion;
  std::vector<Eigen::VectorXd> last_stepped;
  std::vector<std::size_t> last_stepped_frame, key_frame;  // per segment: last step, snap
  std::vector<int> segment;  // per frame f: the segment of the motion from f - 1 to f (frame 0: 0)
  std::vector<topocoords::SegmentResult<double>> segments;
  int not_solved = 0, backtracks = 0;
};

/// track_keyframes rest -> K1 .. K4: pair tracking (weight 10) of every pair of piggy_pairs with
/// the keyframes' own writhe matrices, a soft pose pull to the segment's keyframe (10 t^2), 60
/// steps a segment plus up to 40 settling steps, each certified on the forward kinematics.
/// Both characters move (Characters::set_moving).
inline PiggyTopology piggy_topology(PiggyScene& scene, const std::vector<Eigen::VectorXd>& keys) {
  topocoords::Characters<double> cast = piggy_cast();
  cast.set_moving(1, true);
  PiggyStep s(scene, cast);
  const PiggyPairs pairs = piggy_pairs();
  std::vector<int> tasks;
  for (const auto& p : pairs)
    tasks.push_back(s.step.add_pair_tracking(s.chain[p.first], s.chain[p.second], 10.0));
  topocoords::KeyframeTrackingOptions<double> options;
  options.frames = 60;
  options.pose_task = s.step.add_kinematic_rows(scene.nq(), topocoords::KinematicMode::Soft, 0.0);
  options.pose_weight = 10.0;
  options.settle_frames = 40;
  options.settle_tolerance = 1e-3;
  std::vector<std::vector<topocoords::TopologyCoordinates<double>>> coordinates;
  for (const Eigen::VectorXd& q : keys) {
    const auto P = scene.points(q);
    std::vector<topocoords::TopologyCoordinates<double>> c;
    std::vector<Eigen::MatrixXd> T;
    for (const auto& p : pairs) {
      T.push_back(topocoords::writhe_matrix(P[p.first], P[p.second]));
      c.push_back(topocoords::topology_coordinates(T.back()));
    }
    coordinates.push_back(c);
    options.keyframe_matrices.push_back(T);
  }
  auto load = [&](const Eigen::VectorXd& q) { s.load(q); };
  auto points_at = [&](const Eigen::VectorXd& q, std::vector<Eigen::Matrix3Xd>& P) {
    s.trial_points(q, P);
  };
  PiggyTopology run;
  run.motion.add_frame(scene.points(keys[0]));
  run.segment.push_back(0);
  run.last_stepped.resize(keys.size() - 1);
  run.last_stepped_frame.resize(keys.size() - 1);
  int segment_seen = 0;
  auto record = [&](int segment, int, const Eigen::VectorXd& q) {
    if (segment != segment_seen) {  // the previous segment ended with its snap
      run.key_frame.push_back(run.motion.frames());
      run.motion.add_frame(scene.points(keys[static_cast<std::size_t>(segment)]));
      run.segment.push_back(segment_seen);
      segment_seen = segment;
    }
    run.last_stepped[static_cast<std::size_t>(segment)] = q;
    run.last_stepped_frame[static_cast<std::size_t>(segment)] = run.motion.frames();
    run.motion.add_frame(scene.points(q));
    run.segment.push_back(segment);
    const auto& r = s.step.report();
    if (r.status != topocoords::StepStatus::Solved) ++run.not_solved;
    run.backtracks += r.backtracks;
  };
  run.segments = topocoords::track_keyframes(s.step, tasks, keys, coordinates, load, options,
                                             record, points_at);
  run.key_frame.push_back(run.motion.frames());
  run.motion.add_frame(scene.points(keys.back()));  // the last snap
  run.segment.push_back(segment_seen);
  return run;
}

}  // namespace topocoords_examples
