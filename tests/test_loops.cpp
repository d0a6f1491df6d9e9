// Tests of topocoords/loops.hpp: a chain through a sequence of loops (eq. (10) of Ho & Komura
// 2009).
//
// Two layers: (1) the schedule against a scripted step (a mock with the writhe-task interface
// of TopologyStep whose writhe values the test dictates): targets, rate, lead, cap, weights,
// switching, failed frames, float / double / long double; (2) the real TopologyStep moving a
// serial chain (a Free root and 8 gimbal segments) through 2 and 3 rings with guard pairs,
// checked against an oracle recomputed from the recorded frames: the order, the writhe at each
// switch (writhe() of the recorded points), and no penetration (no segment pair of chain vs ring
// whose GLI changes by more than 0.5 between consecutive frames). Bad input last.
#include <catch2/catch.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>

#include <utility>
#include <vector>

#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/loops.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

using topocoords::LoopSequence;
using topocoords::LoopSequenceSettings;
using topocoords::StepStatus;

/// The writhe-task interface of TopologyStep with scripted writhe values.
template <class S>
struct MockStep {
  using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
  struct Task {
    std::vector<std::pair<int, int>> pairs;
    S weight = S(0), target = std::numeric_limits<S>::quiet_NaN(), value = S(0);
  };
  std::vector<Task> tasks;
  topocoords::StepReport<S> rep;
  MockStep() { rep.status = StepStatus::Solved; }

  int add_writhe_tracking(const std::vector<std::pair<int, int>>& pairs, const std::vector<S>& c,
                          S weight) {
    REQUIRE(c.size() == pairs.size());
    REQUIRE(c[0] == S(1));
    tasks.push_back(Task{pairs, weight, std::numeric_limits<S>::quiet_NaN(), S(0)});
    return static_cast<int>(tasks.size()) * 10 + 3;  // ids need not be 0, 1, ...
  }
  Task& task(int id) { return tasks.at(static_cast<std::size_t>((id - 3) / 10 - 1)); }
  void set_writhe_target(int id, S t) { task(id).target = t; }
  void set_weight(int id, S w) { task(id).weight = w; }
  S writhe_value(int id) { return task(id).value; }
  const topocoords::StepReport<S>& report() const { return rep; }
};

}  // namespace

TEMPLATE_TEST_CASE("loops: schedule", "", float, double, long double) {
  using S = TestType;
  MockStep<S> step;
  LoopSequenceSettings<S> set;
  set.rate = S(0.1);
  set.lead = S(0.25);
  set.threshold = S(0.9);
  set.hold_weight = S(0.5);
  set.weight = S(2);
  LoopSequence<MockStep<S>> seq(step, 0, {4, 7, 9}, set);
  REQUIRE(seq.valid());
  REQUIRE(step.tasks.size() == 3);
  CHECK(step.tasks[0].pairs == std::vector<std::pair<int, int>>{{0, 4}});
  CHECK(step.tasks[2].pairs == std::vector<std::pair<int, int>>{{0, 9}});
  // Every task has a target before the first solve; only the first is weighted.
  for (const auto& t : step.tasks) CHECK(std::isfinite(t.target));
  CHECK(step.tasks[0].weight == S(2));
  CHECK(step.tasks[1].weight == S(0));
  CHECK(step.tasks[2].weight == S(0));

  // A chain that follows its target with a lag: w <- target - 0.02; the target then rises by
  // the rate, but never more than lead above w, and never above final_target.
  S prev_target = S(0);
  long frame = 0;
  std::vector<long> switches;
  for (; frame < 200 && !seq.done(); ++frame) {
    const std::size_t k = seq.current();
    seq.prepare();
    const S t = step.tasks[k].target;
    CAPTURE(frame, k, t, prev_target);
    CHECK(t == seq.target());
    CHECK(t <= set.final_target);
    CHECK(t <= step.tasks[k].value + set.lead + S(1e-6));
    CHECK(t - std::max(prev_target, step.tasks[k].value) <= set.rate * S(1.0001));
    step.tasks[k].value = std::max(step.tasks[k].value, t - S(0.02));
    const bool switched = seq.update(frame);
    if (switched) {
      switches.push_back(frame);
      CHECK(step.tasks[k].weight == set.hold_weight);
      CHECK(step.tasks[k].target == set.final_target);
      if (k + 1 < 3) {
        CHECK(step.tasks[k + 1].weight == set.weight);
        prev_target = step.tasks[k + 1].value;
      }
    } else {
      prev_target = t;
    }
  }
  REQUIRE(seq.done());
  REQUIRE(seq.passed() == 3);
  CHECK(seq.order() == std::vector<int>{4, 7, 9});
  CHECK(seq.switch_frame() == std::vector<long>(switches.begin(), switches.end()));
  for (S w : seq.switch_writhe()) CHECK(w >= set.threshold);
  // Rising by 0.1 per frame from 0 to 0.92 takes 10 frames per loop.
  CHECK(switches == std::vector<long>{9, 19, 29});
  // done: prepare and update do nothing.
  const auto before = step.tasks;
  seq.prepare();
  CHECK_FALSE(seq.update(999));
  for (std::size_t k = 0; k < 3; ++k) {
    CHECK(step.tasks[k].weight == before[k].weight);
    CHECK(step.tasks[k].target == before[k].target);
  }
}

TEST_CASE("loops: held back, failed frames") {
  MockStep<double> step;
  LoopSequenceSettings<double> set;
  set.rate = 0.05;
  set.lead = 0.2;
  LoopSequence<MockStep<double>> seq(step, 1, {2, 3}, set);
  // A chain stuck at w = 0.3: the target stops at 0.5 (no wind-up).
  step.tasks[0].value = 0.3;
  seq.update(0);
  for (int f = 1; f < 50; ++f) {
    seq.prepare();
    CHECK(seq.target() <= 0.3 + 0.2 + 1e-12);
    CHECK_FALSE(seq.update(f));
  }
  CHECK(seq.target() == Approx(0.5));
  // A frame the step did not solve never switches, even with a writhe above the threshold.
  step.tasks[0].value = 0.99;
  for (StepStatus st : {StepStatus::InvalidInput, StepStatus::QpFailed}) {
    step.rep.status = st;
    CHECK_FALSE(seq.update(60));
    CHECK(seq.current() == 0);
  }
  // NaN never switches.
  step.rep.status = StepStatus::Solved;
  step.tasks[0].value = std::numeric_limits<double>::quiet_NaN();
  CHECK_FALSE(seq.update(61));
  // A relaxed frame (kinematics made soft) is a solved frame.
  step.rep.status = StepStatus::KinematicsRelaxed;
  step.tasks[0].value = 0.96;
  CHECK(seq.update(62));
  CHECK(seq.current() == 1);
  CHECK(seq.passed() == 1);
  // The new current loop starts from its own writhe.
  step.tasks[1].value = 0.4;
  seq.update(63);
  seq.prepare();
  CHECK(seq.target() == Approx(0.45));
  // Released (hold_weight 0 by default).
  CHECK(step.tasks[0].weight == 0.0);
}

namespace {

/// A closed polygon of `segments` segments about `centre`, normal to `normal`, oriented so that
/// a line along +normal through it has writhe +1.
Eigen::Matrix3Xd make_ring(const Eigen::Vector3d& centre, const Eigen::Vector3d& normal, double R,
                           int segments) {
  const Eigen::Vector3d n = normal.normalized();
  const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u);
  Eigen::Matrix3Xd P(3, segments + 1);
  for (int k = 0; k < segments; ++k) {
    const double a = 2 * 3.14159265358979323846 * k / segments;
    P.col(k) = centre + R * (std::cos(a) * u + std::sin(a) * v);
  }
  P.col(segments) = P.col(0);
  Eigen::Matrix3Xd line(3, 2);
  line.col(0) = centre - 100 * n;
  line.col(1) = centre + 100 * n;
  if (topocoords::writhe(line, P) < 0) P = P.rowwise().reverse().eval();
  return P;
}

struct RingRun {
  std::vector<Eigen::Matrix3Xd> rings;
  std::vector<std::vector<Eigen::Matrix3Xd>> frames;  // chain points per frame
  std::vector<int> ring_ids;
  std::vector<int> order;
  std::vector<double> switch_writhe;
  std::vector<long> switch_frame;
  int not_solved = 0;
  int frames_run = 0;
};

/// A Free root with 8 gimbal segments of 0.1 m along +x through the given rings; LoopSequence
/// with rate 0.015, passed rings held; guard pairs chain / ring with s = 0.05.
RingRun run_rings(const std::vector<Eigen::Matrix3Xd>& rings, int max_frames) {
  RingRun run;
  run.rings = rings;
  topocoords::KinematicTree<double> tree;
  const int root = tree.add_joint(topocoords::kRootLink, topocoords::JointType::Free,
                                  Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity(), "root");
  const int tip = topocoords::add_serial_body<double>(tree, root, Eigen::Vector3d::Zero(), 8,
                                                      topocoords::JointType::Gimbal, 0.1, "c");
  const auto chain = topocoords::point_path(tree, tree.find_link("c0"), tip);
  topocoords::TopologyStep<double> step(tree.num_coordinates());
  step.settings().max_step = 0.01;
  step.settings().penetration_bound = 0.05;
  const int c = step.add_chain(chain.size());
  for (const auto& P : rings) {
    run.ring_ids.push_back(step.add_constant_chain(P.cols()));
    step.add_guard_pair(c, run.ring_ids.back());
  }
  LoopSequenceSettings<double> set;
  set.rate = 0.015;
  set.hold_weight = 1;
  LoopSequence<topocoords::TopologyStep<double>> seq(step, c, run.ring_ids, set);
  Eigen::VectorXd q = Eigen::VectorXd::Zero(tree.num_coordinates());
  topocoords::KinematicState<double> ks;
  Eigen::Matrix3Xd P;
  Eigen::MatrixXd J;
  for (long f = 0; f < max_frames && !seq.done(); ++f) {
    topocoords::forward_kinematics_into(tree, q, ks);
    topocoords::chain_points_into(ks, chain, P);
    topocoords::chain_jacobian_into(tree, ks, chain, J);
    step.set_chain(c, P, J);
    for (std::size_t k = 0; k < rings.size(); ++k) step.set_chain_points(run.ring_ids[k], rings[k]);
    run.frames.push_back({P});
    seq.prepare();
    const Eigen::VectorXd& dq = step.solve(q);
    if (step.report().status != StepStatus::Solved) ++run.not_solved;
    seq.update(f);
    q += dq;
    ++run.frames_run;
  }
  topocoords::forward_kinematics_into(tree, q, ks);
  run.frames.push_back({topocoords::chain_points(ks, chain)});
  run.order = seq.order();
  run.switch_writhe = seq.switch_writhe();
  run.switch_frame = seq.switch_frame();
  return run;
}

/// Segment pairs of chain vs ring whose GLI changes by more than 0.5 between consecutive frames.
int penetrations(const RingRun& run) {
  int n = 0;
  for (const auto& R : run.rings) {
    for (std::size_t f = 1; f < run.frames.size(); ++f) {
      const Eigen::MatrixXd D = topocoords::writhe_matrix(run.frames[f][0], R) -
                                topocoords::writhe_matrix(run.frames[f - 1][0], R);
      for (Eigen::Index k = 0; k < D.size(); ++k) n += !(std::abs(D(k)) <= 0.5);
    }
  }
  return n;
}

void check_run(const RingRun& run) {
  const std::size_t n = run.rings.size();
  CHECK(run.not_solved == 0);
  REQUIRE(run.order.size() == n);
  CHECK(run.order == run.ring_ids);
  for (std::size_t k = 0; k < n; ++k) {
    CAPTURE(k, run.switch_frame[k], run.switch_writhe[k]);
    CHECK(run.switch_writhe[k] >= 0.95);
    if (k > 0) CHECK(run.switch_frame[k] > run.switch_frame[k - 1]);
    // Oracle: the writhe of the recorded frame at the switch.
    const auto f = static_cast<std::size_t>(run.switch_frame[k]);
    CHECK(topocoords::writhe(run.frames[f][0], run.rings[k]) ==
          Approx(run.switch_writhe[k]).margin(1e-12));
    // Before its switch, no later ring was passed first: its writhe stayed below 0.95.
    for (std::size_t g = 0; g < f; ++g) {
      for (std::size_t j = k + 1; j < n; ++j)
        CHECK(topocoords::writhe(run.frames[g][0], run.rings[j]) < 0.95);
    }
  }
  CHECK(penetrations(run) == 0);
}

}  // namespace

TEST_CASE("loops: chain through rings") {
  const double R = 0.06;
  SECTION("two rings on a line") {
    const RingRun run = run_rings(
        {make_ring({0.9, 0, 0}, {1, 0, 0}, R, 16), make_ring({1.1, 0, 0}, {1, 0, 0}, R, 16)}, 600);
    check_run(run);
  }
  SECTION("three rings on a bending path (examples/through_rings)") {
    // Known limit (not tested here): moving these rings by up to 6 mm can make the chain's tip
    // touch a rim end-on, where the segment-pair GLI stays small until contact, so the
    // penetration bound does not see it coming (see docs: "chain ends").
    const RingRun run = run_rings({make_ring({0.90, 0.0, 0.0}, {1, 0, 0}, R, 16),
                                   make_ring({1.08, 0.018, 0.0}, {1, 0.15, 0}, R, 16),
                                   make_ring({1.24, 0.048, 0.009}, {1, 0.48, 0.03}, R, 16)},
                                  800);
    check_run(run);
  }
}

TEST_CASE("loops: an unreachable ring is never passed") {
  // A ring behind the chain's root, facing away: the chain can't reach 0.95 in 150 frames
  // (Free root: it could turn round, but the target's lead keeps it slow), and nothing passes
  // through the rim meanwhile.
  const RingRun run = run_rings({make_ring({-0.6, 0, 0}, {-1, 0, 0}, 0.05, 16)}, 150);
  CHECK(run.order.empty());
  CHECK(run.not_solved == 0);
  CHECK(penetrations(run) == 0);
}

TEST_CASE("loops: bad input") {
  using Step = topocoords::TopologyStep<double>;
  Step step(3);
  const int a = step.add_constant_chain(3), b = step.add_constant_chain(5),
            c = step.add_constant_chain(5);
  using Seq = LoopSequence<Step>;
  using topocoords::EnsureFailure;
  CHECK_THROWS_AS(Seq(step, a, {}), EnsureFailure);
  CHECK_THROWS_AS(Seq(step, a, {b, a}), EnsureFailure);
  CHECK_THROWS_AS(Seq(step, a, {b, c, b}), EnsureFailure);
  CHECK_THROWS_AS(Seq(step, a, {b, 17}), EnsureFailure);  // the step refuses chain 17
  LoopSequenceSettings<double> s;
  auto bad = [&](auto mutate) {
    LoopSequenceSettings<double> t = s;
    mutate(t);
    CHECK_THROWS_AS(Seq(step, a, {b}, t), EnsureFailure);
  };
  bad([](auto& t) { t.rate = 0; });
  bad([](auto& t) { t.rate = std::numeric_limits<double>::quiet_NaN(); });
  bad([](auto& t) { t.lead = -1; });
  bad([](auto& t) { t.weight = -1; });
  bad([](auto& t) { t.hold_weight = -0.5; });
  bad([](auto& t) { t.threshold = 0; });
  bad([](auto& t) { t.threshold = 1.5; });  // above final_target
  bad([](auto& t) { t.final_target = std::numeric_limits<double>::infinity(); });

  // With a handler that returns, the sequence is inert and touches nothing.
  topocoords::set_ensure_handler([](const char*, const char*, const char*, int) {});
  Seq inert(step, a, {});
  topocoords::set_ensure_handler(&topocoords::throwing_ensure_handler);
  CHECK_FALSE(inert.valid());
  CHECK(inert.done());
  CHECK(inert.passed() == 0);
  inert.prepare();
  CHECK_FALSE(inert.update(0));

  // A valid sequence whose step gets bad input: solve() is InvalidInput, no switch.
  Seq seq(step, a, {b, c});
  REQUIRE(seq.valid());
  seq.prepare();
  step.solve(Eigen::VectorXd::Zero(3));  // the chains' points were never set
  CHECK(step.report().status == StepStatus::InvalidInput);
  CHECK_FALSE(seq.update(0));
  CHECK(seq.current() == 0);
}
