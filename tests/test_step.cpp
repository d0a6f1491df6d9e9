// Tests of topocoords/step.hpp: one step of eq. (9) of Ho & Komura 2009.
//
// Models: two serial chains of universal joints crossing each other (chain a along x, chain b
// along y above it), plus a third chain (a guard) and an external partner without a Jacobian.
// Oracles: the QP's own optimality (dq = 0 is feasible, so the objective at dq is no larger),
// central finite differences of writhe_matrix over q for the assembled d vec(T)/dq, the bounds
// re-evaluated after applying dq, and a counting operator new.
#include <catch2/catch.hpp>

#include <Eigen/Core>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <random>
#include <type_traits>
#include <vector>

#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/step.hpp"

// ---------------------------------------------------------------------------------------------
// Allocation counting.
#include "support/counting_new.hpp"

namespace {

using topocoords::JointType;
using topocoords::KinematicMode;
using topocoords::StepStatus;
using topocoords::TopologyStep;

template <class S>
using MatX = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
template <class S>
using VecX = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S>
using Vec3 = Eigen::Matrix<S, 3, 1>;

/// Three chains of 5 universal joints (6 points, 5 segments, 10 coordinates each) in one tree:
/// a along x from the origin, b along y crossing above a, g (the guard) along y crossing below.
template <class S>
struct Scene {
  topocoords::KinematicTree<S> tree;
  topocoords::PointChain<S> a, b, g;
  topocoords::KinematicState<S> state;

  Scene() {
    using topocoords::add_serial_body;
    using topocoords::kRootLink;
    const int tip_a =
        add_serial_body<S>(tree, kRootLink, Vec3<S>::Zero(), 5, JointType::Universal, S(0.1), "a");
    Eigen::Matrix<S, 3, 3> rz;
    rz << S(0), S(-1), S(0), S(1), S(0), S(0), S(0), S(0), S(1);
    const int base_b = tree.add_fixed(kRootLink, Vec3<S>(S(0.25), S(-0.25), S(0.04)), "base_b");
    tree.set_offset_rotation(base_b, rz);
    const int tip_b =
        add_serial_body<S>(tree, base_b, Vec3<S>::Zero(), 5, JointType::Universal, S(0.1), "b");
    const int base_g = tree.add_fixed(kRootLink, Vec3<S>(S(0.15), S(-0.25), S(-0.06)), "base_g");
    tree.set_offset_rotation(base_g, rz);
    const int tip_g =
        add_serial_body<S>(tree, base_g, Vec3<S>::Zero(), 5, JointType::Universal, S(0.1), "g");
    a = topocoords::point_path(tree, tree.find_link("a0"), tip_a);
    b = topocoords::point_path(tree, tree.find_link("b0"), tip_b);
    g = topocoords::point_path(tree, tree.find_link("g0"), tip_g);
  }
  Eigen::Index nq() const { return tree.num_coordinates(); }

  void fk(const VecX<S>& q) { topocoords::forward_kinematics_into(tree, q, state); }
  Eigen::Matrix<S, 3, Eigen::Dynamic> points(const topocoords::PointChain<S>& c) const {
    return topocoords::chain_points(state, c);
  }
  MatX<S> jac(const topocoords::PointChain<S>& c) const {
    return topocoords::chain_jacobian(tree, state, c);
  }
  MatX<S> jac_compact(const topocoords::PointChain<S>& c) const {
    return topocoords::chain_jacobian_compact(tree, state, c);
  }
  MatX<S> writhe(const VecX<S>& q, const topocoords::PointChain<S>& c1,
                 const topocoords::PointChain<S>& c2) {
    fk(q);
    return topocoords::writhe_matrix(points(c1), points(c2));
  }
};

template <class S>
VecX<S> random_q(std::mt19937_64& rng, Eigen::Index n, double amplitude) {
  std::uniform_real_distribution<double> u(-amplitude, amplitude);
  VecX<S> q(n);
  for (Eigen::Index i = 0; i < n; ++i) q(i) = static_cast<S>(u(rng));
  return q;
}

/// A step over the scene: task 0 tracks (a, b), task 1 guards (a, g); chains 0, 1, 2 = a, b, g.
template <class S>
struct Setup {
  Scene<S> scene;
  TopologyStep<S> step;
  int ca = -1, cb = -1, cg = -1, track = -1, guard = -1;
  explicit Setup(bool compact = false) : step(scene.tree.num_coordinates()) {
    if (compact) {
      ca = step.add_chain(scene.a.size(), scene.a.coordinates());
      cb = step.add_chain(scene.b.size(), scene.b.coordinates());
      cg = step.add_chain(scene.g.size(), scene.g.coordinates());
    } else {
      ca = step.add_chain(scene.a.size());
      cb = step.add_chain(scene.b.size());
      cg = step.add_chain(scene.g.size());
    }
    track = step.add_pair_tracking(ca, cb);
    guard = step.add_guard_pair(ca, cg);
  }
  void load(const VecX<S>& q, bool compact = false) {
    scene.fk(q);
    if (compact) {
      step.set_chain(ca, scene.points(scene.a), scene.jac_compact(scene.a));
      step.set_chain(cb, scene.points(scene.b), scene.jac_compact(scene.b));
      step.set_chain(cg, scene.points(scene.g), scene.jac_compact(scene.g));
    } else {
      step.set_chain(ca, scene.points(scene.a), scene.jac(scene.a));
      step.set_chain(cb, scene.points(scene.b), scene.jac(scene.b));
      step.set_chain(cg, scene.points(scene.g), scene.jac(scene.g));
    }
  }
};

/// A target: writhe 0.8 spread as eq. (4) places it (the arms twisting around each other).
template <class S>
MatX<S> target_matrix(Eigen::Index n1, Eigen::Index n2, S writhe) {
  topocoords::TopologyCoordinates<S> c{writhe, S(-0.785398), Eigen::Matrix<S, 2, 1>::Zero()};
  return topocoords::desired_writhe_matrix<S>(n1, n2, c);
}

template <class S>
S vec_norm2(const MatX<S>& M) {
  return M.squaredNorm();
}

/// Checks the linearised bounds of the last step.
template <class S>
void check_linear_bounds(TopologyStep<S>& step, int task, const VecX<S>& dq, S s, S tol) {
  const MatX<S>& T = step.writhe(task);
  const MatX<S> J = step.writhe_jacobian(task);
  const Eigen::Index n1 = T.rows();
  for (Eigen::Index j = 0; j < T.cols(); ++j) {
    for (Eigen::Index i = 0; i < n1; ++i) {
      const S lin = T(i, j) + J.row(i + n1 * j).dot(dq);
      CAPTURE(i, j, T(i, j), lin);
      CHECK(std::abs(lin) <= std::max(s, std::abs(T(i, j))) + tol);
    }
  }
}

/// Largest |central difference of T(a, c2) over q - the step's writhe_jacobian J| (25 x nq).
double jacobian_fd_error(Setup<double>& su, const VecX<double>& q,
                         const topocoords::PointChain<double>& c2, const MatX<double>& J) {
  const double h = 1e-6;
  double err = 0;
  for (Eigen::Index k = 0; k < su.scene.nq(); ++k) {
    VecX<double> qp = q, qm = q;
    qp(k) += h;
    qm(k) -= h;
    const MatX<double> fd = (su.scene.writhe(qp, su.scene.a, c2) - su.scene.writhe(qm, su.scene.a, c2)) / (2 * h);
    for (Eigen::Index r = 0; r < 25; ++r) err = std::max(err, std::abs(fd(r % 5, r / 5) - J(r, k)));
  }
  return err;
}

}  // namespace

TEST_CASE("step: d vec(T)/dq matches central differences (full and compact Jacobians)") {
  std::mt19937_64 rng(11);
  for (int compact = 0; compact < 2; ++compact) {
    Setup<double> su(compact == 1);
    const VecX<double> q = random_q<double>(rng, su.scene.nq(), 0.4);
    su.load(q, compact == 1);
    su.step.set_target(su.track, target_matrix<double>(5, 5, 0.5));
    REQUIRE(su.step.solve(q).size() == su.scene.nq());
    REQUIRE(su.step.report().status == StepStatus::Solved);
    for (int task : {su.track, su.guard}) {
      const MatX<double> J = su.step.writhe_jacobian(task);
      const auto& c2 = task == su.track ? su.scene.b : su.scene.g;
      REQUIRE(J.rows() == 25);
      REQUIRE(J.cols() == su.scene.nq());
      const double err = jacobian_fd_error(su, q, c2, J);
      CAPTURE(compact, task, err);
      CHECK(err < 1e-7);
    }
  }
}

TEST_CASE("step: a pair whose rows all drop is not given a Jacobian, and its rows are right to drop") {
  // A guard pair (a against g) without tracking rows: with a small trust region the bound on
  // each row's reach drops every one of its penetration rows, so the step skips its chain rule
  // (report().jacobians_formed counts the tracked pair only); writhe_jacobian() still forms it
  // on demand, to central differences, and every row meets the exact drop rule with it.
  std::mt19937_64 rng(12);
  int unformed = 0, formed_both = 0;
  for (int t = 0; t < 30; ++t) {
    Setup<double> su;
    const double max_step = t % 3 == 0 ? 0.2 : 0.002;
    su.step.settings().max_step = max_step;
    const VecX<double> q = random_q<double>(rng, su.scene.nq(), 0.4);
    su.load(q);
    su.step.set_target(su.track, target_matrix<double>(5, 5, 0.5));
    su.step.solve(q);
    const auto& rep = su.step.report();
    CAPTURE(t, topocoords::to_string(rep.status));
    REQUIRE(rep.status == StepStatus::Solved);
    REQUIRE(rep.jacobians_formed >= 1);  // the tracked pair's rows read it
    REQUIRE(rep.jacobians_formed <= 2);
    const MatX<double> J = su.step.writhe_jacobian(su.guard);
    const MatX<double>& T = su.step.writhe(su.guard);
    CHECK(jacobian_fd_error(su, q, su.scene.g, J) < 1e-7);
    if (rep.jacobians_formed == 2) {
      ++formed_both;
      continue;
    }
    ++unformed;
    const auto& settings = su.step.settings();
    const double backed_off = settings.penetration_bound - settings.penetration_bound_margin;
    for (Eigen::Index r = 0; r < 25; ++r) {
      // the full row's 1-norm is at most the compact row's (shared coordinates add up)
      const double reach = 1.01 * max_step * J.row(r).cwiseAbs().sum();
      CAPTURE(r, T(r % 5, r / 5), reach);
      CHECK(std::abs(T(r % 5, r / 5)) + reach < backed_off);
    }
  }
  CHECK(unformed >= 5);
  CHECK(formed_both >= 5);
}

TEST_CASE("step: reduces the linearised topology error and respects every bound") {
  std::mt19937_64 rng(2024);
  Setup<double> su;
  const double s = 0.2, max_step = 0.02;
  su.step.settings().max_step = max_step;
  VecX<double> lo = VecX<double>::Constant(su.scene.nq(), -0.6);
  VecX<double> hi = VecX<double>::Constant(su.scene.nq(), 0.6);
  su.step.set_joint_limits(lo, hi);
  const MatX<double> Td = target_matrix<double>(5, 5, 0.8);
  double worst_slack = 0;
  int decreased = 0;
  const int trials = 40;
  for (int t = 0; t < trials; ++t) {
    const VecX<double> q = random_q<double>(rng, su.scene.nq(), 0.5);
    su.load(q);
    su.step.set_target(su.track, Td);
    const VecX<double> dq = su.step.solve(q);
    const auto& rep = su.step.report();
    CAPTURE(t, topocoords::to_string(rep.status), topocoords::to_string(rep.qp_status));
    REQUIRE(rep.status == StepStatus::Solved);
    const MatX<double> T = su.step.writhe(su.track);
    const MatX<double> JT = su.step.writhe_jacobian(su.track);
    Eigen::Map<const VecX<double>> e0(T.data(), 25);
    Eigen::Map<const VecX<double>> td(Td.data(), 25);
    const VecX<double> r0 = e0 - td;
    const VecX<double> r1 = r0 + JT * dq;
    // Optimality against the feasible dq = 0: the objective of eq. (9) does not grow.
    CHECK(r1.squaredNorm() + dq.squaredNorm() <= r0.squaredNorm() * (1 + 1e-12) + 1e-15);
    if (r1.norm() < r0.norm() * (1 - 1e-6)) ++decreased;
    // Bounds: trust region, joint limits, linearised penetration rows (both pairs).
    CHECK(dq.cwiseAbs().maxCoeff() <= max_step * (1 + 1e-9));
    CHECK(((q + dq).array() >= lo.array() - 1e-12).all());
    CHECK(((q + dq).array() <= hi.array() + 1e-12).all());
    check_linear_bounds(su.step, su.track, dq, s, 1e-9);
    check_linear_bounds(su.step, su.guard, dq, s, 1e-9);
    CHECK(rep.penetration_excess <= 1e-9);
    // Applied: every |T_ij| <= max(s, |T_ij before|) + linearisation slack.
    const VecX<double> q1 = q + dq;
    for (int task : {su.track, su.guard}) {
      const auto& c2 = task == su.track ? su.scene.b : su.scene.g;
      const MatX<double> Tb = su.step.writhe(task);
      const MatX<double> Ta = su.scene.writhe(q1, su.scene.a, c2);
      for (Eigen::Index k = 0; k < Ta.size(); ++k) {
        const double excess = std::abs(Ta(k)) - std::max(s, std::abs(Tb(k)));
        worst_slack = std::max(worst_slack, excess);
      }
    }
  }
  CAPTURE(worst_slack, decreased);
  CHECK(worst_slack < 2e-3);  // second order in max_step = 0.02
  CHECK(decreased >= trials * 3 / 4);
}

TEST_CASE("step: the relaxed bound keeps dq = 0 feasible when |T| already exceeds s") {
  std::mt19937_64 rng(7);
  Setup<double> su;
  su.step.settings().penetration_bound = 1e-3;  // nearly every entry exceeds it
  su.step.settings().drop_inactive_rows = false;
  int exceeded = 0;
  for (int t = 0; t < 20; ++t) {
    const VecX<double> q = random_q<double>(rng, su.scene.nq(), 0.5);
    su.load(q);
    su.step.set_target(su.track, target_matrix<double>(5, 5, 1.5));  // asks for growth
    const VecX<double> dq = su.step.solve(q);
    CAPTURE(t, topocoords::to_string(su.step.report().qp_status), su.step.report().certify_resolves,
            su.step.report().guard_rows);
    REQUIRE(su.step.report().status == StepStatus::Solved);
    exceeded += static_cast<int>((su.step.writhe(su.track).array().abs() > 1e-3).count());
    check_linear_bounds(su.step, su.track, dq, 1e-3, 1e-9);
    check_linear_bounds(su.step, su.guard, dq, 1e-3, 1e-9);
    // The problem itself admits 0: every row and bound holds at dq = 0 -- unless a certification
    // re-solve tightened rows past it (docs/step.md: the fallback problem relaxes them again).
    const auto& p = su.step.problem();
    if (su.step.report().certify_resolves == 0) {
      CHECK((p.l.array() <= 0).all());
      CHECK((p.u.array() >= 0).all());
    }
    CHECK((p.lb.array() <= 0).all());
    CHECK((p.ub.array() >= 0).all());
  }
  CHECK(exceeded > 100);
  // A configuration outside its joint limits may stay there (bounds relaxed to include 0).
  const VecX<double> q = VecX<double>::Constant(su.scene.nq(), 0.3);
  su.step.set_joint_limits(VecX<double>::Constant(su.scene.nq(), 0.5),
                           VecX<double>::Constant(su.scene.nq(), 1.0));
  su.load(q);
  su.step.solve(q);
  REQUIRE(su.step.report().status == StepStatus::Solved);
  CHECK((su.step.problem().lb.array() <= 0).all());
  CHECK((su.step.dq().array() >= -1e-12).all());  // may only move towards the limits
}

TEST_CASE("step: hard kinematic rows hold to 1e-8, soft rows are tracked") {
  std::mt19937_64 rng(99);
  Setup<double> su;
  const int tip_a = su.scene.tree.find_link("atip");
  const int tip_b = su.scene.tree.find_link("btip");
  const int hold = su.step.add_kinematic_rows(3);                         // a's tip fixed
  const int move = su.step.add_kinematic_rows(3, KinematicMode::Hard);    // b's tip moved
  const int soft = su.step.add_kinematic_rows(1, KinematicMode::Soft, 10);
  double worst = 0;
  for (int t = 0; t < 20; ++t) {
    const VecX<double> q = random_q<double>(rng, su.scene.nq(), 0.5);
    su.load(q);
    su.step.set_target(su.track, target_matrix<double>(5, 5, 0.8));
    const MatX<double> Ka = topocoords::point_jacobian(su.scene.tree, su.scene.state, tip_a,
                                                       Vec3<double>::Zero());
    const MatX<double> Kb = topocoords::point_jacobian(su.scene.tree, su.scene.state, tip_b,
                                                       Vec3<double>::Zero());
    const VecX<double> rb = Vec3<double>(0.002, -0.001, 0.001);
    su.step.set_kinematic_rows(hold, Ka, Vec3<double>::Zero());
    su.step.set_kinematic_rows(move, Kb, rb);
    su.step.set_kinematic_rows(soft, MatX<double>::Ones(1, su.scene.nq()),
                               VecX<double>::Constant(1, 0.01));
    const VecX<double> dq = su.step.solve(q);
    CAPTURE(t, topocoords::to_string(su.step.report().qp_status));
    REQUIRE(su.step.report().status == StepStatus::Solved);
    worst = std::max(worst, (Ka * dq).cwiseAbs().maxCoeff());
    worst = std::max(worst, (Kb * dq - rb).cwiseAbs().maxCoeff());
    CHECK(su.step.report().kinematic_residual <= 1e-8);
    CHECK(su.step.report().kinematic_residual >= 0);
  }
  CAPTURE(worst);
  CHECK(worst <= 1e-8);
}

TEST_CASE("step: an over-constrained frame returns the best feasible step and says so") {
  std::mt19937_64 rng(5);
  Setup<double> su;
  su.step.settings().max_step = 0.01;
  const Eigen::Index nq = su.scene.nq();
  // Every coordinate asked to move by 0.05 > max_step: the hard rows cannot hold.
  const int rows = su.step.add_kinematic_rows(nq);
  for (int t = 0; t < 5; ++t) {
    const VecX<double> q = random_q<double>(rng, nq, 0.5);
    su.load(q);
    su.step.set_target(su.track, target_matrix<double>(5, 5, 0.8));
    su.step.set_kinematic_rows(rows, MatX<double>::Identity(nq, nq), VecX<double>::Constant(nq, 0.05));
    const VecX<double> dq = su.step.solve(q);
    const auto& rep = su.step.report();
    CAPTURE(t, topocoords::to_string(rep.status), topocoords::to_string(rep.qp_status));
    CHECK(rep.status == StepStatus::KinematicsRelaxed);
    CHECK(rep.qp_status_hard == topocoords::QpStatus::Infeasible);
    CHECK(rep.qp_status == topocoords::QpStatus::Solved);
    CHECK(dq.allFinite());
    CHECK(dq.cwiseAbs().maxCoeff() <= 0.01 * (1 + 1e-9));
    check_linear_bounds(su.step, su.track, dq, 0.2, 1e-9);
    check_linear_bounds(su.step, su.guard, dq, 0.2, 1e-9);
    // The soft version pulls every coordinate towards +0.05: most sit at the trust region.
    CHECK((dq.array() > 0.005).count() > nq / 2);
    CHECK(rep.kinematic_residual > 0.03);
  }
}

TEST_CASE("step: invalid input gives InvalidInput and dq = 0") {
  Setup<double> su;
  const Eigen::Index nq = su.scene.nq();
  const VecX<double> q = VecX<double>::Constant(nq, 0.1);
  su.load(q);
  su.step.set_target(su.track, target_matrix<double>(5, 5, 0.8));
  su.step.solve(q);
  REQUIRE(su.step.report().status == StepStatus::Solved);
  REQUIRE(su.step.dq().cwiseAbs().maxCoeff() > 0);

  SECTION("NaN in a Jacobian") {
    MatX<double> J = su.scene.jac(su.scene.b);
    J(4, 3) = std::numeric_limits<double>::quiet_NaN();
    su.step.set_chain(su.cb, su.scene.points(su.scene.b), J);
  }
  SECTION("NaN in the points") {
    Eigen::Matrix3Xd P = su.scene.points(su.scene.g);
    P(1, 2) = std::numeric_limits<double>::infinity();
    su.step.set_chain(su.cg, P, su.scene.jac(su.scene.g));
  }
  SECTION("a Jacobian of the wrong size") {
    su.step.set_chain(su.ca, su.scene.points(su.scene.a), MatX<double>::Zero(18, nq - 1));
  }
  SECTION("points of the wrong size") {
    su.step.set_chain(su.ca, Eigen::Matrix3Xd::Zero(3, 5), su.scene.jac(su.scene.a));
  }
  SECTION("a target of the wrong size") { su.step.set_target(su.track, MatX<double>::Zero(4, 5)); }
  SECTION("a NaN target") {
    MatX<double> Td = target_matrix<double>(5, 5, 0.8);
    Td(2, 2) = std::numeric_limits<double>::quiet_NaN();
    su.step.set_target(su.track, Td);
  }
  SECTION("kinematic rows with NaN") {
    const int k = su.step.add_kinematic_rows(2);
    MatX<double> K = MatX<double>::Zero(2, nq);
    K(1, 1) = std::numeric_limits<double>::quiet_NaN();
    su.step.set_kinematic_rows(k, K, VecX<double>::Zero(2));
  }
  SECTION("kinematic rows never set") { su.step.add_kinematic_rows(2); }
  SECTION("a q of the wrong size") {
    const VecX<double> dq = su.step.solve(VecX<double>::Zero(nq + 1));
    CHECK(su.step.report().status == StepStatus::InvalidInput);
    CHECK(dq.size() == nq);
    CHECK(dq.isZero(0));
    return;
  }
  SECTION("a NaN in q") {
    VecX<double> qn = q;
    qn(0) = std::numeric_limits<double>::quiet_NaN();
    su.step.solve(qn);
    CHECK(su.step.report().status == StepStatus::InvalidInput);
    CHECK(su.step.dq().isZero(0));
    return;
  }
  const VecX<double> dq = su.step.solve(q);
  CHECK(su.step.report().status == StepStatus::InvalidInput);
  CHECK(dq.size() == nq);
  CHECK(dq.isZero(0));
  CHECK(std::isnan(su.step.report().prediction_error));
}

TEST_CASE("step: no allocation after warm-up") {
  std::mt19937_64 rng(3);
  Setup<double> su;
  const int tip_a = su.scene.tree.find_link("atip");
  const int hold = su.step.add_kinematic_rows(3);
  const Eigen::Index nq = su.scene.nq();
  su.step.set_joint_limits(VecX<double>::Constant(nq, -1), VecX<double>::Constant(nq, 1));
  const MatX<double> Td = target_matrix<double>(5, 5, 0.8);
  su.step.set_target(su.track, Td);
  // Inputs prepared outside the counted region.
  std::vector<VecX<double>> qs;
  std::vector<Eigen::Matrix3Xd> Pa, Pb, Pg;
  std::vector<MatX<double>> Ja, Jb, Jg, K;
  for (int t = 0; t < 12; ++t) {
    qs.push_back(random_q<double>(rng, nq, 0.5));
    su.scene.fk(qs.back());
    Pa.push_back(su.scene.points(su.scene.a));
    Pb.push_back(su.scene.points(su.scene.b));
    Pg.push_back(su.scene.points(su.scene.g));
    Ja.push_back(su.scene.jac(su.scene.a));
    Jb.push_back(su.scene.jac(su.scene.b));
    Jg.push_back(su.scene.jac(su.scene.g));
    K.push_back(topocoords::point_jacobian(su.scene.tree, su.scene.state, tip_a, Eigen::Vector3d::Zero()));
  }
  const Eigen::Vector3d zero3 = Eigen::Vector3d::Zero();
  auto frame = [&](std::size_t t) {
    su.step.set_chain(su.ca, Pa[t], Ja[t]);
    su.step.set_chain(su.cb, Pb[t], Jb[t]);
    su.step.set_chain(su.cg, Pg[t], Jg[t]);
    su.step.set_kinematic_rows(hold, K[t], zero3);
    su.step.set_target(su.track, Td);
    su.step.solve(qs[t]);
    return su.step.report().status;
  };
  for (std::size_t t = 0; t < 2; ++t) REQUIRE(frame(t) == StepStatus::Solved);
  const long before = g_new_calls;
  int solved = 0;
  for (std::size_t t = 2; t < qs.size(); ++t) solved += frame(t) == StepStatus::Solved ? 1 : 0;
  const long news = g_new_calls - before;
  CHECK(news == 0);
  CHECK(solved == 10);
}

TEST_CASE("step: dropped rows, compact Jacobians and cold starts give the same dq") {
  std::mt19937_64 rng(42);
  Setup<double> full, compact(true), nodrop, cold;
  nodrop.step.settings().drop_inactive_rows = false;
  cold.step.settings().warm_start = false;
  const MatX<double> Td = target_matrix<double>(5, 5, 0.8);
  Eigen::Index dropped = 0;
  for (int t = 0; t < 15; ++t) {
    const VecX<double> q = random_q<double>(rng, full.scene.nq(), 0.5);
    full.load(q);
    compact.load(q, true);
    nodrop.load(q);
    cold.load(q);
    for (auto* su : {&full, &compact, &nodrop, &cold}) su->step.set_target(su->track, Td);
    const VecX<double> d0 = full.step.solve(q);
    const VecX<double> d1 = compact.step.solve(q);
    const VecX<double> d2 = nodrop.step.solve(q);
    const VecX<double> d3 = cold.step.solve(q);
    dropped += full.step.report().dropped_rows;
    CHECK(nodrop.step.report().dropped_rows == 0);
    CAPTURE(t);
    CHECK((d0 - d1).cwiseAbs().maxCoeff() <= 1e-10);
    CHECK((d0 - d2).cwiseAbs().maxCoeff() <= 1e-10);
    CHECK((d0 - d3).cwiseAbs().maxCoeff() <= 1e-10);
  }
  CHECK(dropped > 0);
}

TEST_CASE("step: frame loop converges towards the target, prediction error is second order") {
  topocoords::TopologyCoordinates<double> target{0.6, -0.785398, Eigen::Vector2d::Zero()};
  const MatX<double> Td = topocoords::desired_writhe_matrix<double>(5, 5, target);
  struct Run {
    double first_error = 0, last_error = 0, worst_prediction = 0;
  };
  auto run = [&](double max_step, int frames) {
    Setup<double> su;
    su.step.settings().max_step = max_step;
    VecX<double> q = VecX<double>::Zero(su.scene.nq());
    Run r;
    for (int frame = 0; frame < frames; ++frame) {
      su.load(q);
      su.step.set_target(su.track, target);
      const VecX<double>& dq = su.step.solve(q);
      REQUIRE(su.step.report().status == StepStatus::Solved);
      const double err = (su.step.writhe(su.track) - Td).norm();
      if (frame == 0) {
        r.first_error = err;
        CHECK(std::isnan(su.step.report().prediction_error));
      } else {
        r.worst_prediction = std::max(r.worst_prediction, su.step.report().prediction_error);
      }
      r.last_error = err;
      q += dq;
    }
    return r;
  };
  const Run a = run(0.01, 150);
  CAPTURE(a.first_error, a.last_error, a.worst_prediction);
  CHECK(a.last_error < 0.75 * a.first_error);
  // Halving the trust region (the steps are at it early on) quarters the prediction error.
  const Run b = run(0.01, 8), c = run(0.005, 8);
  CAPTURE(b.worst_prediction, c.worst_prediction);
  CHECK(b.worst_prediction > 2.5 * c.worst_prediction);
  CHECK(b.worst_prediction < 6 * c.worst_prediction);
}

TEST_CASE("step: an external partner without a Jacobian") {
  Setup<double> su;
  TopologyStep<double> step(su.scene.nq());
  const int ca = step.add_chain(su.scene.a.size(), su.scene.a.coordinates());
  const int ext = step.add_constant_chain(6);
  const int task = step.add_pair_tracking(ca, ext);
  const VecX<double> q = VecX<double>::Constant(su.scene.nq(), 0.05);
  su.scene.fk(q);
  Eigen::Matrix3Xd P(3, 6);
  for (int k = 0; k < 6; ++k) P.col(k) = Eigen::Vector3d(0.25, -0.25 + 0.1 * k, 0.04);
  step.set_chain(ca, su.scene.points(su.scene.a), su.scene.jac_compact(su.scene.a));
  step.set_chain_points(ext, P);
  step.set_target(task, target_matrix<double>(5, 5, 0.5));
  const VecX<double> dq = step.solve(q);
  REQUIRE(step.report().status == StepStatus::Solved);
  CHECK(dq.cwiseAbs().maxCoeff() > 0);
  // Only chain a's coordinates move.
  for (Eigen::Index i = 0; i < su.scene.nq(); ++i) {
    const bool moves_a = su.scene.a.compact_column(static_cast<int>(i)) >= 0;
    if (!moves_a) CHECK(dq(i) == 0);
  }
  CHECK(step.report().tracking_error > step.report().predicted_tracking_error);
}

TEST_CASE("step: float and long double") {
  std::mt19937_64 rng(8);
  {
    Setup<float> su;
    const VecX<float> q = random_q<float>(rng, su.scene.nq(), 0.5);
    su.load(q);
    su.step.set_target(su.track, target_matrix<float>(5, 5, 0.8f));
    const VecX<float> dq = su.step.solve(q);
    CAPTURE(topocoords::to_string(su.step.report().qp_status));
    REQUIRE(su.step.report().status == StepStatus::Solved);
    CHECK(su.step.report().predicted_tracking_error < su.step.report().tracking_error);
    check_linear_bounds(su.step, su.track, dq, 0.2f, 1e-4f);
  }
  {
    Setup<long double> su;
    const VecX<long double> q = random_q<long double>(rng, su.scene.nq(), 0.5);
    su.load(q);
    su.step.set_target(su.track, target_matrix<long double>(5, 5, 0.8L));
    const VecX<long double> dq = su.step.solve(q);
    REQUIRE(su.step.report().status == StepStatus::Solved);
    CHECK(su.step.report().predicted_tracking_error < su.step.report().tracking_error);
    check_linear_bounds(su.step, su.track, dq, 0.2L, 1e-12L);
  }
}

TEST_CASE("step: invalid indices fail the precondition") {
  TopologyStep<double> step(4);
  CHECK_THROWS(step.add_chain(1));
  const int c = step.add_chain(3);
  CHECK_THROWS(step.add_pair_tracking(c, c));
  CHECK_THROWS(step.add_guard_pair(c, 5));
  CHECK_THROWS(step.set_target(3, Eigen::MatrixXd::Zero(2, 2)));
  CHECK_THROWS(step.add_kinematic_rows(0));
}

namespace {

/// A solver of the concept that forwards to the built-in one and counts its calls; without
/// solve_into when cold_only (qp_solve_into then falls back to solve).
template <bool cold_only>
struct CountingSolver {
  using Scalar = double;
  topocoords::DualActiveSetSolver<double> inner;
  int calls = 0;
  topocoords::QpResult<double> solve(const topocoords::QpProblem<double>& p,
                                     const topocoords::QpSettings<double>& s) {
    ++calls;
    return inner.solve(p, s);
  }
  template <bool c = cold_only, class = std::enable_if_t<!c>>
  topocoords::QpStatus solve_into(const topocoords::QpProblem<double>& p,
                                  const topocoords::QpSettings<double>& s,
                                  topocoords::QpResult<double>& r, topocoords::QpStart start) {
    ++calls;
    return inner.solve_into(p, s, r, start);
  }
};

/// The tasks of Setup on any step type over the same scene.
template <class Step>
void configure(Step& step, const Scene<double>& scene) {
  const int a = step.add_chain(scene.a.size());
  const int b = step.add_chain(scene.b.size());
  const int g = step.add_chain(scene.g.size());
  step.add_pair_tracking(a, b);
  step.add_guard_pair(a, g);
}
template <class Step>
void load(Step& step, Scene<double>& scene, const VecX<double>& q) {
  scene.fk(q);
  step.set_chain(0, scene.points(scene.a), scene.jac(scene.a));
  step.set_chain(1, scene.points(scene.b), scene.jac(scene.b));
  step.set_chain(2, scene.points(scene.g), scene.jac(scene.g));
  step.set_target(0, target_matrix<double>(5, 5, 0.8));
}

}  // namespace

TEST_CASE("step: another solver and a kinematics callback run the same step") {
  // TopologyStep<S, Solver> calls its solver and solve(q, points_at) its callback through
  // function pointers into the solver-independent TopologyStepBase: a forwarding solver (with
  // and without solve_into), a copy of a step (its own solver, not the original's) and const /
  // mutable callbacks must give the built-in step's dq bit for bit.
  Scene<double> scene;
  const Eigen::Index nq = scene.nq();
  TopologyStep<double> reference(nq);
  TopologyStep<double, CountingSolver<false>> counting(nq);
  TopologyStep<double, CountingSolver<true>> cold_only(nq);
  configure(reference, scene);
  configure(counting, scene);
  configure(cold_only, scene);
  // The cold-only solver cannot warm start: compare against a reference that does not either.
  TopologyStep<double> reference_cold(nq);
  configure(reference_cold, scene);
  reference_cold.settings().warm_start = false;
  cold_only.settings().warm_start = false;

  std::mt19937_64 rng(5);
  Scene<double> fk_scene;  // the callback's own forward kinematics
  int callback_calls = 0;
  auto points_at = [&](const VecX<double>& q_trial,
                       std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>>& points) {
    ++callback_calls;
    fk_scene.fk(q_trial);
    points[0] = fk_scene.points(fk_scene.a);
    points[1] = fk_scene.points(fk_scene.b);
    points[2] = fk_scene.points(fk_scene.g);
  };
  const auto& const_points_at = points_at;
  for (int t = 0; t < 8; ++t) {
    CAPTURE(t);
    const VecX<double> q = random_q<double>(rng, nq, 0.5);
    for (auto* s : {&reference, &reference_cold}) load(*s, scene, q);
    load(counting, scene, q);
    load(cold_only, scene, q);
    const int before = counting.solver().calls;
    const VecX<double> d_ref = t % 2 == 0 ? reference.solve(q) : reference.solve(q, points_at);
    const VecX<double> d_cnt = t % 2 == 0 ? counting.solve(q) : counting.solve(q, const_points_at);
    CHECK(counting.solver().calls > before);
    CHECK(counting.report().status == reference.report().status);
    CHECK(counting.report().qp_iterations == reference.report().qp_iterations);
    CHECK(d_cnt == d_ref);
    const VecX<double> d_ref_cold = reference_cold.solve(q);
    const VecX<double> d_cold = cold_only.solve(q);
    CHECK(d_cold == d_ref_cold);
  }
  CHECK(callback_calls >= 8);  // four certified frames each, both steps
  CHECK(cold_only.solver().calls >= 8);

  // A copy solves with its own solver: the original's count does not move.
  TopologyStep<double, CountingSolver<false>> copy = counting;
  const int original_calls = counting.solver().calls;
  const VecX<double> q = random_q<double>(rng, nq, 0.5);
  load(copy, scene, q);
  load(reference, scene, q);
  const VecX<double> d_copy = copy.solve(q);
  CHECK(counting.solver().calls == original_calls);
  CHECK(copy.solver().calls > original_calls);
  CHECK(d_copy == reference.solve(q));
}
