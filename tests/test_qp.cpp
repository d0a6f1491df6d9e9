// Tests for topocoords/qp.hpp and topocoords/qp/dual_active_set.hpp: KKT conditions on random
// strictly convex problems, agreement with the brute-force backend (tests/oracles/) through the
// solver concept, the multiplier sign convention, warm starts, the structured Hessian, scalar
// types and determinism. Allocation-free solves and out-of-memory: test_qp_alloc.cpp.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "oracles/qp_brute_force.hpp"
#include "support/qp_problems.hpp"
#include "topocoords/qp.hpp"
#include "topocoords/qp/dual_active_set.hpp"

using topocoords::DualActiveSetSolver;
using topocoords::QpActiveConstraint;
using topocoords::QpConstraintKind;
using topocoords::QpHessianForm;
using topocoords::QpProblem;
using topocoords::QpResult;
using topocoords::QpSettings;
using topocoords::QpSide;
using topocoords::QpStart;
using topocoords::QpStatus;
using topocoords_test::BruteForceQpSolver;
using topocoords_test::RandomQpShape;
using topocoords_test::random_qp;
using topocoords_test::random_suite_shape;
using topocoords_test::relative_kkt;

namespace {

// Any solver, through the concept's helpers only.
template <class Solver, class Scalar>
QpResult<Scalar> through_concept(Solver& solver, const QpProblem<Scalar>& p) {
  static_assert(topocoords::is_qp_solver_v<Solver, Scalar>, "not a QP solver");
  return topocoords::qp_solve(solver, p, QpSettings<Scalar>(), static_cast<const QpResult<Scalar>*>(nullptr));
}

struct NotASolver {
  using Scalar = double;
  int solve(int) { return 0; }
};

struct ColdOnlySolver {  // models only the required member
  using Scalar = double;
  QpResult<double> solve(const QpProblem<double>& p, const QpSettings<double>& s) {
    ++calls;
    return inner.solve(p, s);
  }
  DualActiveSetSolver<double> inner;
  int calls = 0;
};

bool same_bits(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() &&
         (a.size() == 0 || std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0);
}

}  // namespace

TEST_CASE("qp: the concept traits recognise solvers", "[qp]") {
  STATIC_REQUIRE(topocoords::is_qp_solver_v<DualActiveSetSolver<double>, double>);
  STATIC_REQUIRE(topocoords::is_qp_solver_v<DualActiveSetSolver<float>, float>);
  STATIC_REQUIRE(topocoords::qp_solver_has_warm_start_v<DualActiveSetSolver<double>, double>);
  STATIC_REQUIRE(topocoords::qp_solver_has_solve_into_v<DualActiveSetSolver<double>, double>);
  STATIC_REQUIRE(topocoords::is_qp_solver_v<BruteForceQpSolver<double>, double>);
  STATIC_REQUIRE_FALSE(topocoords::qp_solver_has_warm_start_v<BruteForceQpSolver<double>, double>);
  STATIC_REQUIRE_FALSE(topocoords::is_qp_solver_v<NotASolver, double>);
  STATIC_REQUIRE_FALSE(topocoords::is_qp_solver_v<DualActiveSetSolver<float>, double>);
  STATIC_REQUIRE(noexcept(std::declval<DualActiveSetSolver<double>&>().solve(
      std::declval<const QpProblem<double>&>(), std::declval<const QpSettings<double>&>())));
  STATIC_REQUIRE(noexcept(topocoords::solve_qp(std::declval<const QpProblem<double>&>())));

  // The helpers fall back to the required member for a cold-only solver.
  std::mt19937_64 rng(7);
  RandomQpShape shape;
  const auto p = random_qp<double>(rng, shape);
  ColdOnlySolver cold;
  QpResult<double> r = topocoords::qp_solve(cold, p, QpSettings<double>(), static_cast<const QpResult<double>*>(nullptr));
  REQUIRE(r.status == QpStatus::Solved);
  REQUIRE(topocoords::qp_solve_into(cold, p, QpSettings<double>(), r, QpStart::Warm) == QpStatus::Solved);
  CHECK(cold.calls == 2);
  CHECK((r.x - topocoords::solve_qp(p).x).norm() <= 1e-12 * (1 + r.x.norm()));
}

TEST_CASE("qp: closed forms (diagonal H, box)", "[qp]") {
  // minimise 1/2 sum h_i x_i^2 + g_i x_i over lo <= x <= hi: x_i = clamp(-g_i / h_i), as native
  // bounds and as rows of C = I.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> U(-3, 3), Hd(0.5, 4);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Index n = 1 + static_cast<Eigen::Index>(rng() % 8);
    QpProblem<double> p;
    Eigen::VectorXd h(n);
    p.g.resize(n);
    p.lb.resize(n);
    p.ub.resize(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      h(i) = Hd(rng);
      p.g(i) = U(rng);
      p.lb(i) = -std::abs(U(rng)) / 2;
      p.ub(i) = std::abs(U(rng)) / 2;
    }
    p.H = h.asDiagonal();
    Eigen::VectorXd expect = (-p.g.array() / h.array()).max(p.lb.array()).min(p.ub.array());
    const auto r = topocoords::solve_qp(p);
    REQUIRE(r.status == QpStatus::Solved);
    CAPTURE(trial, n);
    CHECK((r.x - expect).lpNorm<Eigen::Infinity>() <= 1e-14);
    for (Eigen::Index i = 0; i < n; ++i) {
      const double free_z = -(h(i) * r.x(i) + p.g(i));  // stationarity: h x + g + z = 0
      CHECK(std::abs(r.z_bounds(i) - free_z) <= 1e-14);
    }
    QpProblem<double> rows = p;
    rows.C = Eigen::MatrixXd::Identity(n, n);
    rows.l = p.lb;
    rows.u = p.ub;
    rows.lb.resize(0);
    rows.ub.resize(0);
    const auto rr = topocoords::solve_qp(rows);
    REQUIRE(rr.status == QpStatus::Solved);
    CHECK((rr.x - expect).lpNorm<Eigen::Infinity>() <= 1e-14);
    CHECK((rr.z - r.z_bounds).lpNorm<Eigen::Infinity>() <= 1e-14);
    CHECK(rr.z_bounds.size() == 0);
  }
}

TEST_CASE("qp: multipliers follow the documented sign convention", "[qp]") {
  // 1-D: minimise 1/2 x^2 + g x.
  auto one = [](double g) {
    QpProblem<double> p;
    p.H = Eigen::MatrixXd::Identity(1, 1);
    p.g = Eigen::VectorXd::Constant(1, g);
    return p;
  };
  const double inf = std::numeric_limits<double>::infinity();
  {  // upper side active: x <= 1 with unconstrained minimiser 2; x - 2 + z = 0, z = +1 >= 0
    auto p = one(-2);
    p.C = Eigen::MatrixXd::Ones(1, 1);
    p.l = Eigen::VectorXd::Constant(1, -inf);
    p.u = Eigen::VectorXd::Ones(1);
    const auto r = topocoords::solve_qp(p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK(r.x(0) == Approx(1).margin(1e-15));
    CHECK(r.z(0) == Approx(1).margin(1e-15));
    REQUIRE(r.active_set.size() == 1);
    CHECK(r.active_set[0] == QpActiveConstraint{QpConstraintKind::Inequality, QpSide::Upper, 0});
  }
  {  // lower side active: x >= -1 with minimiser -2; x + 2 + z = 0, z = -1 <= 0
    auto p = one(2);
    p.C = Eigen::MatrixXd::Constant(1, 1, 2.0);  // 2x >= -2
    p.l = Eigen::VectorXd::Constant(1, -2);
    p.u = Eigen::VectorXd::Constant(1, 5);
    const auto r = topocoords::solve_qp(p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK(r.x(0) == Approx(-1).margin(1e-15));
    CHECK(r.z(0) == Approx(-0.5).margin(1e-15));  // x + 2 + 2 z = 0
    REQUIRE(r.active_set.size() == 1);
    CHECK(r.active_set[0].side == QpSide::Lower);
  }
  {  // bounds: the same, z_bounds
    auto p = one(2);
    p.lb = Eigen::VectorXd::Constant(1, -1);
    const auto r = topocoords::solve_qp(p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK(r.x(0) == Approx(-1).margin(1e-15));
    CHECK(r.z_bounds(0) == Approx(-1).margin(1e-15));
    CHECK(r.active_set[0] == QpActiveConstraint{QpConstraintKind::Bound, QpSide::Lower, 0});
  }
  {  // equality: 3x = 3; x + 2 + 3 y = 0, y = -1
    auto p = one(2);
    p.A = Eigen::MatrixXd::Constant(1, 1, 3.0);
    p.b = Eigen::VectorXd::Constant(1, 3);
    const auto r = topocoords::solve_qp(p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK(r.x(0) == Approx(1).margin(1e-15));
    CHECK(r.y(0) == Approx(-1).margin(1e-15));
    CHECK(r.active_set[0] == QpActiveConstraint{QpConstraintKind::Equality, QpSide::Equal, 0});
  }
}

TEST_CASE("qp: -z is the sensitivity of the optimal value to the bounds", "[qp]") {
  // f*(l + h e_i) - f*(l) = -z_i h + O(h^2) for an active row at its lower bound, and
  // f*(u + h e_i) - f*(u) = -z_i h at the upper bound: checks the sign convention as a fact
  // about the problem, independently of how the solver computes z.
  std::mt19937_64 rng(23);
  int checked = 0;
  for (int trial = 0; trial < 30; ++trial) {
    RandomQpShape shape;
    shape.n = 8;
    shape.mi = 12;
    shape.me = 2;
    shape.cond = 10;
    const auto p = random_qp<double>(rng, shape);
    const auto r = topocoords::solve_qp(p);
    REQUIRE(r.status == QpStatus::Solved);
    for (const auto& a : r.active_set) {
      if (a.kind != QpConstraintKind::Inequality) continue;
      const double h = 1e-6;
      auto q = p;
      if (a.side == QpSide::Lower) q.l(a.index) += h;
      else q.u(a.index) += h;
      const auto rq = topocoords::solve_qp(q);
      REQUIRE(rq.status == QpStatus::Solved);
      const double slope = (rq.objective - r.objective) / h;
      CAPTURE(trial, a.index, slope, r.z(a.index));
      CHECK(slope == Approx(-r.z(a.index)).margin(1e-4 * (1 + std::abs(r.z(a.index)))));
      ++checked;
    }
  }
  CHECK(checked > 30);
}

TEST_CASE("qp: random strictly convex problems satisfy the KKT conditions to 1e-9", "[qp]") {
  std::mt19937_64 rng(20260101);
  DualActiveSetSolver<double> solver;
  double worst = 0;
  int active_total = 0;
  for (int trial = 0; trial < 240; ++trial) {
    const RandomQpShape shape = random_suite_shape(rng, trial);
    const auto p = random_qp<double>(rng, shape);
    const auto r = solver.solve(p);
    CAPTURE(trial, shape.n, shape.me, shape.mi, shape.cond, shape.bounds);
    REQUIRE(r.status == QpStatus::Solved);
    const auto k = relative_kkt(p, r);
    CAPTURE(k.stationarity, k.primal, k.dual, k.complementarity, r.iterations);
    CHECK(k.worst() <= 1e-9);
    worst = std::max(worst, k.worst());
    active_total += static_cast<int>(r.active_set.size());
    CHECK(r.iterations <= 5 * (shape.n + shape.me + shape.mi + (shape.bounds ? shape.n : 0)));
    // Every active inequality holds its side, every inactive row has a zero multiplier.
    for (const auto& a : r.active_set) {
      if (a.kind != QpConstraintKind::Inequality) continue;
      const double v = p.C.row(a.index).dot(r.x);
      const double bound = a.side == QpSide::Lower ? p.l(a.index) : p.u(a.index);
      CHECK(std::abs(v - bound) <= 1e-9 * (1 + std::abs(bound) + p.C.row(a.index).norm() * r.x.norm()));
      CHECK((a.side == QpSide::Lower ? r.z(a.index) <= 0 : r.z(a.index) >= 0));
    }
    // The objective field is the objective.
    CHECK(r.objective == Approx(0.5 * r.x.dot(p.H * r.x) + p.g.dot(r.x)).epsilon(1e-12).margin(1e-12));
  }
  CHECK(active_total > 240);  // the sweep exercises active constraints, not just free minimisers
  CHECK(worst <= 1e-9);
}

TEST_CASE("qp: agrees with the brute-force backend on small problems", "[qp]") {
  std::mt19937_64 rng(99);
  DualActiveSetSolver<double> solver;
  BruteForceQpSolver<double> brute;
  int infeasible = 0, solved = 0, same_active = 0;
  for (int trial = 0; trial < 300; ++trial) {
    RandomQpShape shape;
    shape.n = 1 + static_cast<int>(rng() % 4);
    shape.mi = static_cast<int>(rng() % 6);
    shape.me = static_cast<int>(rng() % 2);
    shape.cond = std::pow(10.0, static_cast<double>(rng() % 3));
    shape.bounds = shape.n <= 2 && (trial % 2) == 0;
    auto p = random_qp<double>(rng, shape);
    if (trial % 5 == 4 && p.C.rows() > 0) {  // make some infeasible: a row contradicting row 0
      p.C.conservativeResize(p.C.rows() + 1, Eigen::NoChange);
      p.l.conservativeResize(p.l.size() + 1);
      p.u.conservativeResize(p.u.size() + 1);
      const Eigen::Index last = p.C.rows() - 1;
      p.C.row(last) = -p.C.row(0);
      const double top = std::isfinite(p.l(0)) ? p.l(0) : p.u(0) - 1;  // c x >= top is required
      p.l(last) = -top + 1;  // -c x >= -top + 1, i.e. c x <= top - 1
      p.u(last) = std::numeric_limits<double>::infinity();
      if (!std::isfinite(p.l(0))) {  // row 0 only has c x <= u: flip the contradiction
        p.l(last) = -std::numeric_limits<double>::infinity();
        p.u(last) = -(p.u(0) + 1);  // -c x <= -(u + 1), c x >= u + 1
      }
    }
    const auto r = through_concept(solver, p);
    const auto rb = through_concept(brute, p);
    CAPTURE(trial, shape.n, shape.me, shape.mi, shape.bounds, topocoords::to_string(r.status), topocoords::to_string(rb.status));
    REQUIRE(r.status == rb.status);
    if (r.status == QpStatus::Infeasible) {
      ++infeasible;
      continue;
    }
    REQUIRE(r.status == QpStatus::Solved);
    ++solved;
    CHECK((r.x - rb.x).lpNorm<Eigen::Infinity>() <= 1e-8 * (1 + rb.x.norm()));
    CHECK(r.objective == Approx(rb.objective).epsilon(1e-10).margin(1e-10));
    // Same active set (as a set) -> same multipliers.
    auto key = [](const QpActiveConstraint& a) { return static_cast<long>(a.kind) * 1000 + static_cast<long>(a.index) * 4 + static_cast<long>(a.side); };
    std::vector<long> ka, kb;
    for (const auto& a : r.active_set) ka.push_back(key(a));
    for (const auto& a : rb.active_set) kb.push_back(key(a));
    std::sort(ka.begin(), ka.end());
    std::sort(kb.begin(), kb.end());
    if (ka == kb) {
      ++same_active;
      CHECK((r.z - rb.z).lpNorm<Eigen::Infinity>() <= 1e-8 * (1 + rb.z.norm()));
      CHECK((r.y - rb.y).lpNorm<Eigen::Infinity>() <= 1e-8 * (1 + rb.y.norm()));
      CHECK((r.z_bounds - rb.z_bounds).lpNorm<Eigen::Infinity>() <= 1e-8 * (1 + rb.z_bounds.norm()));
    }
  }
  CHECK(infeasible >= 30);
  CHECK(solved >= 200);
  CHECK(same_active >= 150);
}

TEST_CASE("qp: warm start gives the same answer in fewer iterations", "[qp]") {
  std::mt19937_64 rng(4242);
  std::normal_distribution<double> gauss(0, 1);
  DualActiveSetSolver<double> solver;
  long cold_total = 0, warm_total = 0;
  for (int trial = 0; trial < 60; ++trial) {
    RandomQpShape shape;
    shape.n = 10 + static_cast<int>(rng() % 40);
    shape.mi = 20 + static_cast<int>(rng() % 60);
    shape.me = static_cast<int>(rng() % 4);
    shape.cond = 100;
    shape.bounds = trial % 2 == 0;
    const auto p = random_qp<double>(rng, shape);
    const auto first = solver.solve(p);
    REQUIRE(first.status == QpStatus::Solved);

    // The same problem again: the warm active set is already optimal, no iteration.
    const auto again = solver.solve(p, QpSettings<double>(), first);
    REQUIRE(again.status == QpStatus::Solved);
    CHECK(again.iterations == 0);
    CHECK((again.x - first.x).lpNorm<Eigen::Infinity>() <= 1e-12 * (1 + first.x.norm()));

    // The next "frame": g and the row bounds move a little.
    auto next = p;
    for (Eigen::Index i = 0; i < next.g.size(); ++i) next.g(i) += 1e-2 * gauss(rng) * (1 + std::abs(next.g(i)));
    for (Eigen::Index i = 0; i < next.l.size(); ++i) {
      const double shift = 1e-2 * gauss(rng);
      next.l(i) += shift;
      next.u(i) += shift;
    }
    const auto cold = solver.solve(next);
    const auto warm = solver.solve(next, QpSettings<double>(), first);
    CAPTURE(trial, cold.iterations, warm.iterations);
    REQUIRE(cold.status == QpStatus::Solved);
    REQUIRE(warm.status == QpStatus::Solved);
    CHECK((warm.x - cold.x).lpNorm<Eigen::Infinity>() <= 1e-9 * (1 + cold.x.norm()));
    CHECK(relative_kkt(next, warm).worst() <= 1e-9);
    CHECK(warm.iterations <= cold.iterations);
    cold_total += cold.iterations;
    warm_total += warm.iterations;

    // solve_into with QpStart::Warm reads the active set already in the result.
    QpResult<double> inout = first;
    REQUIRE(solver.solve_into(next, QpSettings<double>(), inout, QpStart::Warm) == QpStatus::Solved);
    CHECK(inout.iterations == warm.iterations);
    CHECK((inout.x - warm.x).lpNorm<Eigen::Infinity>() == 0);
  }
  CAPTURE(cold_total, warm_total);
  CHECK(warm_total * 4 < cold_total);
}

TEST_CASE("qp: a hot start (QpStart::WarmSameMatrices) gives the warm start's answer", "[qp]") {
  // Sequences of "frames" with the same H, A and C and moving g and bounds, each solved from the
  // previous answer: hot by one solver, warm by another. Dense H and diag(d) + J'J, equality
  // rows, simple bounds; frames whose seed no longer fits (a bound moved past the other side of
  // an active row) take the path without reuse.
  std::mt19937_64 rng(4343);
  std::normal_distribution<double> gauss(0, 1);
  int frames = 0, other_iterations = 0;
  for (int trial = 0; trial < 40; ++trial) {
    RandomQpShape shape;
    shape.n = 8 + static_cast<int>(rng() % 40);
    shape.mi = 10 + static_cast<int>(rng() % 60);
    shape.me = static_cast<int>(rng() % 4);
    shape.cond = 100;
    shape.bounds = trial % 2 == 0;
    auto p = random_qp<double>(rng, shape);
    if (trial % 3 == 1) {  // the same H as diag(d) + J'J
      Eigen::LLT<Eigen::MatrixXd> llt(p.H - 0.5 * Eigen::MatrixXd::Identity(shape.n, shape.n) *
                                                p.H.diagonal().minCoeff());
      if (llt.info() == Eigen::Success) {
        p.hessian_form = QpHessianForm::DiagonalPlusGram;
        p.J = llt.matrixU();
        p.d = Eigen::VectorXd::Constant(shape.n, 0.5 * p.H.diagonal().minCoeff());
        p.H.resize(0, 0);
      }
    }
    DualActiveSetSolver<double> hot_solver, warm_solver;
    QpResult<double> hot = hot_solver.solve(p), warm = warm_solver.solve(p);
    REQUIRE(hot.status == QpStatus::Solved);
    for (int f = 0; f < 5; ++f) {
      for (Eigen::Index i = 0; i < p.g.size(); ++i) p.g(i) += 2e-2 * gauss(rng) * (1 + std::abs(p.g(i)));
      for (Eigen::Index i = 0; i < p.l.size(); ++i) {
        const double shift = 1e-2 * gauss(rng);
        p.l(i) += shift;
        p.u(i) += shift;
      }
      CAPTURE(trial, f);
      REQUIRE(hot_solver.solve_into(p, QpSettings<double>(), hot, QpStart::WarmSameMatrices) == QpStatus::Solved);
      REQUIRE(warm_solver.solve_into(p, QpSettings<double>(), warm, QpStart::Warm) == QpStatus::Solved);
      CHECK((hot.x - warm.x).lpNorm<Eigen::Infinity>() <= 1e-9 * (1 + warm.x.norm()));
      CHECK(relative_kkt(p, hot).worst() <= 1e-9);
      if (hot.iterations != warm.iterations) ++other_iterations;  // the same start, to rounding
      ++frames;
    }
  }
  CHECK(frames == 200);
  CHECK(other_iterations <= 10);
}

TEST_CASE("qp: a hot start whose matrices did change is solved again, not trusted", "[qp]") {
  std::mt19937_64 rng(4444);
  int reused_wrong = 0;
  for (int trial = 0; trial < 20; ++trial) {
    RandomQpShape shape;
    shape.n = 10 + static_cast<int>(rng() % 30);
    shape.mi = 20 + static_cast<int>(rng() % 40);
    shape.bounds = trial % 2 == 0;
    const auto p = random_qp<double>(rng, shape);
    auto changed = p;  // the caller's promise is false: H is not the previous one
    changed.H *= 3.0;
    const QpResult<double> truth = DualActiveSetSolver<double>().solve(changed);
    REQUIRE(truth.status == QpStatus::Solved);
    DualActiveSetSolver<double> solver;
    QpResult<double> r = solver.solve(p);
    REQUIRE(r.status == QpStatus::Solved);
    CAPTURE(trial);
    // Checked (the default): the answer of the problem as given.
    REQUIRE(solver.solve_into(changed, QpSettings<double>(), r, QpStart::WarmSameMatrices) == QpStatus::Solved);
    CHECK((r.x - truth.x).lpNorm<Eigen::Infinity>() <= 1e-9 * (1 + truth.x.norm()));
    CHECK(relative_kkt(changed, r).worst() <= 1e-9);
    // Unchecked (verify_solution = false), as documented the promise is taken: the kept factor
    // of the old H gives another x. (This also shows that the reuse takes place.)
    QpSettings<double> unchecked;
    unchecked.verify_solution = false;
    QpResult<double> u = solver.solve(p);
    REQUIRE(u.status == QpStatus::Solved);
    solver.solve_into(changed, unchecked, u, QpStart::WarmSameMatrices);
    if (u.status != QpStatus::Solved || (u.x - truth.x).lpNorm<Eigen::Infinity>() > 1e-6 * (1 + truth.x.norm()))
      ++reused_wrong;
  }
  CHECK(reused_wrong >= 15);
}

TEST_CASE("qp: a hot start after a problem of other sizes is a warm start", "[qp]") {
  std::mt19937_64 rng(4545);
  RandomQpShape a, b;
  a.n = 12;
  a.mi = 20;
  b.n = 15;
  b.mi = 20;
  const auto pa = random_qp<double>(rng, a), pb = random_qp<double>(rng, b);
  DualActiveSetSolver<double> solver;
  REQUIRE(solver.solve(pa).status == QpStatus::Solved);
  QpResult<double> r = DualActiveSetSolver<double>().solve(pb);
  const QpResult<double> truth = r;
  REQUIRE(solver.solve_into(pb, QpSettings<double>(), r, QpStart::WarmSameMatrices) == QpStatus::Solved);
  CHECK((r.x - truth.x).lpNorm<Eigen::Infinity>() <= 1e-10 * (1 + truth.x.norm()));
  // A failed solve in between leaves nothing to reuse.
  auto bad = pb;
  bad.g(0) = std::numeric_limits<double>::quiet_NaN();
  QpResult<double> junk = truth;
  CHECK(solver.solve_into(bad, QpSettings<double>(), junk, QpStart::WarmSameMatrices) == QpStatus::InvalidInput);
  r = truth;
  REQUIRE(solver.solve_into(pb, QpSettings<double>(), r, QpStart::WarmSameMatrices) == QpStatus::Solved);
  CHECK((r.x - truth.x).lpNorm<Eigen::Infinity>() <= 1e-10 * (1 + truth.x.norm()));
}

TEST_CASE("qp: a warm start that does not fit is ignored, never trusted", "[qp]") {
  std::mt19937_64 rng(5);
  RandomQpShape shape;
  shape.n = 12;
  shape.mi = 30;
  shape.bounds = true;
  const auto p = random_qp<double>(rng, shape);
  DualActiveSetSolver<double> solver;
  const auto cold = solver.solve(p);
  REQUIRE(cold.status == QpStatus::Solved);
  QpResult<double> junk;
  junk.active_set = {{QpConstraintKind::Inequality, QpSide::Lower, 1000},
                     {QpConstraintKind::Inequality, QpSide::Lower, -3},
                     {QpConstraintKind::Bound, QpSide::Upper, 99},
                     {QpConstraintKind::Equality, QpSide::Equal, 0},
                     {QpConstraintKind::Inequality, QpSide::Equal, 2}};
  // Also every row on both sides and every bound: most are wrong, the solver must drop them.
  for (Eigen::Index i = 0; i < p.C.rows(); ++i) {
    junk.active_set.push_back({QpConstraintKind::Inequality, QpSide::Lower, i});
    junk.active_set.push_back({QpConstraintKind::Inequality, QpSide::Upper, i});
  }
  for (Eigen::Index i = 0; i < shape.n; ++i) junk.active_set.push_back({QpConstraintKind::Bound, QpSide::Upper, i});
  const auto warm = solver.solve(p, QpSettings<double>(), junk);
  REQUIRE(warm.status == QpStatus::Solved);
  CHECK((warm.x - cold.x).lpNorm<Eigen::Infinity>() <= 1e-10 * (1 + cold.x.norm()));
  CHECK(relative_kkt(p, warm).worst() <= 1e-9);
}

TEST_CASE("qp: the structured Hessian diag(d) + J'J matches the dense one", "[qp]") {
  std::mt19937_64 rng(77);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> unit(0.5, 2);
  DualActiveSetSolver<double> solver;
  for (int trial = 0; trial < 60; ++trial) {
    RandomQpShape shape;
    shape.n = 2 + static_cast<int>(rng() % 50);
    shape.mi = static_cast<int>(rng() % 60);
    shape.me = static_cast<int>(rng() % 3);
    shape.bounds = trial % 2 == 1;
    auto p = random_qp<double>(rng, shape);
    // k from 0 to 1.5 n: both the low-rank path (3k <= n) and the formed-H path.
    const Eigen::Index k = static_cast<Eigen::Index>(rng() % static_cast<std::uint64_t>(3 * shape.n / 2 + 1));
    QpProblem<double> s = p;
    s.hessian_form = QpHessianForm::DiagonalPlusGram;
    s.H.resize(0, 0);
    s.d.resize(shape.n);
    for (Eigen::Index i = 0; i < shape.n; ++i) s.d(i) = unit(rng);
    s.J.resize(k, shape.n);
    for (Eigen::Index j = 0; j < shape.n; ++j)
      for (Eigen::Index i = 0; i < k; ++i) s.J(i, j) = 0.3 * gauss(rng);
    if (k >= 2 && trial % 3 == 0) s.J.row(1) = 2.0 * s.J.row(0);  // rank-deficient J
    p.H = topocoords::dense_hessian(s);
    const auto rd = solver.solve(p);
    const auto rs = solver.solve(s);
    CAPTURE(trial, shape.n, k);
    REQUIRE(rd.status == QpStatus::Solved);
    REQUIRE(rs.status == QpStatus::Solved);
    CHECK((rs.x - rd.x).lpNorm<Eigen::Infinity>() <= 1e-10 * (1 + rd.x.norm()));
    CHECK(relative_kkt(s, rs).worst() <= 1e-9);
    CHECK(rs.objective == Approx(rd.objective).epsilon(1e-11).margin(1e-11));
  }
}

namespace {

// diag(d) + J'J with J zero on a random set of columns (the step's H: tracking rows touch only
// the tracked chains' coordinates), 3k > n so that H is factorised densely on the coupled
// columns; equality rows and bounds on both kinds of column. The same problem with H formed
// densely is the oracle (that path factorises every column).
template <class Scalar>
void check_decoupled_columns_match_dense(std::uint64_t seed, int trials, double tolerance) {
  using Index = Eigen::Index;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> unit(0.5, 2);
  DualActiveSetSolver<Scalar> solver;
  int solved = 0, infeasible = 0, decoupled_rows = 0;
  for (int trial = 0; trial < trials; ++trial) {
    RandomQpShape shape;
    shape.n = 3 + static_cast<int>(rng() % 45);
    shape.mi = static_cast<int>(rng() % 60);
    shape.me = static_cast<int>(rng() % 4);
    shape.cond = 10;
    shape.bounds = trial % 2 == 1;
    auto p = random_qp<Scalar>(rng, shape);
    const Index n = shape.n;
    const Index k =
        n / 3 + 1 + static_cast<Index>(rng() % static_cast<std::uint64_t>(n));  // 3k > n
    QpProblem<Scalar> s = p;
    s.hessian_form = QpHessianForm::DiagonalPlusGram;
    s.H.resize(0, 0);
    s.d.resize(n);
    for (Index i = 0; i < n; ++i) s.d(i) = Scalar(unit(rng));
    s.J.setZero(k, n);
    // every column coupled on some trials (the unchanged path), none on others
    const double coupled_share = trial % 7 == 0 ? 1.0 : trial % 7 == 1 ? 0.0 : unit(rng) / 2.5;
    for (Index j = 0; j < n; ++j) {
      if (std::uniform_real_distribution<double>(0, 1)(rng) >= coupled_share) continue;
      for (Index i = 0; i < k; ++i) s.J(i, j) = Scalar(0.3 * gauss(rng));
    }
    // some equality rows only on decoupled columns (their F^-1 column is a scaling)
    for (Index i = 0; i < s.A.rows(); ++i) {
      if (trial % 3 != 0) continue;
      for (Index j = 0; j < n; ++j)
        if (s.J.col(j).cwiseAbs().maxCoeff() != Scalar(0)) s.A(i, j) = 0;
      ++decoupled_rows;
    }
    if (trial % 5 == 0 && s.C.rows() > 0) {  // a contradiction: infeasible in both
      s.C.row(0) = s.C.row(0).cwiseAbs() + Eigen::Matrix<Scalar, 1, Eigen::Dynamic>::Ones(n);
      s.l(0) = Scalar(1e6);
      s.u(0) = std::numeric_limits<Scalar>::infinity();
      if (s.has_bounds()) {
        s.lb.setConstant(-1);
        s.ub.setConstant(1);
      } else {
        s.lb.setConstant(n, -1);
        s.ub.setConstant(n, 1);
      }
    }
    QpProblem<Scalar> dense = s;
    dense.hessian_form = QpHessianForm::Dense;
    dense.H = topocoords::dense_hessian(s);
    const auto rd = solver.solve(dense);
    const auto rs = solver.solve(s);
    CAPTURE(trial, n, k, coupled_share, topocoords::to_string(rd.status),
            topocoords::to_string(rs.status));
    REQUIRE(rs.status == rd.status);
    if (rd.status == QpStatus::Infeasible) {
      ++infeasible;
      continue;
    }
    REQUIRE(rd.status == QpStatus::Solved);
    ++solved;
    const double scale = 1 + static_cast<double>(rd.x.norm());
    CHECK(static_cast<double>((rs.x - rd.x).template lpNorm<Eigen::Infinity>()) <=
          tolerance * scale);
    CHECK(static_cast<double>(relative_kkt(s, rs).worst()) <= tolerance);
    // warm-started from the dense answer: the same solution
    QpResult<Scalar> warm = rd;
    solver.solve_into(s, QpSettings<Scalar>(), warm, QpStart::Warm);
    REQUIRE(warm.status == QpStatus::Solved);
    CHECK(static_cast<double>((warm.x - rd.x).template lpNorm<Eigen::Infinity>()) <=
          tolerance * scale);
  }
  CHECK(solved > trials / 2);
  CHECK(infeasible > 0);
  CHECK(decoupled_rows > 0);
}

}  // namespace

TEST_CASE("qp: diag(d) + J'J with columns where J is zero matches the dense H", "[qp]") {
  SECTION("double") { check_decoupled_columns_match_dense<double>(91, 120, 1e-9); }
  SECTION("float") { check_decoupled_columns_match_dense<float>(92, 60, 2e-3); }
  SECTION("long double") { check_decoupled_columns_match_dense<long double>(93, 40, 1e-12); }
}

TEST_CASE("qp: a near-singular diag(d) on decoupled columns is refused like the dense H", "[qp]") {
  // H = diag(d) + J'J with J zero on column 0 and d_0 at the singularity floor: the same status
  // as the dense form (both NumericalFailure), and just above it both Solved.
  for (const double d0 : {1e-18, 1e-3}) {
    QpProblem<double> s;
    const Eigen::Index n = 6;
    s.hessian_form = QpHessianForm::DiagonalPlusGram;
    s.g = Eigen::VectorXd::LinSpaced(n, -1, 1);
    s.d = Eigen::VectorXd::Ones(n);
    s.d(0) = d0;
    s.J = Eigen::MatrixXd::Zero(3, n);
    s.J.rightCols(n - 1) = Eigen::MatrixXd::Ones(3, n - 1) + Eigen::MatrixXd::Identity(3, n - 1);
    QpProblem<double> dense = s;
    dense.hessian_form = QpHessianForm::Dense;
    dense.H = topocoords::dense_hessian(s);
    const auto rs = topocoords::solve_qp(s);
    const auto rd = topocoords::solve_qp(dense);
    CAPTURE(d0);
    CHECK(rs.status == rd.status);
    CHECK(rs.status == (d0 < 1e-10 ? QpStatus::NumericalFailure : QpStatus::Solved));
    if (rs.status == QpStatus::Solved)
      CHECK((rs.x - rd.x).lpNorm<Eigen::Infinity>() <= 1e-9 * (1 + rd.x.norm()));
  }
}

TEST_CASE("qp: float and long double", "[qp]") {
  std::mt19937_64 rng(31);
  DualActiveSetSolver<float> solver_f;
  DualActiveSetSolver<long double> solver_l;
  double worst_f = 0, worst_l = 0;
  for (int trial = 0; trial < 60; ++trial) {
    RandomQpShape shape;
    shape.n = 1 + static_cast<int>(rng() % 30);
    shape.mi = static_cast<int>(rng() % 40);
    shape.me = static_cast<int>(rng() % 3);
    shape.cond = 10;
    shape.bounds = trial % 2 == 0;
    std::mt19937_64 copy = rng;
    const auto pf = random_qp<float>(rng, shape);
    const auto pl = random_qp<long double>(copy, shape);
    const auto rf = solver_f.solve(pf);
    const auto rl = solver_l.solve(pl);
    CAPTURE(trial, shape.n, shape.mi, shape.me, topocoords::to_string(rf.status));
    REQUIRE(rf.status == QpStatus::Solved);
    REQUIRE(rl.status == QpStatus::Solved);
    const double kf = relative_kkt(pf, rf).worst();
    const double kl = relative_kkt(pl, rl).worst();
    // tolerances: a few hundred units of roundoff times cond(H)
    CHECK(kf <= 1e3 * std::numeric_limits<float>::epsilon());
    CHECK(kl <= 1e3 * std::numeric_limits<long double>::epsilon());
    worst_f = std::max(worst_f, kf);
    worst_l = std::max(worst_l, kl);
  }
  CAPTURE(worst_f, worst_l);
  CHECK(worst_l < worst_f);
}

TEST_CASE("qp: the same input gives bitwise the same output", "[qp]") {
  std::mt19937_64 rng(2024);
  RandomQpShape shape;
  shape.n = 40;
  shape.mi = 80;
  shape.me = 3;
  shape.cond = 1e3;
  shape.bounds = true;
  const auto p = random_qp<double>(rng, shape);
  RandomQpShape other = shape;
  other.n = 25;
  const auto distraction = random_qp<double>(rng, other);

  const auto a = topocoords::solve_qp(p);
  DualActiveSetSolver<double> reused;
  (void)reused.solve(distraction);
  const auto b = reused.solve(p);
  (void)reused.solve(distraction);
  QpResult<double> c = reused.solve(distraction);
  reused.solve_into(p, QpSettings<double>(), c, QpStart::Cold);
  const QpResult<double>* again[] = {&b, &c};
  for (const QpResult<double>* r : again) {
    REQUIRE(r->status == a.status);
    CHECK(r->iterations == a.iterations);
    CHECK(same_bits(r->x, a.x));
    CHECK(same_bits(r->y, a.y));
    CHECK(same_bits(r->z, a.z));
    CHECK(same_bits(r->z_bounds, a.z_bounds));
    CHECK(r->active_set == a.active_set);
  }
}

TEST_CASE("qp: data beyond sqrt(max()) is InvalidInput, not a wrong Solved", "[qp][bad-input]") {
  // Found by fuzz_qp: with a row 1e300 * x = 0 next to -0.5 x = 0.26 the squares in the
  // dependency test overflowed and the contradiction was accepted as Solved.
  for (const double big : {1e10, 1e150, 1e200, 1e300}) {
    topocoords::QpProblem<double> p;
    p.H = Eigen::MatrixXd::Constant(1, 1, 8.34234);
    p.g = Eigen::VectorXd::Constant(1, 8.45669);
    p.A.resize(2, 1);
    p.A << -0.501028, big;
    p.b.resize(2);
    p.b << 0.263794, 0.0;
    p.lb = Eigen::VectorXd::Constant(1, -9.98271);
    const auto r = topocoords::solve_qp(p);
    CAPTURE(big, topocoords::to_string(r.status));
    if (big <= 1.3e154) {
      CHECK(r.status == topocoords::QpStatus::Infeasible);
    } else {
      CHECK(r.status == topocoords::QpStatus::InvalidInput);
    }
  }
  topocoords::QpProblem<double> q;
  q.H = Eigen::MatrixXd::Constant(1, 1, 1e200);
  q.g = Eigen::VectorXd::Constant(1, 1.0);
  CHECK(topocoords::solve_qp(q).status == topocoords::QpStatus::InvalidInput);
}
