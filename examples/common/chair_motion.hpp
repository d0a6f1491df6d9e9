// examples/common/chair_motion.hpp — the keyframes and the topology-space motion of the `chair`
// example (Fig. 14 left, 15 of Ho & Komura 2009), shared by examples/chair.cpp and
// `planner_baseline` (never part of the library).
//
//   std::vector<ChairHold> kChairHolds                  // the five authored keyframes' targets
//   ChairKeyframes k = author_chair_keyframes(body);    // rest pose, then K1 .. K5 (make_keyframe)
//   ChairTopologyRun r = run_chair_topology(body, k.q, chair_pairs(body.num_pipes()));
//
// Authoring: keyframe k from keyframe k - 1 (the first from the rest pose) by make_keyframe, one
// writhe task per arm-pipe pair (weight 10 on the pairs a keyframe targets, 0 on the others,
// which stay guarded), guards arm-arm and arm-torso, a soft pull towards the rest pose (weight
// 0.005), joint limits, trust region 0.05 rad, each step certified on the forward kinematics.
// Topology motion: track_keyframes through the keyframes, 60 steps a segment plus up to 40
// settling steps; pair tracking (weight 10) of every pair given (the example: all 39) with the
// keyframes' own writhe matrices, a soft pose pull towards the segment's keyframe (weight 10 t^2).
#pragma once

#include <cstddef>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/chair_scene.hpp"
#include "common/motion.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/keyframe.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace topocoords_examples {

/// One authored keyframe: its name and its writhe targets, (arm 0/1, pipe index, w).
struct ChairHold {
  const char* name;
  std::vector<std::pair<std::pair<int, int>, double>> targets;
};

// Pipe indices of make_chair().
constexpr int kChairUprightLeft = 9, kChairUprightRight = 10, kChairRailMiddle = 12, kChairRailTop = 13;

/// K1: both forearms hooked over the top rail; K2: the left arm lets go of the rail and wraps
/// the left upright from outside; K3: the right arm the right upright; K4: the left arm reaches
/// down over the middle rail (its wrap of the upright free to follow); K5: the right arm too.
inline const std::vector<ChairHold> kChairHolds = {
    {"both hands over the top rail", {{{0, kChairRailTop}, 0.30}, {{1, kChairRailTop}, 0.30}}},
    {"left arm round the left upright", {{{0, kChairUprightLeft}, -0.30}, {{1, kChairRailTop}, 0.30}}},
    {"right arm round the right upright", {{{0, kChairUprightLeft}, -0.30}, {{1, kChairUprightRight}, 0.30}}},
    {"left arm over the middle rail", {{{0, kChairRailMiddle}, 0.22}, {{1, kChairUprightRight}, 0.30}}},
    {"right arm over the middle rail", {{{0, kChairRailMiddle}, 0.22}, {{1, kChairRailMiddle}, 0.22}}},
};

/// The topology coordinates of each pair at the points P.
inline std::vector<topocoords::TopologyCoordinates<double>> chair_pair_coords(
    const std::vector<Eigen::Matrix3Xd>& P, const std::vector<std::pair<std::size_t, std::size_t>>& pairs) {
  std::vector<topocoords::TopologyCoordinates<double>> c;
  for (const auto& p : pairs)
    c.push_back(topocoords::topology_coordinates(topocoords::writhe_matrix(P[p.first], P[p.second])));
  return c;
}

/// The rest pose and the five authored keyframes (q), with make_keyframe's results.
struct ChairKeyframes {
  std::vector<Eigen::VectorXd> q;  // rest, K1 .. K5
  std::vector<topocoords::KeyframeResult<double>> authored;
  int reached = 0;
};

inline ChairKeyframes author_chair_keyframes(ChairBody& body) {
  using VecX = Eigen::VectorXd;
  const std::size_t pipes = body.num_pipes();
  const VecX q_rest = body.rest_pose();
  ChairStep author(body);
  std::vector<std::vector<int>> writhe_task(2, std::vector<int>(pipes));
  for (int arm = 0; arm < 2; ++arm)
    for (std::size_t k = 0; k < pipes; ++k) {
      const int t = author.step.add_writhe_tracking({{author.chain[static_cast<std::size_t>(arm)], author.chain[3 + k]}}, {1.0}, 0.0);
      author.step.set_writhe_target(t, 0.0);
      writhe_task[static_cast<std::size_t>(arm)][k] = t;
    }
  for (const auto& p : {std::make_pair(0, 1), std::make_pair(0, 2), std::make_pair(1, 2)})
    author.step.add_guard_pair(author.chain[static_cast<std::size_t>(p.first)], author.chain[static_cast<std::size_t>(p.second)]);
  const int rest_task = author.step.add_kinematic_rows(body.nq(), topocoords::KinematicMode::Soft, 0.005);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(body.nq(), body.nq());
  auto load = [&](const VecX& q) {
    author.load(q);
    author.step.set_kinematic_rows(rest_task, I, q_rest - q);
  };
  auto points_at = [&](const VecX& q, std::vector<Eigen::Matrix3Xd>& points) { author.trial_points(q, points); };
  ChairKeyframes keys;
  keys.q = {q_rest};
  for (const ChairHold& hold : kChairHolds) {
    for (const auto& row : writhe_task)
      for (int t : row) author.step.set_weight(t, 0.0);
    std::vector<topocoords::KeyframeTarget<double>> t;
    for (const auto& target : hold.targets) {
      const int task = writhe_task[static_cast<std::size_t>(target.first.first)][static_cast<std::size_t>(target.first.second)];
      author.step.set_weight(task, 10.0);
      t.push_back(topocoords::KeyframeTarget<double>::writhe(task, target.second));
    }
    keys.authored.push_back(topocoords::make_keyframe(author.step, t, keys.q.back(), load,
                                                      topocoords::KeyframeAuthoringOptions<double>(),
                                                      [](int, const VecX&) {}, points_at));
    if (keys.authored.back().status == topocoords::KeyframeStatus::Reached) ++keys.reached;
    keys.q.push_back(keys.authored.back().q);
  }
  return keys;
}

/// The topology-space motion through the keyframes: frame 0 = keys[0], one frame per step,
/// each segment's snap to its keyframe; segment[f] = the segment (keyframe pair) of frame f's
/// motion from frame f - 1 (frame 0: 0); the last stepped pose of each segment.
struct ChairTopologyRun {
  Motion motion;
  std::vector<int> segment;
  std::vector<Eigen::VectorXd> last_stepped;
  std::vector<topocoords::SegmentResult<double>> segments;
  int not_solved = 0, backtracks = 0;
};

inline ChairTopologyRun run_chair_topology(ChairBody& body, const std::vector<Eigen::VectorXd>& keys,
                                           const std::vector<std::pair<std::size_t, std::size_t>>& pairs) {
  using VecX = Eigen::VectorXd;
  using Coords = topocoords::TopologyCoordinates<double>;
  ChairStep s(body);
  std::vector<int> tasks;
  for (const auto& p : pairs) tasks.push_back(s.step.add_pair_tracking(s.chain[p.first], s.chain[p.second], 10.0));
  topocoords::KeyframeTrackingOptions<double> options;
  options.frames = 60;
  options.pose_task = s.step.add_kinematic_rows(body.nq(), topocoords::KinematicMode::Soft, 0.0);
  options.pose_weight = 10.0;
  options.settle_frames = 40;
  options.settle_tolerance = 1e-3;
  std::vector<std::vector<Coords>> coordinates;
  for (const VecX& q : keys) {
    const auto P = body.points(q);
    coordinates.push_back(chair_pair_coords(P, pairs));
    std::vector<Eigen::MatrixXd> T;
    for (const auto& p : pairs) T.push_back(topocoords::writhe_matrix(P[p.first], P[p.second]));
    options.keyframe_matrices.push_back(T);
  }
  auto load = [&](const VecX& q) { s.load(q); };
  auto points_at = [&](const VecX& q, std::vector<Eigen::Matrix3Xd>& points) { s.trial_points(q, points); };
  ChairTopologyRun run;
  run.motion.add_frame(body.points(keys[0]));
  run.segment.push_back(0);
  run.last_stepped.resize(keys.size() - 1);
  int segment_seen = 0;
  auto record = [&](int segment, int, const VecX& q) {
    if (segment != segment_seen) {  // the previous segment ended with its snap
      run.motion.add_frame(body.points(keys[static_cast<std::size_t>(segment)]));
      run.segment.push_back(segment_seen);
      segment_seen = segment;
    }
    run.last_stepped[static_cast<std::size_t>(segment)] = q;
    run.motion.add_frame(body.points(q));
    run.segment.push_back(segment);
    const auto& r = s.step.report();
    if (r.status != topocoords::StepStatus::Solved) ++run.not_solved;
    run.backtracks += r.backtracks;
  };
  run.segments = topocoords::track_keyframes(s.step, tasks, keys, coordinates, load, options, record, points_at);
  run.motion.add_frame(body.points(keys.back()));  // the last snap
  run.segment.push_back(segment_seen);
  return run;
}

}  // namespace topocoords_examples
