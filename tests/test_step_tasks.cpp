// Tests of the writhe tasks of topocoords/step.hpp (section 3.3 of Ho & Komura 2009): total
// writhe tracking (eq. (10)), writhe bounds (tangle avoidance), bundles (eq. (11)), moving
// partners, the far-pair rule, and self-writhe tasks of one chain (their gradient, bad input).
//
// Model: serial chains of universal joints standing along z (segment 0.1), so that twisting them
// around each other raises their writhe. Oracles: writhe_matrix of the chains' points after
// applying dq (the step's own values are not trusted), chain_distance for the far-pair rule, the
// segment-pair GLI jump test for penetrations, a counting operator new.
#include <catch2/catch.hpp>

#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "topocoords/distance.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/step.hpp"
#include "support/counting_new.hpp"

namespace {

using topocoords::JointType;
using topocoords::KinematicMode;
using topocoords::StepStatus;
using topocoords::TopologyStep;
using MatX = Eigen::MatrixXd;
using VecX = Eigen::VectorXd;
using Vec3 = Eigen::Vector3d;
using P3 = Eigen::Matrix3Xd;

/// `count` chains of `segments` universal joints standing along z, roots at `roots` (x, y).
struct Chains {
  topocoords::KinematicTree<double> tree;
  std::vector<topocoords::PointChain<double>> chains;
  topocoords::KinematicState<double> state;

  Chains(int segments, const std::vector<Eigen::Vector2d>& roots) {
    Eigen::Matrix3d up;  // x -> z
    up << 0, 0, -1, 0, 1, 0, 1, 0, 0;
    for (std::size_t k = 0; k < roots.size(); ++k) {
      const std::string name = "c" + std::to_string(k) + "_";
      const int base = tree.add_fixed(topocoords::kRootLink, Vec3(roots[k].x(), roots[k].y(), 0), name + "base");
      tree.set_offset_rotation(base, up);
      const int tip = topocoords::add_serial_body<double>(tree, base, Vec3::Zero(), segments,
                                                          JointType::Universal, 0.1, name);
      chains.push_back(topocoords::point_path(tree, tree.find_link(name + "0"), tip));
    }
  }
  Eigen::Index nq() const { return tree.num_coordinates(); }
  void fk(const VecX& q) { topocoords::forward_kinematics_into(tree, q, state); }
  P3 points(std::size_t k) const { return topocoords::chain_points(state, chains[k]); }
  MatX jac(std::size_t k) const { return topocoords::chain_jacobian(tree, state, chains[k]); }
};

VecX small_q(std::mt19937_64& rng, Eigen::Index n, double amplitude) {
  std::uniform_real_distribution<double> u(-amplitude, amplitude);
  VecX q(n);
  for (Eigen::Index i = 0; i < n; ++i) q(i) = u(rng);
  return q;
}

/// Segment pairs whose GLI jumps by more than 0.5 between two frames (two segments passed
/// through each other).
int penetrations(const P3& a0, const P3& b0, const P3& a1, const P3& b1) {
  const MatX d = topocoords::writhe_matrix(a1, b1) - topocoords::writhe_matrix(a0, b0);
  return static_cast<int>((d.array().abs() > 0.5).count());
}

}  // namespace

TEST_CASE("step tasks: total writhe tracking twists two chains to a target writhe (eq. 10)") {
  std::mt19937_64 rng(10);
  Chains sc(8, {{0, 0}, {0.05, 0}});
  TopologyStep<double> step(sc.nq());
  const int a = step.add_chain(sc.chains[0].size()), b = step.add_chain(sc.chains[1].size());
  const int w = step.add_writhe_tracking({{a, b}}, {1.0}, 10.0);
  step.add_guard_pair(a, b);  // penetration bound on every segment pair
  VecX q = small_q(rng, sc.nq(), 0.02);
  sc.fk(q);
  P3 pa = sc.points(0), pb = sc.points(1);
  int pen = 0, frames = 0;
  double target = topocoords::writhe_matrix(pa, pb).sum();
  for (; frames < 200; ++frames) {
    target = std::min(1.0, target + 0.02);  // raised step by step towards 1
    step.set_chain(a, pa, sc.jac(0));
    step.set_chain(b, pb, sc.jac(1));
    step.set_writhe_target(w, target);
    const VecX& dq = step.solve(q);
    REQUIRE(step.report().status == StepStatus::Solved);
    // the step's value is the writhe of this frame's points
    CHECK(std::abs(step.writhe_value(w) - topocoords::writhe_matrix(pa, pb).sum()) <= 1e-13);
    CHECK(step.report().penetration_excess <= 1e-9);
    q += dq;
    sc.fk(q);
    const P3 na = sc.points(0), nb = sc.points(1);
    pen += penetrations(pa, pb, na, nb);
    pa = na;
    pb = nb;
    if (target == 1.0 && std::abs(topocoords::writhe_matrix(pa, pb).sum() - 1.0) < 0.01) break;
  }
  const double final_w = topocoords::writhe_matrix(pa, pb).sum();
  CAPTURE(frames, final_w);
  CHECK(std::abs(final_w - 1.0) < 0.01);
  CHECK(pen == 0);
}

TEST_CASE("step tasks: a writhe bound holds against a target that would tangle the pair") {
  std::mt19937_64 rng(11);
  for (bool bounded : {false, true}) {
    Chains sc(8, {{0, 0}, {0.05, 0}});
    TopologyStep<double> step(sc.nq());
    const int a = step.add_chain(sc.chains[0].size()), b = step.add_chain(sc.chains[1].size());
    const int w = step.add_writhe_tracking({{a, b}}, {1.0});
    step.add_guard_pair(a, b);
    if (bounded) step.add_writhe_bound(a, b, 0.5);
    VecX q = small_q(rng, sc.nq(), 0.02);
    double worst = 0, final_w = 0;
    for (int f = 0; f < 120; ++f) {
      sc.fk(q);
      step.set_chain(a, sc.points(0), sc.jac(0));
      step.set_chain(b, sc.points(1), sc.jac(1));
      step.set_writhe_target(w, 1.5);  // adversarial: pulls the pair to tangle
      q += step.solve(q);
      REQUIRE(step.report().status == StepStatus::Solved);
      if (bounded) CHECK(step.report().writhe_bound_excess <= 1e-9);
      sc.fk(q);
      final_w = topocoords::writhe_matrix(sc.points(0), sc.points(1)).sum();
      worst = std::max(worst, std::abs(final_w));
    }
    CAPTURE(bounded, worst, final_w);
    if (bounded) {
      CHECK(worst <= 0.5);  // certified on the actual points (the linear prediction P + J dq)
      CHECK(worst >= 0.45);        // and the target pushed it there
    } else {
      CHECK(worst > 0.8);  // without the bound the same target tangles the pair
    }
  }
}

TEST_CASE("step tasks: a bundle's mean writhe follows its target with a small spread (eq. 11), partners moving") {
  // One chain of 10 segments standing at the origin; beside it a bundle of three straight
  // strands (constant chains: external partners without a Jacobian) twisting slowly about the
  // bundle's axis (a deformable partner).
  Chains sc(10, {{0, 0}});
  TopologyStep<double> step(sc.nq());
  const int c = step.add_chain(sc.chains[0].size());
  std::vector<int> bundle;
  for (int m = 0; m < 3; ++m) bundle.push_back(step.add_constant_chain(11));
  const int mean = step.add_bundle_tracking(c, bundle, 1.0, 1.0);
  for (int m : bundle) step.add_guard_pair(c, m);
  auto strands = [&](int frame, int m) {
    const double phase = 0.002 * frame + 2 * 3.14159265358979323846 * m / 3;
    P3 P(3, 11);
    for (int i = 0; i <= 10; ++i) {
      P.col(i) = Vec3(0.1 + 0.02 * std::cos(phase + 0.01 * i), 0.02 * std::sin(phase + 0.01 * i), 0.1 * i - 0.05);
    }
    return P;
  };
  std::mt19937_64 rng(12);
  VecX q = small_q(rng, sc.nq(), 0.02);
  double target = 0, mean_w = 0, spread = 0;
  int pen = 0;
  sc.fk(q);
  std::vector<P3> prev(3);
  P3 prev_c = sc.points(0);
  for (int m = 0; m < 3; ++m) prev[static_cast<std::size_t>(m)] = strands(0, m);
  for (int f = 1; f <= 250; ++f) {
    target = std::min(1.0, target + 0.01);
    sc.fk(q);
    step.set_chain(c, sc.points(0), sc.jac(0));
    for (int m = 0; m < 3; ++m) step.set_chain_points(bundle[static_cast<std::size_t>(m)], strands(f, m));
    step.set_writhe_target(mean, target);
    q += step.solve(q);
    REQUIRE(step.report().status == StepStatus::Solved);
    sc.fk(q);
    const P3 pc = sc.points(0);
    double ws[3];
    for (int m = 0; m < 3; ++m) {
      const P3 s = strands(f, m);
      ws[m] = topocoords::writhe_matrix(pc, s).sum();
      pen += penetrations(prev_c, prev[static_cast<std::size_t>(m)], pc, s);
      prev[static_cast<std::size_t>(m)] = s;
    }
    prev_c = pc;
    mean_w = (ws[0] + ws[1] + ws[2]) / 3;
    spread = std::sqrt(((ws[0] - mean_w) * (ws[0] - mean_w) + (ws[1] - mean_w) * (ws[1] - mean_w) +
                        (ws[2] - mean_w) * (ws[2] - mean_w)) / 3);
  }
  CAPTURE(mean_w, spread);
  CHECK(std::abs(mean_w - 1.0) <= 0.05);
  CHECK(spread <= 0.15);
  CHECK(pen == 0);
}

TEST_CASE("step tasks: the far-pair rule skips far pairs only, bounds what it skips, changes nothing") {
  // Chain 0 is pulled (soft row on its tip) from far away towards and past chain 1.
  Chains sc(6, {{0, 0}, {0.45, 0}});
  const double far = 0.15;
  TopologyStep<double> with(sc.nq()), without(sc.nq());
  int tip_task[2];
  TopologyStep<double>* steps[2] = {&with, &without};
  for (int k = 0; k < 2; ++k) {
    steps[k]->add_chain(sc.chains[0].size());
    steps[k]->add_chain(sc.chains[1].size());
    steps[k]->add_guard_pair(0, 1);
    steps[k]->add_writhe_bound(0, 1, 0.5);
    tip_task[k] = steps[k]->add_kinematic_rows(3, KinematicMode::Soft, 10.0);
  }
  with.settings().far_distance = far;
  const int tip = sc.tree.find_link("c0_tip");
  VecX q = VecX::Zero(sc.nq());
  int skipped_frames = 0, close_frames = 0, pen = 0;
  sc.fk(q);
  P3 pa = sc.points(0), pb = sc.points(1);
  for (int f = 0; f < 150; ++f) {
    const MatX K = topocoords::point_jacobian(sc.tree, sc.state, tip, Vec3::Zero());
    const Vec3 goal(0.45, 0.12, 0.4);  // next to chain 1: the tip sweeps towards it
    const Vec3 r = (goal - topocoords::link_point(sc.state, tip, Vec3::Zero())).cwiseMax(-0.02).cwiseMin(0.02);
    for (int k = 0; k < 2; ++k) {
      steps[k]->set_chain(0, pa, sc.jac(0));
      steps[k]->set_chain(1, pb, sc.jac(1));
      steps[k]->set_kinematic_rows(tip_task[k], K, r);
      steps[k]->solve(q);
      REQUIRE(steps[k]->report().status == StepStatus::Solved);
    }
    const double d = topocoords::chain_distance(pa, pb);
    const auto& rep = with.report();
    CAPTURE(f, d, rep.skipped_pairs);
    if (rep.skipped_pairs > 0) {
      ++skipped_frames;
      CHECK(d > far);  // never skips a pair that is close
      CHECK(std::abs(topocoords::writhe_matrix(pa, pb).sum()) <= rep.far_writhe_bound);
      // the skipped rows could not have been active: the same step as without the rule
      CHECK((with.dq() - without.dq()).cwiseAbs().maxCoeff() <= 1e-9);
    }
    if (d <= far) ++close_frames;
    q += with.dq();
    sc.fk(q);
    const P3 na = sc.points(0), nb = sc.points(1);
    pen += penetrations(pa, pb, na, nb);
    pa = na;
    pb = nb;
  }
  CAPTURE(skipped_frames, close_frames);
  CHECK(skipped_frames > 10);  // the rule did skip while far
  CHECK(close_frames > 10);    // and the chains did come close
  CHECK(pen == 0);
}

TEST_CASE("step tasks: no allocation after warm-up with writhe tasks, bounds and the far rule") {
  Chains sc(6, {{0, 0}, {0.05, 0}, {1.0, 0}});
  TopologyStep<double> step(sc.nq());
  for (int k = 0; k < 3; ++k) step.add_chain(sc.chains[static_cast<std::size_t>(k)].size());
  const int w = step.add_writhe_tracking({{0, 1}}, {1.0});
  step.add_writhe_bound(0, 2, 0.5);
  step.add_guard_pair(0, 2);
  const int bundle = step.add_bundle_tracking(1, {2});
  step.settings().far_distance = 0.2;
  std::mt19937_64 rng(13);
  std::vector<VecX> qs;
  std::vector<P3> P[3];
  std::vector<MatX> J[3];
  for (int t = 0; t < 8; ++t) {
    qs.push_back(small_q(rng, sc.nq(), 0.1));
    sc.fk(qs.back());
    for (std::size_t k = 0; k < 3; ++k) {
      P[k].push_back(sc.points(k));
      J[k].push_back(sc.jac(k));
    }
  }
  auto frame = [&](std::size_t t) {
    for (std::size_t k = 0; k < 3; ++k) step.set_chain(static_cast<int>(k), P[k][t], J[k][t]);
    step.set_writhe_target(w, 0.5);
    step.set_writhe_target(bundle, 0.0);
    step.solve(qs[t]);
    return step.report().status;
  };
  for (std::size_t t = 0; t < 2; ++t) REQUIRE(frame(t) == StepStatus::Solved);
  const long before = g_new_calls;
  int solved = 0;
  for (std::size_t t = 2; t < qs.size(); ++t) solved += frame(t) == StepStatus::Solved ? 1 : 0;
  CHECK(g_new_calls - before == 0);
  CHECK(solved == 6);
  CHECK(step.report().skipped_pairs >= 1);  // the far pair (0, 2) was skipped
}

TEST_CASE("step tasks: writhe_jacobian of a pair the far rule skipped is zero, _into is the same "
          "and does not allocate") {
  // Chains 0 and 1 side by side; chain 2 is handed to the step next to them on even frames and
  // at its own place, far away, on odd ones: the guard pair (0, 2) is evaluated, then skipped
  // (T = 0, and J_T zero too, not the last frame's). The tracked pair (0, 1) is never skipped.
  // writhe_jacobian and writhe_jacobian_into agree bit for bit.
  Chains sc(6, {{0, 0}, {0.05, 0}, {1.0, 0}});
  TopologyStep<double> step(sc.nq());
  for (int k = 0; k < 3; ++k) step.add_chain(sc.chains[static_cast<std::size_t>(k)].size());
  const int track = step.add_pair_tracking(0, 1);
  const int far_guard = step.add_guard_pair(0, 2);
  step.settings().far_distance = 0.2;
  const Eigen::Index segments = static_cast<Eigen::Index>(sc.chains[0].size()) - 1;  // of each chain
  std::mt19937_64 rng(15);
  MatX into_track, into_far;
  const MatX J_before = step.writhe_jacobian(track);  // before the first solve(): zero
  REQUIRE(J_before.rows() == segments * segments);
  REQUIRE(J_before.cols() == sc.nq());
  REQUIRE(J_before.isZero(0));
  long warm_calls = 0;
  for (int f = 0; f < 6; ++f) {
    const bool near = f % 2 == 0;
    const VecX q = small_q(rng, sc.nq(), 0.1);
    sc.fk(q);
    for (int k = 0; k < 2; ++k) step.set_chain(k, sc.points(static_cast<std::size_t>(k)), sc.jac(static_cast<std::size_t>(k)));
    P3 p2 = sc.points(2);
    if (near) p2.colwise() += Vec3(-0.9, 0.1, 0);
    step.set_chain(2, p2, sc.jac(2));
    step.set_target(track, MatX::Constant(segments, segments, 0.01));
    step.solve(q);
    CAPTURE(f, topocoords::to_string(step.report().status));
    REQUIRE(step.report().status == StepStatus::Solved);
    REQUIRE(step.report().skipped_pairs == (near ? 0 : 1));
    const MatX J_track = step.writhe_jacobian(track), J_far = step.writhe_jacobian(far_guard);
    REQUIRE(J_track.rows() == segments * segments);
    REQUIRE(J_track.cols() == sc.nq());
    CHECK(J_track.cwiseAbs().maxCoeff() > 0);
    REQUIRE(J_far.rows() == segments * segments);
    REQUIRE(J_far.cols() == sc.nq());
    CHECK(J_far.isZero(0) == !near);
    CHECK(step.writhe(far_guard).isZero(0) == !near);
    const long before = g_new_calls;
    step.writhe_jacobian_into(track, into_track);
    if (!near) step.writhe_jacobian_into(far_guard, into_far);  // (near: may be formed on demand)
    if (f > 1) warm_calls += g_new_calls - before;
    if (near) step.writhe_jacobian_into(far_guard, into_far);
    CHECK(into_track == J_track);
    CHECK(into_far == J_far);
  }
  CHECK(warm_calls == 0);
}

TEST_CASE("step tasks: bad input") {
  Chains sc(4, {{0, 0}, {0.05, 0}});
  TopologyStep<double> step(sc.nq());
  const int a = step.add_chain(sc.chains[0].size()), b = step.add_chain(sc.chains[1].size());
  const int w = step.add_writhe_tracking({{a, b}}, {1.0});
  const VecX q = VecX::Zero(sc.nq());
  sc.fk(q);
  step.set_chain(a, sc.points(0), sc.jac(0));
  step.set_chain(b, sc.points(1), sc.jac(1));
  CHECK(std::isnan(step.writhe_value(w)));  // before the first solve
  step.solve(q);
  CHECK(step.report().status == StepStatus::InvalidInput);  // no target yet
  CHECK(step.dq().isZero(0));
  step.set_writhe_target(w, std::numeric_limits<double>::quiet_NaN());
  step.solve(q);
  CHECK(step.report().status == StepStatus::InvalidInput);
  step.set_writhe_target(w, 0.3);
  step.solve(q);
  CHECK(step.report().status == StepStatus::Solved);
  // programming errors go through TOPOCOORDS_ENSURE (the test main's handler throws)
  CHECK_THROWS(step.add_writhe_tracking({{a, a}}, {1.0}));
  CHECK_THROWS(step.add_writhe_tracking({{a, b}}, {1.0, 2.0}));
  CHECK_THROWS(step.add_writhe_tracking({{a, 7}}, {1.0}));
  CHECK_THROWS(step.add_writhe_bound(a, b, -1.0));
  CHECK_THROWS(step.add_bundle_tracking(a, {}));
  CHECK_THROWS(step.set_writhe_target(99, 1.0));
  const int bound = step.add_writhe_bound(a, b);
  CHECK_THROWS(step.set_weight(bound, 1.0));
  CHECK_THROWS(step.set_writhe_target(bound, 1.0));
}

TEST_CASE("step tasks: determinism (two steps fed the same frames agree bit for bit)") {
  Chains sc(6, {{0, 0}, {0.05, 0}, {0.6, 0}});
  auto make = [&](TopologyStep<double>& step) {
    for (int k = 0; k < 3; ++k) step.add_chain(sc.chains[static_cast<std::size_t>(k)].size());
    const int w = step.add_writhe_tracking({{0, 1}}, {1.0}, 10.0);
    step.add_guard_pair(0, 1);
    step.add_guard_pair(0, 2);
    step.add_writhe_bound(0, 2, 0.5);
    step.settings().far_distance = 0.2;
    return w;
  };
  TopologyStep<double> s1(sc.nq()), s2(sc.nq());
  const int w1 = make(s1), w2 = make(s2);
  std::mt19937_64 rng(14);
  VecX q1 = small_q(rng, sc.nq(), 0.05), q2 = q1;
  for (int f = 0; f < 40; ++f) {
    sc.fk(q1);
    for (int k = 0; k < 3; ++k) s1.set_chain(k, sc.points(static_cast<std::size_t>(k)), sc.jac(static_cast<std::size_t>(k)));
    s1.set_writhe_target(w1, 0.02 * f);
    q1 += s1.solve(q1);
    sc.fk(q2);
    for (int k = 0; k < 3; ++k) s2.set_chain(k, sc.points(static_cast<std::size_t>(k)), sc.jac(static_cast<std::size_t>(k)));
    s2.set_writhe_target(w2, 0.02 * f);
    q2 += s2.solve(q2);
    REQUIRE(s1.report().status == s2.report().status);
    REQUIRE(s1.report().qp_iterations == s2.report().qp_iterations);
    REQUIRE(s1.dq() == s2.dq());  // bitwise
  }
  CHECK(q1 == q2);
}

TEST_CASE("step tasks: one writhe matrix per pair of chains, whatever the order tasks are added") {
  Chains sc(5, {{0, 0}, {0.05, 0}});
  const VecX q = VecX::Constant(sc.nq(), 0.01);
  sc.fk(q);
  VecX dq[2];
  Eigen::Index rows[2];
  for (int order = 0; order < 2; ++order) {
    TopologyStep<double> step(sc.nq());
    const int a = step.add_chain(sc.chains[0].size()), b = step.add_chain(sc.chains[1].size());
    int w = -1, g = -1;
    if (order == 0) {
      g = step.add_guard_pair(a, b);
      w = step.add_writhe_tracking({{a, b}}, {1.0}, 10.0);
    } else {
      w = step.add_writhe_tracking({{b, a}}, {1.0}, 10.0);  // the other order: w is symmetric
      g = step.add_guard_pair(a, b);                          // reuses the pair (b, a)
    }
    step.add_writhe_bound(a, b, 0.5);
    step.set_chain(a, sc.points(0), sc.jac(0));
    step.set_chain(b, sc.points(1), sc.jac(1));
    step.set_writhe_target(w, 0.4);
    dq[order] = step.solve(q);
    REQUIRE(step.report().status == StepStatus::Solved);
    rows[order] = step.problem().C.rows();
    // one pair: its penetration rows, the bound and the distance guard's slots, not two pairs
    CHECK(rows[order] == 5 * 5 + 1 + 5 * 5);
    CHECK_THROWS(step.set_weight(g, 1.0));   // a guard has no weight ...
    CHECK_THROWS(step.set_target(g, MatX::Zero(5, 5)));  // ... and no target
  }
  CHECK((dq[0] - dq[1]).cwiseAbs().maxCoeff() <= 1e-12);
}

namespace {

/// The self-writhe gradient the step uses (the writhe row of its QP, sqrt(weight) dw/dq with
/// weight 1) against central differences of self_writhe(points(q)) / 2 in double (each
/// non-neighbouring segment pair once); the step in Scalar on the same points and Jacobians.
template <class Scalar>
void check_self_writhe_gradient(unsigned seed) {
  std::mt19937_64 rng(seed);
  Chains sc(9, {{0, 0}});
  const VecX q = small_q(rng, sc.nq(), 0.6);  // well bent: every segment pair contributes
  TopologyStep<Scalar> step(sc.nq());
  const int c = step.add_chain(sc.chains[0].size());
  const int task = step.add_self_writhe_tracking(c);
  sc.fk(q);
  const P3 P = sc.points(0);
  step.set_chain(c, P.cast<Scalar>(), sc.jac(0).cast<Scalar>());
  step.set_writhe_target(task, Scalar(0.3));
  step.solve(q.cast<Scalar>());
  REQUIRE(step.report().status == StepStatus::Solved);
  REQUIRE(step.problem().J.rows() == 1);  // the one writhe row
  const Eigen::Matrix<Scalar, 1, Eigen::Dynamic> used = step.problem().J.row(0).head(sc.nq());
  Eigen::RowVectorXd fd(sc.nq());
  const double h = 1e-6;
  for (Eigen::Index k = 0; k < sc.nq(); ++k) {
    VecX qp = q, qm = q;
    qp(k) += h;
    qm(k) -= h;
    sc.fk(qp);
    const double wp = topocoords::self_writhe(sc.points(0)) / 2;
    sc.fk(qm);
    const double wm = topocoords::self_writhe(sc.points(0)) / 2;
    fd(k) = (wp - wm) / (2 * h);
  }
  // central differences with h = 1e-6 are good to ~1e-10; the step's own rounding in Scalar
  // (GLI gradients, the chain rule, the triangle's sum) to a few hundred eps
  const double eps = static_cast<double>(std::numeric_limits<Scalar>::epsilon());
  const double scale = 1 + fd.cwiseAbs().maxCoeff();
  const double tol = (1e-8 + 1000 * eps) * scale;
  const double error = (used.template cast<double>() - fd).cwiseAbs().maxCoeff();
  const double value_error = std::abs(static_cast<double>(step.writhe_value(task)) - topocoords::self_writhe(P) / 2);
  CAPTURE(seed, error, tol, value_error, fd.cwiseAbs().maxCoeff());
  CHECK(error <= tol);
  CHECK(value_error <= 100 * eps);
  CHECK(fd.cwiseAbs().maxCoeff() > 0.01);  // not a vacuous comparison
}

}  // namespace

TEST_CASE("step tasks: the self-writhe gradient of the step matches finite differences") {
  for (unsigned seed : {21u, 22u, 23u}) {
    check_self_writhe_gradient<double>(seed);
    check_self_writhe_gradient<float>(seed);
  }
  // the convention (docs/step.md, "Self pairs"): cut at point k into pieces a, b sharing it,
  // w_self(c) = w_self(a) + w_self(b) + w(a, b)
  std::mt19937_64 rng(25);
  Chains sc(9, {{0, 0}});
  sc.fk(small_q(rng, sc.nq(), 0.6));
  const P3 P = sc.points(0);
  const P3 a = P.leftCols(5), b = P.rightCols(P.cols() - 4);
  const double split = topocoords::self_writhe(a) / 2 + topocoords::self_writhe(b) / 2 + topocoords::writhe(a, b);
  CHECK(std::abs(topocoords::self_writhe(P) / 2 - split) <= 1e-14);
}

TEST_CASE("step tasks: no allocation after warm-up with a self-writhe task, a self bound and the self guard") {
  Chains sc(8, {{0, 0}});
  TopologyStep<double> step(sc.nq());
  const int c = step.add_chain(sc.chains[0].size());
  const int w = step.add_self_writhe_tracking(c, 10.0);
  step.add_writhe_bound(c, c, 0.3);
  std::mt19937_64 rng(24);
  VecX q = small_q(rng, sc.nq(), 0.3);
  auto frame = [&]() {
    sc.fk(q);
    const P3 P = sc.points(0);
    const MatX J = sc.jac(0);
    const long before = g_new_calls;
    step.set_chain(c, P, J);
    step.set_writhe_target(w, 1.0);
    q += step.solve(q);
    return g_new_calls - before;
  };
  for (int f = 0; f < 3; ++f) frame();
  long allocations = 0;
  for (int f = 0; f < 10; ++f) allocations += frame();
  CHECK(allocations == 0);
  CHECK(step.report().status == StepStatus::Solved);
}

TEST_CASE("step tasks: self pairs, bad input") {
  Chains sc(5, {{0, 0}, {0.3, 0}});
  Chains shortc(2, {{0, 0}});  // 2 segments: no non-neighbouring segment pair
  TopologyStep<double> step(sc.nq());
  const int c = step.add_chain(sc.chains[0].size());
  const int d = step.add_chain(sc.chains[1].size());
  const int two = step.add_chain(shortc.chains[0].size());  // 3 points
  const int fixed = step.add_constant_chain(6);
  // refused (TOPOCOORDS_ENSURE; the test main's handler throws) and nothing added
  CHECK_THROWS(step.add_self_writhe_tracking(two));
  CHECK_THROWS(step.add_self_writhe_tracking(fixed));  // a constant chain cannot change its shape
  CHECK_THROWS(step.add_self_writhe_tracking(c, -1.0));
  CHECK_THROWS(step.add_self_writhe_tracking(9));
  CHECK_THROWS(step.add_writhe_bound(two, two, 0.5));
  CHECK_THROWS(step.add_writhe_bound(c, c, -0.5));
  CHECK_THROWS(step.set_distance_guard(two, two, true));
  CHECK_THROWS(step.set_distance_guard(fixed, fixed, true));
  CHECK_THROWS(step.add_pair_tracking(c, c));  // no pair tracking of a chain with itself
  CHECK_THROWS(step.add_guard_pair(c, c));
  CHECK_THROWS(step.add_writhe_tracking({{c, c}}, {1.0}));  // self terms: add_self_writhe_tracking
  CHECK_FALSE(step.distance_guarded(c, c));
  // accepted; a missing or NaN target is InvalidInput at solve, dq = 0
  const int self = step.add_self_writhe_tracking(c);
  const int bound = step.add_writhe_bound(c, c, 0.5);
  CHECK(step.distance_guarded(c, c));
  CHECK_FALSE(step.distance_guarded(d, d));
  const VecX q = VecX::Zero(sc.nq());
  sc.fk(q);
  shortc.fk(VecX::Zero(shortc.nq()));
  step.set_chain(c, sc.points(0), sc.jac(0));
  step.set_chain(d, sc.points(1), sc.jac(1));
  step.set_chain(two, shortc.points(0), MatX::Zero(3 * shortc.chains[0].size(), sc.nq()));
  step.set_chain_points(fixed, P3::Zero(3, 6).colwise() + Vec3(1, 1, 1));
  CHECK(std::isnan(step.writhe_value(self)));  // before the first solve
  step.solve(q);
  CHECK(step.report().status == StepStatus::InvalidInput);
  CHECK(step.dq().isZero(0));
  step.set_writhe_target(self, std::numeric_limits<double>::quiet_NaN());
  step.solve(q);
  CHECK(step.report().status == StepStatus::InvalidInput);
  step.set_writhe_target(self, 0.2);
  step.solve(q);
  CHECK(step.report().status == StepStatus::Solved);
  CHECK(step.writhe_value(self) == step.writhe_value(bound));
  CHECK(std::abs(step.writhe_value(self) - topocoords::self_writhe(sc.points(0)) / 2) <= 1e-15);
  CHECK_THROWS(step.set_weight(bound, 1.0));  // a bound has no weight
  step.set_weight(self, 2.0);
  // a chain of 5 segments: 25 slots of guard rows for the self pair in C, after one bound row
  CHECK(step.problem().C.rows() == 1 + 25);
  step.set_distance_guard(c, c, false);
  CHECK_FALSE(step.distance_guarded(c, c));
  step.solve(q);
  CHECK(step.report().status == StepStatus::Solved);
  CHECK(step.problem().C.rows() == 1);
}
