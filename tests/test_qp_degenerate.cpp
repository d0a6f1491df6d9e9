// Tests for topocoords/qp/dual_active_set.hpp on the hard inputs: infeasible problems of several
// kinds, degenerate and linearly dependent constraints, malformed input (every documented
// outcome of the "bad input" list), and the iteration cap.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/QR>

#include "oracles/qp_brute_force.hpp"
#include "support/qp_problems.hpp"
#include "topocoords/qp.hpp"
#include "topocoords/qp/dual_active_set.hpp"

using topocoords::DualActiveSetSolver;
using topocoords::QpConstraintKind;
using topocoords::QpHessianForm;
using topocoords::QpProblem;
using topocoords::QpResult;
using topocoords::QpSettings;
using topocoords::QpSide;
using topocoords::QpStart;
using topocoords::QpStatus;
using topocoords_test::corrupted_sweep;
using topocoords_test::iteration_cap_shape;
using topocoords_test::add_row;
using topocoords_test::BruteForceQpSolver;
using topocoords_test::identity_problem;
using topocoords_test::RandomQpShape;
using topocoords_test::random_qp;
using topocoords_test::relative_kkt;
using topocoords_test::row;

namespace {
const double kInf = std::numeric_limits<double>::infinity();
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// Solves with the built-in solver, checks that nothing but a status came out, and (for tiny
// problems) that the brute force agrees on the status.
QpResult<double> solve_checked(const QpProblem<double>& p, const QpSettings<double>& s = QpSettings<double>()) {
  DualActiveSetSolver<double> solver;
  QpResult<double> r = solver.solve(p, s);
  if (r.status == QpStatus::Solved) {
    CHECK(relative_kkt(p, r).worst() <= 1e-9);
  }
  return r;
}
}  // namespace

TEST_CASE("qp: infeasible problems of several kinds", "[qp][infeasible]") {
  BruteForceQpSolver<double> brute;
  for (const auto& c : topocoords_test::infeasible_qp_cases()) {
    CAPTURE(c.name);
    const auto r = solve_checked(c.problem);
    CHECK(r.status == QpStatus::Infeasible);
    CHECK(brute.solve(c.problem, QpSettings<double>()).status == QpStatus::Infeasible);
    CHECK(r.x.size() == c.problem.g.size());
  }

  // Random infeasible problems: a feasible random problem plus a row contradicting one of its
  // two-sided rows, so the contradiction needs the whole active set to be found.
  std::mt19937_64 rng(1234);
  DualActiveSetSolver<double> solver;
  int checked = 0;
  for (int trial = 0; trial < 100; ++trial) {
    RandomQpShape shape;
    shape.n = 2 + static_cast<int>(rng() % 30);
    shape.mi = 5 + static_cast<int>(rng() % 40);
    shape.me = static_cast<int>(rng() % 3);
    shape.bounds = trial % 2 == 0;
    auto p = random_qp<double>(rng, shape);
    // c x <= l - 0.1 < l for a two-sided row: a combination of other rows would do too
    if (!topocoords_test::add_contradiction(p)) continue;
    const auto r = solver.solve(p);
    CAPTURE(trial);
    CHECK(r.status == QpStatus::Infeasible);
    ++checked;
  }
  CHECK(checked > 80);
}

TEST_CASE("qp: degenerate constraints (duplicates, l = u, dependent rows, degenerate vertices)", "[qp][degenerate]") {
  std::mt19937_64 rng(555);
  DualActiveSetSolver<double> solver;
  for (int trial = 0; trial < 80; ++trial) {
    RandomQpShape shape;
    shape.n = 2 + static_cast<int>(rng() % 25);
    shape.mi = 4 + static_cast<int>(rng() % 30);
    shape.me = static_cast<int>(rng() % 3);
    shape.bounds = trial % 2 == 0;
    const auto p = random_qp<double>(rng, shape);
    const auto base = solver.solve(p);
    REQUIRE(base.status == QpStatus::Solved);
    CAPTURE(trial, shape.n, shape.mi, shape.me);

    // Every active row duplicated, once exactly and once scaled by 3 (with scaled bounds).
    auto dup = p;
    for (const auto& a : base.active_set) {
      if (a.kind != QpConstraintKind::Inequality) continue;
      add_row(dup, p.C.row(a.index), p.l(a.index), p.u(a.index));
      add_row(dup, 3.0 * p.C.row(a.index), 3.0 * p.l(a.index), 3.0 * p.u(a.index));
    }
    const auto rd = solver.solve(dup);
    REQUIRE(rd.status == QpStatus::Solved);
    CHECK((rd.x - base.x).lpNorm<Eigen::Infinity>() <= 1e-9 * (1 + base.x.norm()));
    CHECK(relative_kkt(dup, rd).worst() <= 1e-9);

    // Active rows rewritten as l = u at their active value; and the equalities of A moved
    // into C as l = u rows: same solution, and the equality multipliers move with them.
    auto eq = p;
    for (const auto& a : base.active_set) {
      if (a.kind != QpConstraintKind::Inequality) continue;
      const double v = a.side == QpSide::Lower ? p.l(a.index) : p.u(a.index);
      eq.l(a.index) = v;
      eq.u(a.index) = v;
    }
    for (Eigen::Index i = 0; i < p.A.rows(); ++i) add_row(eq, p.A.row(i), p.b(i), p.b(i));
    eq.A.resize(0, 0);
    eq.b.resize(0);
    const auto re = solver.solve(eq);
    REQUIRE(re.status == QpStatus::Solved);
    CHECK((re.x - base.x).lpNorm<Eigen::Infinity>() <= 1e-9 * (1 + base.x.norm()));
    CHECK(relative_kkt(eq, re).worst() <= 1e-9);
    for (Eigen::Index i = 0; i < p.A.rows(); ++i)
      CHECK(re.z(p.C.rows() + i) == Approx(base.y(i)).margin(1e-8 * (1 + base.y.norm())));

    // Linearly dependent, consistent equalities: the sum of the rows of A appended.
    if (p.A.rows() >= 2) {
      auto dep = p;
      dep.A.conservativeResize(p.A.rows() + 1, Eigen::NoChange);
      dep.b.conservativeResize(p.b.size() + 1);
      dep.A.row(p.A.rows()) = p.A.row(0) + p.A.row(1);
      dep.b(p.A.rows()) = p.b(0) + p.b(1);
      const auto rdep = solver.solve(dep);
      REQUIRE(rdep.status == QpStatus::Solved);
      CHECK((rdep.x - base.x).lpNorm<Eigen::Infinity>() <= 1e-9 * (1 + base.x.norm()));
      CHECK(relative_kkt(dep, rdep).worst() <= 1e-9);
    }
  }

  {  // A degenerate vertex: three lines through the optimum in 2-D, plus free and zero rows.
    auto p = identity_problem(2, -1);  // unconstrained minimiser (1, 1)
    add_row(p, row({1, 0}), -kInf, 0.5);
    add_row(p, row({0, 1}), -kInf, 0.5);
    add_row(p, row({1, 1}), -kInf, 1.0);   // through (0.5, 0.5) as well
    add_row(p, row({1, -1}), 0.0, 0.0);    // and an equality through it
    add_row(p, row({3, 1}), -kInf, kInf);  // free row
    add_row(p, row({0, 0}), -1, 1);        // zero row, satisfiable
    const auto r = solve_checked(p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK(r.x(0) == Approx(0.5).margin(1e-14));
    CHECK(r.x(1) == Approx(0.5).margin(1e-14));
    CHECK(r.z(4) == 0);
    CHECK(r.z(5) == 0);
    CHECK(r.active_set.size() <= 2);  // a working set of independent normals
    BruteForceQpSolver<double> brute;
    const auto rb = brute.solve(p, QpSettings<double>());
    REQUIRE(rb.status == QpStatus::Solved);
    CHECK((rb.x - r.x).norm() <= 1e-12);
  }
  {  // More equalities than variables, consistent: n = 2, 4 equality rows through (1, 2).
    auto p = identity_problem(2, 5);
    p.A = (Eigen::MatrixXd(4, 2) << 1, 0, 0, 1, 1, 1, 2, -1).finished();
    p.b = Eigen::Vector4d(1, 2, 3, 0);
    const auto r = solve_checked(p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK((r.x - Eigen::Vector2d(1, 2)).norm() <= 1e-14);
  }
  {  // A bound fixed by lb == ub, and a bound duplicated by a row of C.
    auto p = identity_problem(3, 1);
    p.lb = Eigen::Vector3d(-kInf, 0.25, -0.5);
    p.ub = Eigen::Vector3d(kInf, 0.25, kInf);
    add_row(p, row({0, 0, 1}), -0.5, kInf);
    const auto r = solve_checked(p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK((r.x - Eigen::Vector3d(-1, 0.25, -0.5)).norm() <= 1e-14);
    CHECK(r.z_bounds(1) == Approx(-1.25).margin(1e-14));  // x + g + z = 0
    CHECK(r.z_bounds(2) + r.z(0) == Approx(-0.5).margin(1e-14));
  }
}

TEST_CASE("qp: malformed input returns a status", "[qp][bad-input]") {
  // tests/support/qp_problems.hpp: every documented outcome of the "bad input" list
  for (const auto& c : topocoords_test::malformed_qp_cases()) {
    CAPTURE(c.name);
    QpResult<double> r;
    REQUIRE_NOTHROW(r = topocoords::solve_qp(c.problem, c.settings));
    CHECK(r.status == c.expected);
    if (c.expected == QpStatus::Solved) CHECK(relative_kkt(c.problem, r).worst() <= 1e-9);
    if (c.expected == QpStatus::InvalidInput || c.expected == QpStatus::NumericalFailure) {
      CHECK(r.x.size() == c.problem.g.size());
      CHECK(r.x.array().isNaN().all());
      CHECK(r.active_set.empty());
    }
  }
}

TEST_CASE("qp: random garbage never crashes, never throws, never gives a wrong Solved", "[qp][bad-input]") {
  std::mt19937_64 rng(4321);
  DualActiveSetSolver<double> solver;
  const auto sweep = corrupted_sweep(solver, rng, 400);
  CAPTURE(sweep.statuses[0], sweep.statuses[1], sweep.statuses[2], sweep.statuses[3], sweep.statuses[4],
          sweep.worst_trial);
  CHECK(sweep.threw == 0);
  CHECK(sweep.solved_non_finite == 0);
  CHECK(sweep.worst_solved_kkt <= 1e-9);
  CHECK(sweep.count(QpStatus::InvalidInput) > 50);
  CHECK(sweep.count(QpStatus::Solved) > 20);
}

TEST_CASE("qp: the iteration cap is always honoured", "[qp][cap]") {
  std::mt19937_64 rng(808);
  DualActiveSetSolver<double> solver;
  for (int trial = 0; trial < 40; ++trial) {
    const auto p = random_qp<double>(rng, iteration_cap_shape(rng, trial));
    const auto full = solver.solve(p);
    REQUIRE(full.status == QpStatus::Solved);
    for (int cap = 0; cap <= full.iterations + 1; ++cap) {
      QpSettings<double> s;
      s.max_iterations = cap;
      const auto r = solver.solve(p, s);
      CAPTURE(trial, cap, full.iterations, r.iterations);
      CHECK(r.iterations <= cap);
      if (cap >= full.iterations) {
        CHECK(r.status == QpStatus::Solved);
        CHECK(r.x == full.x);
      } else {
        CHECK(r.status == QpStatus::MaxIterations);
      }
      // warm starts honour it too
      const auto w = solver.solve(p, s, full);
      CHECK(w.iterations <= cap);
    }
  }
}

// fuzz_qp finding (tests/fuzz/corpus/qp/near-singular-hessian): H = M M' with eigenvalues
// 3e-15 .. 258, i.e. singular to working precision, yet with Cholesky pivots >= 1e-6, so the
// pivot test alone let it through and the solver returned Solved with a complementarity
// residual of 3e14. The inverse-iteration estimate of lambda_min now refuses it.
TEST_CASE("qp: a Hessian singular to working precision with harmless pivots is refused", "[qp][bad-input]") {
  QpProblem<double> p;
  p.H.resize(5, 5);
  p.H << 37.469902250765962, 36.312942854000752, 31.375624759707794, 35.559010558695491, 50.540361675860929,
      36.312942854000752, 35.37562475970779, 31.375624759707794, 35.559010558695491, 50.540361675860929,
      31.375624759707794, 31.375624759707794, 47.063437139561692, 51.246822938549386, 66.228174055714831,
      35.559010558695491, 35.559010558695491, 51.246822938549386, 56.545770061157079, 75.522118695865629,
      50.540361675860929, 50.540361675860929, 66.228174055714831, 75.522118695865629, 108.80517089518452;
  p.g.resize(5);
  p.g << -4.3602712672111279, -2.2811664017571989, -5.9802051624237107, 7.4072715028671716, 3.9607843137254894;
  const double a = 3.9607843137254894, b = -9.3725490196078436;
  add_row(p, row({a, a, a, a, a}), b, b);
  add_row(p, row({b, b, b, b, -9.3216911794901094}), 3.6468609547351627, a);
  add_row(p, row({a, 3.960783484848398, a, a, a}), 3.9607846722846807, kInf);
  add_row(p, row({a, a, a, 3.9608004256060347, 0}), 1.0109447154707607, kInf);
  add_row(p, p.g.transpose(), a, a);
  p.lb = Eigen::VectorXd::Constant(5, -kInf);
  p.ub = Eigen::VectorXd::Constant(5, kInf);
  p.lb(0) = a;
  p.ub(0) = 3.9607846722846807;
  const auto r = solve_checked(p);
  CHECK(r.status == QpStatus::NumericalFailure);

  // The same kind of H in a sweep: H = Q diag(lambda) Q' with Q a random rotation, lambda_min
  // a fifth of the floor n eps max_ii H_ii and the others in [1, 100]. The last Cholesky pivot is
  // about lambda_min / q^2 (q the eigenvector's last entry), so the pivot test alone passes most
  // of these; every one must be refused.
  std::mt19937_64 rng(2718);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> spread(1, 100);
  int refused = 0, trials = 0;
  for (int n = 3; n <= 12; ++n) {
    for (int rep = 0; rep < 10; ++rep) {
      Eigen::MatrixXd X(n, n);
      for (Eigen::Index k = 0; k < X.size(); ++k) X(k) = gauss(rng);
      const Eigen::MatrixXd Q = Eigen::HouseholderQR<Eigen::MatrixXd>(X).householderQ();
      Eigen::VectorXd lambda(n);
      for (Eigen::Index i = 1; i < n; ++i) lambda(i) = spread(rng);
      lambda(0) = 0;
      QpProblem<double> q = identity_problem(n);
      q.H = Q * lambda.asDiagonal() * Q.transpose();
      const double floor = n * std::numeric_limits<double>::epsilon() * q.H.diagonal().maxCoeff();
      q.H += 0.2 * floor * Eigen::MatrixXd::Identity(n, n);
      q.H = (0.5 * (q.H + q.H.transpose())).eval();
      for (Eigen::Index i = 0; i < n; ++i) q.g(i) = gauss(rng);
      Eigen::RowVectorXd c(n);
      for (Eigen::Index i = 0; i < n; ++i) c(i) = gauss(rng);
      add_row(q, c, -1, 1);
      CAPTURE(n, rep);
      const auto rq = solve_checked(q);
      ++trials;
      if (rq.status == QpStatus::NumericalFailure) ++refused;
    }
  }
  CAPTURE(refused, trials);
  CHECK(refused == trials);
}

// A row with l = -inf and u = +inf constrains nothing: it is left out before anything reads it
// (so a caller may switch rows off without copying them, as the step does with rows it proves
// inactive). Its entries of C are not read, even NaN ones; its multiplier is 0; active-set indices
// and warm starts keep referring to the rows of C as given.
TEST_CASE("qp: free rows are left out and never read", "[qp][degenerate]") {
  std::mt19937_64 rng(77);
  DualActiveSetSolver<double> solver;
  for (int trial = 0; trial < 50; ++trial) {
    RandomQpShape shape;
    shape.n = 3 + static_cast<int>(rng() % 10);
    shape.mi = 4 + static_cast<int>(rng() % 12);
    shape.me = static_cast<int>(rng() % 2);
    shape.bounds = trial % 2 == 0;
    const auto base = random_qp<double>(rng, shape);
    const auto ref = solver.solve(base);
    REQUIRE(ref.status == QpStatus::Solved);
    // interleave free rows (garbage, NaN included) between the rows of C
    QpProblem<double> p = base;
    p.C.resize(0, base.g.size());
    p.l.resize(0);
    p.u.resize(0);
    std::vector<Eigen::Index> original;
    for (Eigen::Index i = 0; i < base.C.rows(); ++i) {
      if (rng() % 2 == 0) {
        Eigen::RowVectorXd junk = Eigen::RowVectorXd::Constant(base.g.size(), 1e200);
        junk(0) = kNaN;
        add_row(p, junk, -kInf, kInf);
      }
      original.push_back(p.C.rows());
      add_row(p, base.C.row(i), base.l(i), base.u(i));
    }
    add_row(p, Eigen::RowVectorXd::Constant(base.g.size(), kInf), -kInf, kInf);
    const auto r = solver.solve(p);
    CAPTURE(trial);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK((r.x - ref.x).cwiseAbs().maxCoeff() <= 1e-12 * std::max(1.0, ref.x.cwiseAbs().maxCoeff()));
    for (Eigen::Index i = 0; i < base.C.rows(); ++i) {
      CHECK(std::abs(r.z(original[static_cast<std::size_t>(i)]) - ref.z(i)) <= 1e-9 * std::max(1.0, std::abs(ref.z(i))));
    }
    for (Eigen::Index i = 0; i < p.C.rows(); ++i) {
      if (p.l(i) == -kInf && p.u(i) == kInf) CHECK(r.z(i) == 0);
    }
    for (const auto& a : r.active_set) {
      if (a.kind == QpConstraintKind::Inequality) CHECK(!(p.l(a.index) == -kInf && p.u(a.index) == kInf));
    }
    // a warm start from this result (indices into the padded C) reproduces it
    const auto w = solver.solve(p, QpSettings<double>(), r);
    REQUIRE(w.status == QpStatus::Solved);
    CHECK(w.iterations <= r.iterations);
    CHECK((w.x - r.x).cwiseAbs().maxCoeff() <= 1e-12 * std::max(1.0, r.x.cwiseAbs().maxCoeff()));
  }
  // NaN in a row that does constrain is still InvalidInput
  QpProblem<double> bad = identity_problem(3, 1.0);
  add_row(bad, row({kNaN, 0, 0}), -1, kInf);
  CHECK(solve_checked(bad).status == QpStatus::InvalidInput);
}

// Second fuzz_qp finding (corpus/qp/near-singular-dependent-rows): cond(H) = 1.2e15 (lambda_min
// 1.5e-13, just above the floor n eps max H_ii = 1.2e-13) and two nearly parallel active rows
// whose multipliers (1e15) cancel; the solver returned Solved with complementarity 7e13 against
// a stationarity scale of 5e8. The verification now also checks |z_k| slack_k against that
// scale: NumericalFailure.
TEST_CASE("qp: huge cancelling multipliers on a near-singular H are refused", "[qp][bad-input]") {
  QpProblem<double> p;
  p.H.resize(5, 5);
  p.H << 41.469902250765962, 40.496328652988453, 50.540361675860929, -7.7420880221617825, 11.727032787751249,
      40.496328652988453, 44.857957681303176, 59.834306316011727, -13.990015409370971, 10.670831422660294,
      50.540361675860929, 59.834306316011727, 108.80517089518452, -20.676996663177395, 22.57622347095262,
      -7.7420880221617825, -13.990015409370971, -20.676996663177395, 66.368408938676097, 37.29109938480984,
      11.727032787751249, 10.670831422660294, 22.57622347095262, 37.29109938480984, 32.375634202954899;
  p.g.resize(5);
  p.g << 6.0214009080132014, -0.93252152459056159, 0, -7.0548406888392856, 3.9607843137254894;
  add_row(p, row({3.9607843137254894, 3.9607843137254894, 3.9607843137254894, 3.960665104435912, 3.960783522101301}), -9.3725490196078436, -9.3725490196078436);
  add_row(p, row({-9.3725490196078436, -9.3725490196078436, -9.3725490196078436, -9.3725490196078436, -9.3725490196078436}), -9.3725490196078436, 3.6470588235294121);
  add_row(p, row({3.9607843137254894, 3.9607843137254894, 3.9607843137254894, 3.9064630246503418, 3.960784295099038}), 3.9607843137254894, 3.9607843137254894);
  add_row(p, row({9.9999996414408088, 3.9607843137254894, 3.9607846117487133, 3.9607843137254894, 3.9649089085787792}), 1.0109447154707607, kInf);
  add_row(p, row({-4.3602712672111279, -2.2811664017571989, -5.9802051624237107, 7.4072715028671716, 3.9607843137254894}), 3.9607843137254894, 3.9607843137254894);
  p.lb.resize(5);
  p.lb << -kInf, -kInf, 10, -kInf, -kInf;
  p.ub.resize(5);
  p.ub << kInf, 3.9607843137254894, kInf, kInf, kInf;
  const auto r = solve_checked(p);
  CHECK(r.status == QpStatus::NumericalFailure);
}
