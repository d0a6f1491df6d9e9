// Benchmarks of one full step of eq. (9) (topocoords/step.hpp): forward kinematics, chain points
// and compact point Jacobians, writhe matrices and their Jacobians, the QP, in a frame loop
// (q += dq, so the QP is warm-started from the previous frame as in an engine).
//
//   bench_step --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
//   human42     a 42-DOF humanoid (make_humanoid, fixed pelvis): the left arm against the right
//               arm under topology control (target: writhe 0.5 placed by eq. (4)), both feet held
//               (heel and toe tip, 12 hard rows), penetration bounds on the arm pair and guard
//               pairs arm / torso (pelvis .. head_top) for both arms.        Target <= 100 us.
//   two_humans  two humanoids (84 DOF), the paper's Full Nelson: each of the attacker's arms
//               against the defender's head-to-hand path of the same side, both tracked; all
//               four feet held; guards: attacker arms against the defender's torso.
//                                                                            Target <= 300 us.
//   full_nelson the full_nelson example's frame (examples/common/full_nelson_scene.hpp): the
//               attacker's arms holding a captured defender set from the clip every frame, six
//               held writhes, four guard pairs (margin 0.04, recover), certified on FK.
//   chair       the chair example's frame (examples/common/chair_scene.hpp): both arms and the
//               torso against a chair of 18 pipes, all 39 pairs tracked (w, d, c) and guarded,
//               certified on the forward kinematics.
//   shirt       examples/shirt.cpp's scene (Fig. 2d / 14 right): the humanoid, both arms and the
//               head path through six moving rings of a shirt (three LoopSequences, 21 guard
//               pairs, certified on the forward kinematics), frames 560-609 replayed.
// Every scene runs as the step's defaults have it — the distance guard on every named pair and
// each step certified on the linear prediction — and, as the baseline in the same binary,
// `_unguarded` (guard and certification off: the step before the contact-safety issue);
// human42_fk_certified certifies on the real forward kinematics (solve(q, points_at));
// human42_metric adds a diagonal metric and per-coordinate step limits (set_metric,
// set_step_limits) against human42 in the same run.
// Baseline in the same run: FK_only (forward kinematics and the point / foot Jacobians alone).
// Counters (per frame, averaged): writhe_us (writhe matrices, gradients, chain rule, the guard's
// distances), qp_us (the solver, every solve of the frame), assemble_us, qp_iters, guard_rows,
// resolves (certification re-solves + guard re-solves), backtracks; frames (kIsRate).
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ == 12
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Warray-bounds"  // the same false positive, in point_jacobian_into
#endif

#include <benchmark/benchmark.h>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "common/chair_motion.hpp"
#include "common/chair_scene.hpp"
#include "common/full_nelson_scene.hpp"
#include "common/shirt_scene.hpp"
#include "topocoords/keyframe.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/step.hpp"

namespace {

using topocoords::JointType;
using topocoords::KinematicState;
using topocoords::KinematicTree;
using topocoords::PointChain;
using Vec3 = Eigen::Vector3d;
using MatX = Eigen::MatrixXd;
using VecX = Eigen::VectorXd;

struct ChainSlot {
  PointChain<double> chain;
  int id = -1;
  Eigen::Matrix3Xd P;
  MatX J;
  bool constant = false;  // an external partner (a ring, a strand): P fixed, no Jacobian
};

struct Scene {
  KinematicTree<double> tree;
  KinematicState<double> ks;
  std::vector<ChainSlot> chains;
  std::vector<int> foot_links;
  std::vector<MatX> foot_J;
  MatX K;  // stacked foot rows
  VecX r;  // their right-hand sides
  int feet_task = -1;
  std::vector<int> tracks;
  topocoords::TopologyStep<double> step{0};
  VecX q0;

  int add(int from, int to) {
    ChainSlot s;
    s.chain = topocoords::point_path(tree, from, to);
    chains.push_back(std::move(s));
    return static_cast<int>(chains.size()) - 1;
  }
  int link(const std::string& name) const { return tree.find_link(name); }
  int add_constant(const Eigen::Matrix3Xd& P) {
    ChainSlot s;
    s.P = P;
    s.constant = true;
    chains.push_back(std::move(s));
    return static_cast<int>(chains.size()) - 1;
  }
  int id(int slot) const { return chains[static_cast<std::size_t>(slot)].id; }
  /// Held points move towards these targets (none: held in place), by at most 1 cm a frame.
  std::vector<Vec3> targets;

  void finish(const std::vector<std::pair<int, int>>& tracked,
              const std::vector<std::pair<int, int>>& guards, double amplitude = 0.3) {
    step = topocoords::TopologyStep<double>(tree.num_coordinates());
    for (ChainSlot& c : chains) {
      c.id = c.constant ? step.add_constant_chain(c.P.cols())
                        : step.add_chain(c.chain.size(), c.chain.coordinates());
      if (c.constant) step.set_chain_points(c.id, c.P);
    }
    topocoords::TopologyCoordinates<double> target{0.5, -0.785398, Eigen::Vector2d::Zero()};
    for (const auto& pr : tracked) {
      const int t = step.add_pair_tracking(chains[static_cast<std::size_t>(pr.first)].id,
                                           chains[static_cast<std::size_t>(pr.second)].id);
      const auto n1 = chains[static_cast<std::size_t>(pr.first)].chain.size() - 1;
      const auto n2 = chains[static_cast<std::size_t>(pr.second)].chain.size() - 1;
      step.set_target(t, topocoords::desired_writhe_matrix<double>(n1, n2, target));
      tracks.push_back(t);
    }
    for (const auto& pr : guards) {
      step.add_guard_pair(chains[static_cast<std::size_t>(pr.first)].id,
                          chains[static_cast<std::size_t>(pr.second)].id);
    }
    const auto rows = static_cast<Eigen::Index>(3 * foot_links.size());
    if (rows > 0) feet_task = step.add_kinematic_rows(rows);
    K.setZero(rows, tree.num_coordinates());
    r.setZero(rows);
    foot_J.resize(foot_links.size());
    step.set_joint_limits(tree.lower_limits(), tree.upper_limits());
    step.settings().max_step = 0.05;
    // A start pose inside the limits: arms forward and a little bent.
    q0 = VecX::Zero(tree.num_coordinates());
    std::mt19937_64 rng(1);
    std::uniform_real_distribution<double> u(-amplitude, amplitude);
    for (Eigen::Index i = 0; i < q0.size(); ++i) {
      const double lo = tree.lower_limits()(i), hi = tree.upper_limits()(i);
      double v = u(rng);
      if (std::isfinite(lo)) v = std::max(v, lo + 0.05);
      if (std::isfinite(hi)) v = std::min(v, hi - 0.05);
      q0(i) = v;
    }
  }

  bool fk_certified = false;  // certify on forward kinematics (solve(q, points_at))
  KinematicState<double> trial_ks;

  /// One frame: kinematics, the step's inputs, the step.
  const VecX& frame(const VecX& q) {
    topocoords::forward_kinematics_into(tree, q, ks);
    for (ChainSlot& c : chains) {
      if (c.constant) continue;
      topocoords::chain_points_into(ks, c.chain, c.P);
      topocoords::chain_jacobian_compact_into(tree, ks, c.chain, c.J);
      step.set_chain(c.id, c.P, c.J);
    }
    kinematic_rows();
    if (feet_task >= 0) step.set_kinematic_rows(feet_task, K, r);
    if (!fk_certified) return step.solve(q);
    return step.solve(q, [this](const VecX& trial, std::vector<Eigen::Matrix3Xd>& points) {
      topocoords::forward_kinematics_into(tree, trial, trial_ks);
      for (const ChainSlot& c : chains) {
        if (!c.constant) topocoords::chain_points_into(trial_ks, c.chain, points[static_cast<std::size_t>(c.id)]);
      }
    });
  }
  void kinematic_rows() {
    for (std::size_t f = 0; f < foot_links.size(); ++f) {
      topocoords::point_jacobian_into(tree, ks, foot_links[f], Vec3::Zero(), foot_J[f]);
      K.middleRows(static_cast<Eigen::Index>(3 * f), 3) = foot_J[f];
      if (f < targets.size()) {
        const Vec3 gap = targets[f] - topocoords::link_point(ks, foot_links[f], Vec3::Zero());
        r.segment<3>(static_cast<Eigen::Index>(3 * f)) = gap.cwiseMax(-0.01).cwiseMin(0.01);
      }
    }
  }
};

void add_feet(Scene& s, const std::string& prefix) {
  for (const char* name : {"l_heel", "l_toe_tip", "r_heel", "r_toe_tip"}) {
    s.foot_links.push_back(s.link(prefix + name));
  }
}

Scene human42() {
  Scene s;
  s.tree = topocoords::make_humanoid<double>();
  const int la = s.add(s.link("l_clavicle"), s.link("l_hand_tip"));
  const int ra = s.add(s.link("r_clavicle"), s.link("r_hand_tip"));
  const int torso = s.add(s.link("pelvis"), s.link("head_top"));
  add_feet(s, "");
  s.finish({{la, ra}}, {{la, torso}, {ra, torso}});
  return s;
}

Scene two_humans() {
  Scene s;
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  topocoords::add_humanoid<double>(s.tree, topocoords::kRootLink, I, Vec3(-0.35, 0, 0),
                                   JointType::Fixed, "A_");
  topocoords::add_humanoid<double>(s.tree, topocoords::kRootLink, I, Vec3(0, 0, 0),
                                   JointType::Fixed, "B_");
  const int al = s.add(s.link("A_l_clavicle"), s.link("A_l_hand_tip"));
  const int ar = s.add(s.link("A_r_clavicle"), s.link("A_r_hand_tip"));
  const int bl = s.add(s.link("B_head_top"), s.link("B_l_hand_tip"));
  const int br = s.add(s.link("B_head_top"), s.link("B_r_hand_tip"));
  const int bt = s.add(s.link("B_pelvis"), s.link("B_head_top"));
  add_feet(s, "A_");
  add_feet(s, "B_");
  s.finish({{al, bl}, {ar, br}}, {{al, bt}, {ar, bt}});
  return s;
}

/// Fig. 16: an octopus (make_octopus: 8 legs x 12 gimbal segments, 288 DOF); each leg tip moves
/// towards a target below and outside it (3 hard rows per tip), every leg pair under a writhe
/// bound |w| <= 0.5 and a guard pair (28 + 28 pair tasks, 28 x 144 penetration rows). far:
/// the far-pair rule with far_distance = 0.1 (about one segment); otherwise every pair is
/// evaluated each frame.
Scene octopus288(bool far) {
  Scene s;
  s.tree = topocoords::make_octopus<double>();
  std::vector<int> legs;
  for (int i = 0; i < 8; ++i) {
    const std::string leg = "leg" + std::to_string(i) + "_";
    legs.push_back(s.add(s.link(leg + "0"), s.link(leg + "tip")));
    s.foot_links.push_back(s.link(leg + "tip"));
    const double a = 2 * 3.14159265358979323846 * i / 8;
    s.targets.emplace_back(0.8 * std::cos(a + 0.3), 0.8 * std::sin(a + 0.3), -0.5);
  }
  std::vector<std::pair<int, int>> guards;
  for (int i = 0; i < 8; ++i)
    for (int j = i + 1; j < 8; ++j) guards.emplace_back(legs[static_cast<std::size_t>(i)], legs[static_cast<std::size_t>(j)]);
  s.finish({}, guards, 0.05);
  for (const auto& g : guards) s.step.add_writhe_bound(s.id(g.first), s.id(g.second), 0.5);
  s.step.settings().max_step = 0.05;
  if (far) s.step.settings().far_distance = 0.1;
  return s;
}

/// A closed polygon of n segments (last point == first), radius r, in the plane through c with
/// normal along `axis` (0 = x, 1 = y, 2 = z).
Eigen::Matrix3Xd ring(int n, double r, const Vec3& c, int axis) {
  Eigen::Matrix3Xd P(3, n + 1);
  for (int i = 0; i <= n; ++i) {
    const double t = 2 * 3.14159265358979323846 * (i % n) / n;
    Vec3 p(r * std::cos(t), r * std::sin(t), 0);
    if (axis == 0) p = Vec3(0, p.x(), p.y());
    if (axis == 1) p = Vec3(p.x(), 0, p.y());
    P.col(i) = c + p;
  }
  return P;
}

/// Eq. (10), one frame of a shirt: an arm of 6 gimbal segments (make_serial_body, along x)
/// tracking the total writhe with a 16-segment ring around its middle (target 0.6), a guard on
/// the pair (6 x 16 penetration rows).
Scene through_rings() {
  Scene s;
  s.tree = topocoords::make_serial_body<double>(6, JointType::Gimbal, 0.1);
  const int arm = s.add(s.link("link0"), s.link("linktip"));
  const int loop = s.add_constant(ring(16, 0.08, Vec3(0.3, 0, 0.02), 0));
  s.finish({}, {{arm, loop}}, 0.1);
  const int w = s.step.add_writhe_tracking({{s.id(arm), s.id(loop)}}, {1.0}, 10.0);
  s.step.set_writhe_target(w, 0.6);
  return s;
}

/// Eq. (11): a chain of 12 universal segments tangling with a bundle of 3 strands (mean writhe
/// target 1, spread rows) while two other strands are held at |w| <= 0.5; guards on all 5 pairs.
Scene bundle() {
  Scene s;
  s.tree = topocoords::make_serial_body<double>(12, JointType::Universal, 0.1);
  const int c = s.add(s.link("link0"), s.link("linktip"));
  std::vector<int> strands;
  for (int m = 0; m < 5; ++m) {
    Eigen::Matrix3Xd P(3, 13);
    const double y = m < 3 ? 0.1 + 0.02 * m : -0.15 - 0.1 * (m - 3);
    for (int i = 0; i <= 12; ++i) P.col(i) = Vec3(0.1 * i - 0.05, y, 0.03 * (m % 3) - 0.03);
    strands.push_back(s.add_constant(P));
  }
  std::vector<std::pair<int, int>> guards;
  for (int m : strands) guards.emplace_back(c, m);
  s.finish({}, guards, 0.1);
  const int mean = s.step.add_bundle_tracking(
      s.id(c), {s.id(strands[0]), s.id(strands[1]), s.id(strands[2])});
  s.step.set_writhe_target(mean, 1.0);
  s.step.add_writhe_bound(s.id(c), s.id(strands[3]), 0.5);
  s.step.add_writhe_bound(s.id(c), s.id(strands[4]), 0.5);
  return s;
}

Scene unguarded(Scene s) {
  s.step.settings().guard.enabled = false;
  s.step.settings().certify.enabled = false;
  return s;
}

/// Per-frame averages of the step's report, written as the rows' counters.
struct FrameStats {
  double writhe = 0, qp = 0, assemble = 0, iters = 0, frames = 0, failed = 0;
  double guard_rows = 0, resolves = 0, backtracks = 0;
  void add(const topocoords::StepReport<double>& rep) {
    writhe += rep.time_writhe;
    qp += rep.time_qp;
    assemble += rep.time_assemble;
    iters += rep.qp_iterations;
    failed += rep.status == topocoords::StepStatus::Solved ? 0 : 1;
    guard_rows += static_cast<double>(rep.guard_rows);
    resolves += rep.certify_resolves + rep.guard_resolves;
    backtracks += rep.backtracks;
    frames += 1;
  }
  void write(benchmark::State& state, const topocoords::TopologyStep<double>& step) const {
    const double f = std::max(frames, 1.0);
    state.counters["writhe_us"] = 1e6 * writhe / f;
    state.counters["assemble_us"] = 1e6 * assemble / f;
    state.counters["qp_us"] = 1e6 * qp / f;
    state.counters["qp_iters"] = iters / f;
    state.counters["not_solved"] = failed / f;
    state.counters["guard_rows"] = guard_rows / f;
    state.counters["resolves"] = resolves / f;
    state.counters["backtracks"] = backtracks / f;
    state.counters["nq"] = static_cast<double>(step.num_coordinates());
    state.counters["pen_rows"] = static_cast<double>(step.problem().C.rows());
    state.counters["frames"] = benchmark::Counter(frames, benchmark::Counter::kIsRate);
    state.counters["skipped_pairs"] = static_cast<double>(step.report().skipped_pairs);
  }
};

void run(benchmark::State& state, Scene s) {
  VecX q = s.q0;
  FrameStats counters;
  for (auto _ : state) {
    const VecX& dq = s.frame(q);
    benchmark::DoNotOptimize(dq.data());
    counters.add(s.step.report());
    q += dq;
    if (static_cast<long>(counters.frames) % 200 == 0) q = s.q0;  // keep the pose moving
  }
  counters.write(state, s.step);
}

/// The chair example's topology-space frame (examples/common/chair_scene.hpp): the humanoid's
/// arms and torso against the 18 pipes, pair tracking of all 39 pairs (weight 10) towards the
/// first keyframe's writhe matrices (both forearms over the top rail, authored once before the
/// loop by the example's author_chair_keyframes), every pair guarded, each step certified on the
/// forward kinematics; from the rest pose, back to it every 60 frames.
void BM_Step_chair(benchmark::State& state) {
  namespace ex = topocoords_examples;
  ex::ChairBody body(ex::make_chair());
  const auto pairs = ex::chair_pairs(body.num_pipes());
  const VecX q_rest = body.rest_pose();
  // K1 of the example's own authoring (author_chair_keyframes: both forearms over the top rail)
  const ex::ChairKeyframes keys = ex::author_chair_keyframes(body);
  if (keys.reached < 1) {
    state.SkipWithError("chair: the first keyframe was not authored");
    return;
  }
  const VecX key = keys.q[1];
  ex::ChairStep s(body);
  const auto P = body.points(key);
  for (const auto& p : pairs) {
    const int t = s.step.add_pair_tracking(s.chain[p.first], s.chain[p.second], 10.0);
    s.step.set_target(t, topocoords::writhe_matrix(P[p.first], P[p.second]));
  }
  auto points_at = [&](const VecX& trial, std::vector<Eigen::Matrix3Xd>& points) { s.trial_points(trial, points); };
  VecX q = q_rest;
  FrameStats counters;
  for (auto _ : state) {
    s.load(q);
    const VecX& dq = s.step.solve(q, points_at);
    benchmark::DoNotOptimize(dq.data());
    counters.add(s.step.report());
    q += dq;
    if (static_cast<long>(counters.frames) % 60 == 0) q = q_rest;
  }
  counters.write(state, s.step);
  state.counters["pairs"] = static_cast<double>(pairs.size());
}

void run_fk(benchmark::State& state, Scene s) {
  VecX q = s.q0;
  for (auto _ : state) {
    topocoords::forward_kinematics_into(s.tree, q, s.ks);
    for (ChainSlot& c : s.chains) {
      topocoords::chain_points_into(s.ks, c.chain, c.P);
      topocoords::chain_jacobian_compact_into(s.tree, s.ks, c.chain, c.J);
    }
    s.kinematic_rows();
    benchmark::DoNotOptimize(s.K.data());
    benchmark::ClobberMemory();
  }
  state.counters["frames"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                benchmark::Counter::kIsRate);
}

void BM_Step_human42(benchmark::State& state) { run(state, human42()); }
void BM_Step_human42_unguarded(benchmark::State& state) { run(state, unguarded(human42())); }
void BM_Step_human42_fk_certified(benchmark::State& state) {
  Scene s = human42();
  s.fk_certified = true;
  run(state, std::move(s));
}
void BM_Step_two_humans_unguarded(benchmark::State& state) { run(state, unguarded(two_humans())); }
void BM_Step_octopus288_unguarded(benchmark::State& state) { run(state, unguarded(octopus288(true))); }
/// The same frames solved from a cold start (no warm start of the QP's active set).
void BM_Step_human42_cold(benchmark::State& state) {
  Scene s = human42();
  s.step.settings().warm_start = false;
  run(state, std::move(s));
}
/// human42 with a diagonal metric (coordinate k weighted 1 + k / nq: the structured
/// H = diag(W) + G'G path) and per-coordinate step limits (-0.04, 0.05) inside max_step.
void BM_Step_human42_metric(benchmark::State& state) {
  Scene s = human42();
  const Eigen::Index nq = s.tree.num_coordinates();
  const VecX w = VecX::LinSpaced(nq, 1.0, 2.0 - 1.0 / static_cast<double>(nq));
  s.step.set_metric(w);
  s.step.set_step_limits(VecX::Constant(nq, -0.04), VecX::Constant(nq, 0.05));
  run(state, std::move(s));
}
void BM_Step_octopus288(benchmark::State& state) { run(state, octopus288(true)); }
void BM_Step_octopus288_all_pairs(benchmark::State& state) { run(state, octopus288(false)); }
void BM_Step_through_rings(benchmark::State& state) { run(state, through_rings()); }
void BM_Step_bundle(benchmark::State& state) { run(state, bundle()); }
/// The full_nelson example's frame (examples/common/full_nelson_scene.hpp): the attacker's arms
/// holding the captured defender (its three paths set from the shipped clip every frame, clip
/// frames 70-105 at 4 steps a frame, then again), the both-hooks keyframe authored once before
/// the loop as in the example; the six arm / defender-path writhes held (writhe tasks, weight
/// 10), the other four pairs guarded, margin 0.04 with recover = 1, a soft pose pull, certified
/// on the forward kinematics.
void BM_Step_full_nelson(benchmark::State& state) {
  namespace ex = topocoords_examples;
  ex::FullNelsonPartner partner;
  std::string error;
  if (!partner.load(std::string(TOPOCOORDS_EXAMPLES_DATA_DIR) + "/cmu_002_05_excerpt.bvh", error)) {
    state.SkipWithError(error.c_str());
    return;
  }
  ex::FullNelsonBody body(partner.chains(70));
  const VecX q_rest = body.rest_pose();
  const std::vector<std::pair<std::size_t, std::size_t>> held = {{0, 3}, {0, 4}, {1, 3}, {1, 4}, {0, 5}, {1, 5}};
  VecX key;
  {
    ex::FullNelsonStep author(body);
    author.step.settings().guard.margin = 0.04;
    const int left = author.step.add_writhe_tracking({{author.chain[0], author.chain[3]}}, {1.0}, 10.0);
    const int right = author.step.add_writhe_tracking({{author.chain[1], author.chain[4]}}, {1.0}, 10.0);
    for (const auto& p : ex::full_nelson_pairs())
      if (!(p.first < 2 && (p.second == 3 || p.second == 4))) author.step.add_guard_pair(author.chain[p.first], author.chain[p.second]);
    const auto result = topocoords::make_keyframe(
        author.step,
        {topocoords::KeyframeTarget<double>::writhe(left, 0.4), topocoords::KeyframeTarget<double>::writhe(right, -0.4)},
        q_rest, [&](const VecX& q) { author.load(q); }, topocoords::KeyframeAuthoringOptions<double>(),
        [](int, const VecX&) {}, [&](const VecX& q, std::vector<Eigen::Matrix3Xd>& p) { author.trial_points(q, p); });
    if (result.status != topocoords::KeyframeStatus::Reached) {
      state.SkipWithError("full_nelson: the keyframe was not authored");
      return;
    }
    key = result.q;
  }
  ex::FullNelsonStep s(body);
  s.step.settings().guard.margin = 0.04;
  s.step.settings().guard.recover = 1.0;
  const auto P = body.points(key);
  for (const auto& p : held) {
    const int t = s.step.add_writhe_tracking({{s.chain[p.first], s.chain[p.second]}}, {1.0}, 10.0);
    s.step.set_writhe_target(t, topocoords::writhe(P[p.first], P[p.second]));
  }
  for (const auto& p : ex::full_nelson_pairs())
    if (std::find(held.begin(), held.end(), p) == held.end()) s.step.add_guard_pair(s.chain[p.first], s.chain[p.second]);
  const int pose = s.step.add_kinematic_rows(body.nq(), topocoords::KinematicMode::Soft, 10.0);
  const MatX I = MatX::Identity(body.nq(), body.nq());
  auto points_at = [&](const VecX& trial, std::vector<Eigen::Matrix3Xd>& points) { s.trial_points(trial, points); };
  VecX q = key;
  FrameStats stats;
  long frame = 0;
  for (auto _ : state) {
    const double clip = 70.0 + static_cast<double>(frame % 140) / 4.0;
    if (frame % 140 == 0) q = key;
    body.set_partner(partner.chains_at(clip + 1.0));
    s.load(q);
    s.step.set_kinematic_rows(pose, I, key - q);
    const VecX& dq = s.step.solve(q, points_at);
    benchmark::DoNotOptimize(dq.data());
    stats.add(s.step.report());
    q += dq;
    ++frame;
  }
  stats.write(state, s.step);
}

void BM_Step_two_humans(benchmark::State& state) { run(state, two_humans()); }
/// examples/shirt.cpp's scene (examples/common/shirt_scene.hpp): the humanoid, three limbs and
/// the six moving rings of the shirt, three LoopSequences, 21 guard pairs, the posture rows,
/// every frame certified on the forward kinematics; a frame is Scene::advance() (the rings'
/// script, forward kinematics, the step, the sequences). Frames 560-609 of the motion (the arms
/// through their sleeves and held, the shirt's body coming down over the head, no switch),
/// replayed from frame 560.
void BM_Step_shirt(benchmark::State& state) {
  topocoords_examples::shirt::Scene s;
  while (s.frame < 560) s.advance();
  const VecX q0 = s.q;
  const long f0 = s.frame;
  const auto seq0 = s.seq;
  FrameStats stats;
  for (auto _ : state) {
    s.advance();
    benchmark::DoNotOptimize(s.q.data());
    stats.add(s.step.report());
    if (s.frame - f0 >= 50) {
      s.q = q0;
      s.frame = f0;
      s.seq = seq0;
    }
  }
  stats.write(state, s.step);
}
void BM_FK_only_human42(benchmark::State& state) { run_fk(state, human42()); }
void BM_FK_only_two_humans(benchmark::State& state) { run_fk(state, two_humans()); }

BENCHMARK(BM_Step_human42)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_human42_unguarded)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_human42_fk_certified)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_two_humans)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_two_humans_unguarded)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_human42_cold)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_human42_metric)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_octopus288)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_octopus288_unguarded)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_octopus288_all_pairs)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_through_rings)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_bundle)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_chair)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_shirt)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Step_full_nelson)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FK_only_human42)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FK_only_two_humans)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
