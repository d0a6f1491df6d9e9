// Tests for topocoords/qp/ipopt.hpp (IpoptQpSolver), built only when Ipopt is found: the QP
// suite of test_qp.cpp / test_qp_degenerate.cpp (tests/support/qp_problems.hpp) solved by the
// adapter and by the built-in DualActiveSetSolver — same x, same statuses, KKT multipliers in
// qp.hpp's signs — both Hessian forms, free rows, malformed input, the iteration cap, silence on
// stdout, float, and 50 frames of a real TopologyStep driven by Ipopt against the built-in step.
#include <catch2/catch.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include "support/qp_problems.hpp"
#include "support/test_counts.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/desired.hpp"
#include "topocoords/qp.hpp"
#include "topocoords/qp/dual_active_set.hpp"
#include "topocoords/qp/ipopt.hpp"
#include "topocoords/step.hpp"

using topocoords::DualActiveSetSolver;
using topocoords::IpoptGramForm;
using topocoords::IpoptQpOptions;
using topocoords::IpoptQpSolver;
using topocoords::QpActiveConstraint;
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
using topocoords_test::identity_problem;
using topocoords_test::RandomQpShape;
using topocoords_test::random_qp;
using topocoords_test::random_suite_shape;
using topocoords_test::relative_kkt;
using topocoords_test::row;

namespace {

/// Trials of a random sweep: `full`, or full / TOPOCOORDS_TEST_IPOPT_SWEEP_DIVISOR (>= 1) when
/// that is set (CI's sanitizer build, where these sweeps dominate the test time: the adapter's
/// code runs instrumented, Ipopt's own does not; the Release build runs them in full), but at
/// least 4 (or full): a sweep's coverage checks (the lifted Gram form chosen at least once, ...)
/// need a few trials. The first trials are the full sweep's: same seeds, same problems.
int sweep_trials(int full) {
  const int divisor = topocoords_test::env_count("TOPOCOORDS_TEST_IPOPT_SWEEP_DIVISOR", 1, 1, 1 << 20);
  return std::max(std::min(full, 4), full / divisor);
}

const double kInf = std::numeric_limits<double>::infinity();
const double kNaN = std::numeric_limits<double>::quiet_NaN();

double rel_dx(const Eigen::VectorXd& x, const Eigen::VectorXd& ref) {
  return (x - ref).lpNorm<Eigen::Infinity>() / std::max(1.0, ref.lpNorm<Eigen::Infinity>());
}

// Active sets compared as sets of (kind, side, index).
std::vector<long> keys(const std::vector<QpActiveConstraint>& set) {
  std::vector<long> k;
  for (const auto& a : set)
    k.push_back(static_cast<long>(a.kind) * 100000 + static_cast<long>(a.index) * 4 + static_cast<long>(a.side));
  std::sort(k.begin(), k.end());
  return k;
}

// Running totals of the cross-check against the built-in solver, printed at the end of a case.
struct Agreement {
  int problems = 0, same_status = 0, solved = 0, same_active = 0;
  double max_dx = 0, max_kkt = 0, max_dmult = 0;

  // Solves p with both, checks and records. Returns the adapter's result.
  QpResult<double> check(IpoptQpSolver<double>& ipopt, const QpProblem<double>& p,
                         const QpSettings<double>& s = QpSettings<double>()) {
    DualActiveSetSolver<double> builtin;
    const QpResult<double> rb = builtin.solve(p, s);
    const QpResult<double> ri = ipopt.solve(p, s);
    ++problems;
    CAPTURE(topocoords::to_string(rb.status), topocoords::to_string(ri.status),
            ipopt.info().ipopt_status, ipopt.info().ipopt_iterations, ipopt.info().polished);
    CHECK(ri.status == rb.status);
    if (ri.status == rb.status) ++same_status;
    CHECK(ri.x.size() == p.g.size());
    if (ri.status != QpStatus::Solved || rb.status != QpStatus::Solved) return ri;
    ++solved;
    const double dx = rel_dx(ri.x, rb.x);
    const double kkt = relative_kkt(p, ri).worst();
    CHECK(dx <= 1e-6);
    CHECK(kkt <= 1e-9);
    CHECK(ri.y.size() == p.A.rows());
    CHECK(ri.z.size() == p.C.rows());
    CHECK(ri.z_bounds.size() == (p.has_bounds() ? p.g.size() : 0));
    CHECK(ri.objective == Approx(rb.objective).epsilon(1e-9).margin(1e-9));
    max_dx = std::max(max_dx, dx);
    max_kkt = std::max(max_kkt, kkt);
    // every listed constraint holds its side with a multiplier of the right sign
    for (const auto& a : ri.active_set) {
      if (a.kind == QpConstraintKind::Inequality) {
        const double v = p.C.row(a.index).dot(ri.x);
        const double bound = a.side == QpSide::Upper ? p.u(a.index) : p.l(a.index);
        CHECK(std::abs(v - bound) <= 1e-9 * (1 + std::abs(bound) + p.C.row(a.index).norm() * ri.x.norm()));
        if (a.side == QpSide::Lower) CHECK(ri.z(a.index) <= 0);
        if (a.side == QpSide::Upper) CHECK(ri.z(a.index) >= 0);
      } else if (a.kind == QpConstraintKind::Bound) {
        if (a.side == QpSide::Lower) CHECK(ri.z_bounds(a.index) <= 0);
        if (a.side == QpSide::Upper) CHECK(ri.z_bounds(a.index) >= 0);
      }
    }
    CHECK(ri.active_set.size() <= static_cast<std::size_t>(p.g.size()));
    if (keys(ri.active_set) == keys(rb.active_set)) {  // same working set: same multipliers
      ++same_active;
      double dm = 0;
      if (p.A.rows() > 0) dm = std::max(dm, (ri.y - rb.y).lpNorm<Eigen::Infinity>());
      if (p.C.rows() > 0) dm = std::max(dm, (ri.z - rb.z).lpNorm<Eigen::Infinity>());
      if (p.has_bounds()) dm = std::max(dm, (ri.z_bounds - rb.z_bounds).lpNorm<Eigen::Infinity>());
      const double scale = std::max({1.0, rb.y.size() ? rb.y.lpNorm<Eigen::Infinity>() : 0.0,
                                     rb.z.size() ? rb.z.lpNorm<Eigen::Infinity>() : 0.0,
                                     rb.z_bounds.size() ? rb.z_bounds.lpNorm<Eigen::Infinity>() : 0.0});
      CHECK(dm <= 1e-6 * scale);
      max_dmult = std::max(max_dmult, dm / scale);
    }
    return ri;
  }

  void print(const char* what) const {
    std::fprintf(stderr,
                 "[ipopt] %s: %d problems, same status %d, both Solved %d, same active set %d, "
                 "max rel |x - x_builtin| %.2e, max rel KKT %.2e, max rel |mult - mult_builtin| %.2e\n",
                 what, problems, same_status, solved, same_active, max_dx, max_kkt, max_dmult);
  }
};

// Everything written to stdout (file descriptor 1) while f runs.
template <class F>
std::string capture_stdout(F&& f) {
  std::fflush(stdout);
  char name[] = "/tmp/test_qp_ipopt_stdout_XXXXXX";
  const int fd = mkstemp(name);
  REQUIRE(fd >= 0);
  const int saved = dup(1);
  dup2(fd, 1);
  f();
  std::fflush(stdout);
  dup2(saved, 1);
  close(saved);
  std::string text;
  if (FILE* in = std::fopen(name, "r")) {
    char buf[256];
    std::size_t got = 0;
    while ((got = std::fread(buf, 1, sizeof buf, in)) > 0) text.append(buf, got);
    std::fclose(in);
  }
  close(fd);
  std::remove(name);
  return text;
}

}  // namespace

TEST_CASE("qp_ipopt: models the solver concept", "[qp][ipopt]") {
  STATIC_REQUIRE(topocoords::is_qp_solver_v<IpoptQpSolver<double>, double>);
  STATIC_REQUIRE(topocoords::is_qp_solver_v<IpoptQpSolver<float>, float>);
  STATIC_REQUIRE(topocoords::qp_solver_has_solve_into_v<IpoptQpSolver<double>, double>);
  STATIC_REQUIRE_FALSE(topocoords::qp_solver_has_warm_start_v<IpoptQpSolver<double>, double>);
  STATIC_REQUIRE_FALSE(topocoords::is_qp_solver_v<IpoptQpSolver<double>, float>);
  STATIC_REQUIRE(noexcept(std::declval<IpoptQpSolver<double>&>().solve(
      std::declval<const QpProblem<double>&>(), std::declval<const QpSettings<double>&>())));
  // through the concept's helpers; copies have their own Ipopt application
  std::mt19937_64 rng(7);
  const auto p = random_qp<double>(rng, RandomQpShape());
  IpoptQpSolver<double> a;
  QpResult<double> r = topocoords::qp_solve(a, p, QpSettings<double>(), static_cast<const QpResult<double>*>(nullptr));
  REQUIRE(r.status == QpStatus::Solved);
  IpoptQpSolver<double> b = a;
  REQUIRE(topocoords::qp_solve_into(b, p, QpSettings<double>(), r, QpStart::Warm) == QpStatus::Solved);
  IpoptQpSolver<double> c(std::move(b));
  const auto rc = c.solve(p);
  REQUIRE(rc.status == QpStatus::Solved);
  CHECK(rel_dx(rc.x, topocoords::solve_qp(p).x) <= 1e-9);
  CHECK(rel_dx(r.x, rc.x) <= 1e-12);
}

TEST_CASE("qp_ipopt: multipliers follow the documented sign convention", "[qp][ipopt]") {
  IpoptQpSolver<double> solver;
  auto one = [](double g) {
    QpProblem<double> p;
    p.H = Eigen::MatrixXd::Identity(1, 1);
    p.g = Eigen::VectorXd::Constant(1, g);
    return p;
  };
  {  // upper side active: x <= 1, minimiser 2: x - 2 + z = 0, z = +1
    auto p = one(-2);
    p.C = Eigen::MatrixXd::Ones(1, 1);
    p.l = Eigen::VectorXd::Constant(1, -kInf);
    p.u = Eigen::VectorXd::Ones(1);
    const auto r = solver.solve(p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK(r.x(0) == Approx(1).margin(1e-14));
    CHECK(r.z(0) == Approx(1).margin(1e-14));
    REQUIRE(r.active_set.size() == 1);
    CHECK(r.active_set[0] == QpActiveConstraint{QpConstraintKind::Inequality, QpSide::Upper, 0});
  }
  {  // lower side active: 2x >= -2, minimiser -2: x + 2 + 2 z = 0, z = -0.5
    auto p = one(2);
    p.C = Eigen::MatrixXd::Constant(1, 1, 2.0);
    p.l = Eigen::VectorXd::Constant(1, -2);
    p.u = Eigen::VectorXd::Constant(1, 5);
    const auto r = solver.solve(p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK(r.x(0) == Approx(-1).margin(1e-14));
    CHECK(r.z(0) == Approx(-0.5).margin(1e-14));
    REQUIRE(r.active_set.size() == 1);
    CHECK(r.active_set[0].side == QpSide::Lower);
  }
  {  // bounds: z_bounds = z_U - z_L
    auto p = one(2);
    p.lb = Eigen::VectorXd::Constant(1, -1);
    const auto r = solver.solve(p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK(r.x(0) == Approx(-1).margin(1e-14));
    CHECK(r.z_bounds(0) == Approx(-1).margin(1e-14));
    REQUIRE(r.active_set.size() == 1);
    CHECK(r.active_set[0] == QpActiveConstraint{QpConstraintKind::Bound, QpSide::Lower, 0});
    auto q = one(-2);
    q.ub = Eigen::VectorXd::Constant(1, 1);
    const auto rq = solver.solve(q);
    REQUIRE(rq.status == QpStatus::Solved);
    CHECK(rq.z_bounds(0) == Approx(1).margin(1e-14));
  }
  {  // equality: 3x = 3; x + 2 + 3y = 0, y = -1
    auto p = one(2);
    p.A = Eigen::MatrixXd::Constant(1, 1, 3.0);
    p.b = Eigen::VectorXd::Constant(1, 3);
    const auto r = solver.solve(p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK(r.x(0) == Approx(1).margin(1e-14));
    CHECK(r.y(0) == Approx(-1).margin(1e-14));
    CHECK(r.active_set[0] == QpActiveConstraint{QpConstraintKind::Equality, QpSide::Equal, 0});
  }
}

TEST_CASE("qp_ipopt: random problems agree with the built-in solver", "[qp][ipopt]") {
  // test_qp.cpp's KKT sweep (same seed, same shapes): n <= 60, m <= 100, cond(H) <= 1e4
  std::mt19937_64 rng(20260101);
  IpoptQpSolver<double> solver;
  Agreement agree;
  const int trials = sweep_trials(240);
  for (int trial = 0; trial < trials; ++trial) {
    const RandomQpShape shape = random_suite_shape(rng, trial);
    const auto p = random_qp<double>(rng, shape);
    CAPTURE(trial, shape.n, shape.me, shape.mi, shape.cond, shape.bounds);
    agree.check(solver, p);
    CHECK(solver.info().polished);
  }
  agree.print("random problems");
  CHECK(agree.same_status == agree.problems);
  CHECK(agree.same_active >= agree.solved * 9 / 10);
}

TEST_CASE("qp_ipopt: both Hessian forms, dense and lifted", "[qp][ipopt]") {
  // test_qp.cpp's structured sweep: H = diag(d) + J'J with k from 0 to 1.5 n (rank-deficient J
  // every third trial), solved with H formed densely, with w = J x lifted, and with Auto.
  std::mt19937_64 rng(77);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> unit(0.5, 2);
  IpoptQpSolver<double> dense(IpoptQpOptions{true, IpoptGramForm::Dense, {}, {}, {}});
  IpoptQpSolver<double> lifted(IpoptQpOptions{true, IpoptGramForm::Lifted, {}, {}, {}});
  IpoptQpSolver<double> automatic;
  Agreement ad, al, aa;
  int lifted_auto = 0;
  const int trials = sweep_trials(60);
  for (int trial = 0; trial < trials; ++trial) {
    RandomQpShape shape;
    shape.n = 2 + static_cast<int>(rng() % 50);
    shape.mi = static_cast<int>(rng() % 60);
    shape.me = static_cast<int>(rng() % 3);
    shape.bounds = trial % 2 == 1;
    auto s = random_qp<double>(rng, shape);
    const Eigen::Index k = static_cast<Eigen::Index>(rng() % static_cast<std::uint64_t>(3 * shape.n / 2 + 1));
    s.hessian_form = QpHessianForm::DiagonalPlusGram;
    s.H.resize(0, 0);
    s.d.resize(shape.n);
    for (Eigen::Index i = 0; i < shape.n; ++i) s.d(i) = unit(rng);
    s.J.resize(k, shape.n);
    for (Eigen::Index j = 0; j < shape.n; ++j)
      for (Eigen::Index i = 0; i < k; ++i) s.J(i, j) = 0.3 * gauss(rng);
    if (k >= 2 && trial % 3 == 0) s.J.row(1) = 2.0 * s.J.row(0);
    CAPTURE(trial, shape.n, k);
    ad.check(dense, s);
    CHECK_FALSE(dense.info().lifted);
    al.check(lifted, s);
    CHECK(lifted.info().lifted == (k > 0));
    aa.check(automatic, s);
    CHECK(automatic.info().lifted == (k > 0 && 4 * k <= shape.n));
    lifted_auto += automatic.info().lifted ? 1 : 0;
    // and the same problem given densely
    auto d = s;
    d.hessian_form = QpHessianForm::Dense;
    d.H = topocoords::dense_hessian(s);
    ad.check(automatic, d);
  }
  ad.print("Gram form passed densely (and the dense twins)");
  al.print("Gram form lifted (w = J x)");
  aa.print("Gram form, Auto");
  CHECK(lifted_auto > 5 * trials / 60);
  CHECK(ad.same_status == ad.problems);
  CHECK(al.same_status == al.problems);
  CHECK(aa.same_status == aa.problems);
}

TEST_CASE("qp_ipopt: infeasible problems are Infeasible", "[qp][ipopt][infeasible]") {
  IpoptQpSolver<double> solver;
  Agreement agree;
  for (const auto& c : topocoords_test::infeasible_qp_cases()) {
    CAPTURE(c.name);
    const auto r = agree.check(solver, c.problem, c.settings);
    CHECK(r.status == QpStatus::Infeasible);
  }
  // test_qp_degenerate.cpp's random infeasible problems: a row contradicting a two-sided row
  std::mt19937_64 rng(1234);
  int checked = 0;
  const int trials = sweep_trials(100);
  for (int trial = 0; trial < trials; ++trial) {
    RandomQpShape shape;
    shape.n = 2 + static_cast<int>(rng() % 30);
    shape.mi = 5 + static_cast<int>(rng() % 40);
    shape.me = static_cast<int>(rng() % 3);
    shape.bounds = trial % 2 == 0;
    auto p = random_qp<double>(rng, shape);
    if (!topocoords_test::add_contradiction(p)) continue;
    CAPTURE(trial);
    const auto r = agree.check(solver, p);
    CHECK(r.status == QpStatus::Infeasible);
    ++checked;
  }
  agree.print("infeasible problems");
  CHECK(checked > 80 * trials / 100);
  CHECK(agree.same_status == agree.problems);
}

TEST_CASE("qp_ipopt: degenerate constraints", "[qp][ipopt][degenerate]") {
  // test_qp_degenerate.cpp's variations of a random problem: active rows duplicated and scaled,
  // written as l = u, equalities of A moved into C, a dependent consistent equality
  std::mt19937_64 rng(555);
  IpoptQpSolver<double> solver;
  DualActiveSetSolver<double> builtin;
  Agreement agree;
  const int trials = sweep_trials(80);
  for (int trial = 0; trial < trials; ++trial) {
    RandomQpShape shape;
    shape.n = 2 + static_cast<int>(rng() % 25);
    shape.mi = 4 + static_cast<int>(rng() % 30);
    shape.me = static_cast<int>(rng() % 3);
    shape.bounds = trial % 2 == 0;
    const auto p = random_qp<double>(rng, shape);
    const auto base = builtin.solve(p);
    REQUIRE(base.status == QpStatus::Solved);
    CAPTURE(trial, shape.n, shape.mi, shape.me);
    agree.check(solver, p);
    auto dup = p;
    for (const auto& a : base.active_set) {
      if (a.kind != QpConstraintKind::Inequality) continue;
      add_row(dup, p.C.row(a.index), p.l(a.index), p.u(a.index));
      add_row(dup, 3.0 * p.C.row(a.index), 3.0 * p.l(a.index), 3.0 * p.u(a.index));
    }
    agree.check(solver, dup);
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
    agree.check(solver, eq);
    if (p.A.rows() >= 2) {
      auto dep = p;
      dep.A.conservativeResize(p.A.rows() + 1, Eigen::NoChange);
      dep.b.conservativeResize(p.b.size() + 1);
      dep.A.row(p.A.rows()) = p.A.row(0) + p.A.row(1);
      dep.b(p.A.rows()) = p.b(0) + p.b(1);
      const auto r = agree.check(solver, dep);
      CHECK(r.y(p.A.rows()) == 0);  // left out: multiplier 0
    }
  }
  {  // a degenerate vertex: three lines and an equality through the optimum, free and zero rows
    auto p = identity_problem(2, -1);
    add_row(p, row({1, 0}), -kInf, 0.5);
    add_row(p, row({0, 1}), -kInf, 0.5);
    add_row(p, row({1, 1}), -kInf, 1.0);
    add_row(p, row({1, -1}), 0.0, 0.0);
    add_row(p, row({3, 1}), -kInf, kInf);
    add_row(p, row({0, 0}), -1, 1);
    const auto r = agree.check(solver, p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK((r.x - Eigen::Vector2d(0.5, 0.5)).norm() <= 1e-14);
    CHECK(r.z(4) == 0);
    CHECK(r.z(5) == 0);
    CHECK(r.active_set.size() <= 2);
  }
  {  // more equalities than variables, consistent (Ipopt alone refuses: too few degrees of freedom)
    auto p = identity_problem(2, 5);
    p.A = (Eigen::MatrixXd(4, 2) << 1, 0, 0, 1, 1, 1, 2, -1).finished();
    p.b = Eigen::Vector4d(1, 2, 3, 0);
    const auto r = agree.check(solver, p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK((r.x - Eigen::Vector2d(1, 2)).norm() <= 1e-14);
  }
  {  // a fixed bound (lb == ub, which Ipopt turns into a parameter) and a bound duplicated by a row
    auto p = identity_problem(3, 1);
    p.lb = Eigen::Vector3d(-kInf, 0.25, -0.5);
    p.ub = Eigen::Vector3d(kInf, 0.25, kInf);
    add_row(p, row({0, 0, 1}), -0.5, kInf);
    const auto r = agree.check(solver, p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK((r.x - Eigen::Vector3d(-1, 0.25, -0.5)).norm() <= 1e-14);
    CHECK(r.z_bounds(1) == Approx(-1.25).margin(1e-12));
    CHECK(r.z_bounds(2) + r.z(0) == Approx(-0.5).margin(1e-12));
  }
  {  // every variable fixed
    auto p = identity_problem(3, 1);
    p.lb = Eigen::Vector3d(1, 2, 3);
    p.ub = p.lb;
    const auto r = agree.check(solver, p);
    REQUIRE(r.status == QpStatus::Solved);
    CHECK((r.x - p.lb).norm() == 0);
  }
  agree.print("degenerate problems");
  CHECK(agree.same_status == agree.problems);
}

TEST_CASE("qp_ipopt: free rows are left out", "[qp][ipopt][degenerate]") {
  std::mt19937_64 rng(77);
  IpoptQpSolver<double> solver;
  Agreement agree;
  for (int trial = 0; trial < 50; ++trial) {
    RandomQpShape shape;
    shape.n = 3 + static_cast<int>(rng() % 10);
    shape.mi = 4 + static_cast<int>(rng() % 12);
    shape.me = static_cast<int>(rng() % 2);
    shape.bounds = trial % 2 == 0;
    const auto base = random_qp<double>(rng, shape);
    QpProblem<double> p = base;
    p.C.resize(0, base.g.size());
    p.l.resize(0);
    p.u.resize(0);
    for (Eigen::Index i = 0; i < base.C.rows(); ++i) {
      if (rng() % 2 == 0) {
        Eigen::RowVectorXd junk = Eigen::RowVectorXd::Constant(base.g.size(), 1e200);
        junk(0) = kNaN;
        add_row(p, junk, -kInf, kInf);
      }
      add_row(p, base.C.row(i), base.l(i), base.u(i));
    }
    CAPTURE(trial);
    const auto r = agree.check(solver, p);
    REQUIRE(r.status == QpStatus::Solved);
    for (Eigen::Index i = 0; i < p.C.rows(); ++i)
      if (p.l(i) == -kInf && p.u(i) == kInf) CHECK(r.z(i) == 0);
    for (const auto& a : r.active_set)
      if (a.kind == QpConstraintKind::Inequality) CHECK(!(p.l(a.index) == -kInf && p.u(a.index) == kInf));
  }
  agree.print("free rows");
  CHECK(agree.same_status == agree.problems);
}

TEST_CASE("qp_ipopt: malformed input gives the built-in solver's status", "[qp][ipopt][bad-input]") {
  IpoptQpSolver<double> solver;
  int same = 0, total = 0;
  for (const auto& c : topocoords_test::malformed_qp_cases()) {
    CAPTURE(c.name);
    QpResult<double> r;
    REQUIRE_NOTHROW(r = solver.solve(c.problem, c.settings));
    CHECK(r.status == c.expected);
    CHECK(r.x.size() == c.problem.g.size());
    if (c.expected == QpStatus::Solved) CHECK(relative_kkt(c.problem, r).worst() <= 1e-9);
    if (c.expected == QpStatus::InvalidInput || c.expected == QpStatus::NumericalFailure) {
      CHECK(r.x.array().isNaN().all());
      CHECK(r.active_set.empty());
    }
    ++total;
    same += r.status == c.expected ? 1 : 0;
  }
  std::fprintf(stderr, "[ipopt] malformed input: %d cases, documented status %d\n", total, same);
  // An option Ipopt refuses is InvalidInput, and the solver stays usable.
  IpoptQpOptions bad;
  bad.string_options = {{"no_such_option", "yes"}};
  IpoptQpSolver<double> refused(bad);
  CHECK(refused.solve(identity_problem(2, 1)).status == QpStatus::InvalidInput);
  refused.options().string_options.clear();
  CHECK(refused.solve(identity_problem(2, 1)).status == QpStatus::Solved);
}

TEST_CASE("qp_ipopt: random garbage never throws, never gives a wrong Solved", "[qp][ipopt][bad-input]") {
  std::mt19937_64 rng(4321);
  IpoptQpSolver<double> solver;
  const auto sweep = corrupted_sweep(solver, rng, 200);
  CAPTURE(sweep.statuses[0], sweep.statuses[1], sweep.statuses[2], sweep.statuses[3], sweep.statuses[4],
          sweep.worst_trial);
  CHECK(sweep.threw == 0);
  CHECK(sweep.solved_non_finite == 0);
  CHECK(sweep.worst_solved_kkt <= 1e-9);
  CHECK(sweep.count(QpStatus::InvalidInput) > 20);
  CHECK(sweep.count(QpStatus::Solved) > 10);
}

TEST_CASE("qp_ipopt: max_iterations is Ipopt's max_iter, always honoured", "[qp][ipopt][cap]") {
  std::mt19937_64 rng(808);
  IpoptQpSolver<double> solver;
  const int trials = sweep_trials(10);
  for (int trial = 0; trial < trials; ++trial) {
    const auto p = random_qp<double>(rng, iteration_cap_shape(rng, trial));
    const auto full = solver.solve(p);
    REQUIRE(full.status == QpStatus::Solved);
    const int needed = full.iterations;
    CAPTURE(trial, needed);
    for (int cap : {0, 1, needed / 2, needed - 1, needed}) {
      if (cap < 0) continue;
      QpSettings<double> s;
      s.max_iterations = cap;
      const auto r = solver.solve(p, s);
      CAPTURE(cap, r.iterations, topocoords::to_string(r.status));
      CHECK(r.iterations <= cap);
      CHECK(r.status == (cap >= needed ? QpStatus::Solved : QpStatus::MaxIterations));
      CHECK(r.x.size() == p.g.size());
    }
  }
}

TEST_CASE("qp_ipopt: nothing is printed on stdout", "[qp][ipopt]") {
  std::mt19937_64 rng(3);
  IpoptQpSolver<double> fresh;  // the first solve creates the application (Ipopt's banner)
  const std::string out = capture_stdout([&] {
    (void)fresh.solve(random_qp<double>(rng, RandomQpShape()));
    for (const auto& c : topocoords_test::infeasible_qp_cases()) (void)fresh.solve(c.problem);
    QpSettings<double> capped;
    capped.max_iterations = 1;
    (void)fresh.solve(random_qp<double>(rng, RandomQpShape()), capped);
    IpoptQpOptions bad;
    bad.numeric_options = {{"tol", -1.0}};
    IpoptQpSolver<double> refused(bad);
    (void)refused.solve(identity_problem(2, 1));
  });
  CAPTURE(out);
  CHECK(out.empty());
}

TEST_CASE("qp_ipopt: float is widened to double", "[qp][ipopt]") {
  std::mt19937_64 rng(31);
  IpoptQpSolver<float> solver;
  DualActiveSetSolver<float> builtin;
  double worst = 0;
  for (int trial = 0; trial < 30; ++trial) {
    RandomQpShape shape;
    shape.n = 1 + static_cast<int>(rng() % 30);
    shape.mi = static_cast<int>(rng() % 40);
    shape.me = static_cast<int>(rng() % 3);
    shape.cond = 10;
    shape.bounds = trial % 2 == 0;
    const auto p = random_qp<float>(rng, shape);
    const auto r = solver.solve(p);
    const auto rb = builtin.solve(p);
    CAPTURE(trial, topocoords::to_string(r.status), topocoords::to_string(rb.status));
    REQUIRE(r.status == QpStatus::Solved);
    REQUIRE(rb.status == QpStatus::Solved);
    CHECK(relative_kkt(p, r).worst() <= 1e3 * std::numeric_limits<float>::epsilon());
    const double dx = static_cast<double>((r.x - rb.x).lpNorm<Eigen::Infinity>()) /
                      std::max(1.0, static_cast<double>(rb.x.lpNorm<Eigen::Infinity>()));
    CHECK(dx <= 1e-4);
    worst = std::max(worst, dx);
  }
  std::fprintf(stderr, "[ipopt] float: max rel |x - x_builtin<float>| %.2e\n", worst);
}

TEST_CASE("qp_ipopt: the polish turns Ipopt's iterate into the exact active-set solution", "[qp][ipopt]") {
  std::mt19937_64 rng(20260101);
  IpoptQpOptions raw_options;
  raw_options.polish = false;
  IpoptQpSolver<double> polished, raw(raw_options);
  DualActiveSetSolver<double> builtin;
  double worst_polished = 0, worst_raw = 0, worst_raw_kkt = 0;
  int raw_solved = 0, problems = 0, changes = 0;
  const int trials = sweep_trials(60);
  for (int trial = 0; trial < trials; ++trial) {
    const RandomQpShape shape = random_suite_shape(rng, trial);
    const auto p = random_qp<double>(rng, shape);
    const auto rb = builtin.solve(p);
    REQUIRE(rb.status == QpStatus::Solved);
    const auto rp = polished.solve(p);
    REQUIRE(rp.status == QpStatus::Solved);
    CHECK(polished.info().polished);
    changes += polished.info().polish_changes;
    worst_polished = std::max(worst_polished, rel_dx(rp.x, rb.x));
    QpSettings<double> lenient;
    lenient.verify_solution = false;  // Ipopt's own answer, whatever its KKT residual
    const auto rr = raw.solve(p, lenient);
    REQUIRE(rr.status == QpStatus::Solved);
    CHECK_FALSE(raw.info().polished);
    worst_raw = std::max(worst_raw, rel_dx(rr.x, rb.x));
    worst_raw_kkt = std::max(worst_raw_kkt, relative_kkt(p, rr).worst());
    raw_solved += raw.solve(p).status == QpStatus::Solved ? 1 : 0;  // with the final check
    ++problems;
  }
  std::fprintf(stderr,
               "[ipopt] polish: %d problems, max rel |x - x_builtin| polished %.2e (corrections %d), "
               "raw %.2e (raw KKT %.2e; raw passes the final check in %d)\n",
               problems, worst_polished, changes, worst_raw, worst_raw_kkt, raw_solved);
  CHECK(worst_polished <= 1e-10);
  CHECK(worst_raw <= 1e-6);
  CHECK(worst_polished < worst_raw);
}

TEST_CASE("qp_ipopt: the polish corrects an active set read from a rough iterate", "[qp][ipopt]") {
  // Ipopt stopped early (all its tolerances overridden to 1e-2): the sides read from its
  // multipliers are partly wrong. The polish's corrections (drop a wrong-signed multiplier, add
  // the most violated constraint) reach the built-in solver's answer in most cases; where they
  // do not settle, the answer is Ipopt's rough iterate, which fails the final check:
  // NumericalFailure, never a wrong Solved.
  IpoptQpOptions rough;
  for (const char* name : {"tol", "acceptable_tol", "constr_viol_tol", "compl_inf_tol", "dual_inf_tol"})
    rough.numeric_options.push_back({name, 1e-2});
  IpoptQpSolver<double> solver(rough);
  DualActiveSetSolver<double> builtin;
  std::mt19937_64 rng(20260101);
  int problems = 0, solved = 0, corrected = 0, changes = 0;
  double worst = 0;
  const int trials = sweep_trials(120);
  for (int trial = 0; trial < trials; ++trial) {
    const RandomQpShape shape = random_suite_shape(rng, trial);
    const auto p = random_qp<double>(rng, shape);
    const auto rb = builtin.solve(p);
    REQUIRE(rb.status == QpStatus::Solved);
    const auto r = solver.solve(p);
    CAPTURE(trial, topocoords::to_string(r.status), solver.info().polish_changes);
    ++problems;
    if (solver.info().polished && solver.info().polish_changes > 0) {
      ++corrected;
      changes += solver.info().polish_changes;
    }
    if (r.status == QpStatus::Solved) {
      ++solved;
      CHECK(rel_dx(r.x, rb.x) <= 1e-9);
      CHECK(relative_kkt(p, r).worst() <= 1e-9);
      worst = std::max(worst, rel_dx(r.x, rb.x));
    } else {
      CHECK(r.status == QpStatus::NumericalFailure);
      CHECK_FALSE(solver.info().polished);
    }
  }
  std::fprintf(stderr,
               "[ipopt] polish from a rough iterate (Ipopt tolerances 1e-2): %d problems, %d Solved "
               "(max rel |x - x_builtin| %.2e), %d settled after corrections (%d corrections)\n",
               problems, solved, worst, corrected, changes);
  // The full sweep: 24 of 120 settled after corrections, 114 Solved.
  CHECK(corrected >= std::max(1, problems / 12));
  CHECK(solved >= problems * 8 / 10);
}

// ---------------------------------------------------------------------------------------------
// A real step: two serial chains of 5 universal joints crossing each other (test_step.cpp's
// chains a and b), a writhe target, joint limits, a trust region and a hard kinematic row
// holding a's tip; 50 frames, each solved by the built-in step and by the Ipopt step from the
// same q, then q advanced by the built-in dq.

namespace {

struct TwoChains {
  topocoords::KinematicTree<double> tree;
  topocoords::PointChain<double> a, b;
  topocoords::KinematicState<double> state;
  int tip_a = -1;

  TwoChains() {
    using topocoords::add_serial_body;
    using topocoords::JointType;
    using topocoords::kRootLink;
    tip_a = add_serial_body<double>(tree, kRootLink, Eigen::Vector3d::Zero(), 5, JointType::Universal, 0.1, "a");
    Eigen::Matrix3d rz;
    rz << 0, -1, 0, 1, 0, 0, 0, 0, 1;
    const int base_b = tree.add_fixed(kRootLink, Eigen::Vector3d(0.25, -0.25, 0.04), "base_b");
    tree.set_offset_rotation(base_b, rz);
    const int tip_b = add_serial_body<double>(tree, base_b, Eigen::Vector3d::Zero(), 5, JointType::Universal, 0.1, "b");
    a = topocoords::point_path(tree, tree.find_link("a0"), tip_a);
    b = topocoords::point_path(tree, tree.find_link("b0"), tip_b);
  }
};

template <class Step>
struct Driven {
  Step step;
  int ca, cb, track, hold;
  explicit Driven(const TwoChains& s) : step(s.tree.num_coordinates()) {
    ca = step.add_chain(s.a.size());
    cb = step.add_chain(s.b.size());
    track = step.add_pair_tracking(ca, cb);
    hold = step.add_kinematic_rows(1);
    step.settings().max_step = 0.02;
    step.settings().penetration_bound = 0.02;  // below the target's entries: rows become active
    step.set_joint_limits(Eigen::VectorXd::Constant(s.tree.num_coordinates(), -0.6),
                          Eigen::VectorXd::Constant(s.tree.num_coordinates(), 0.6));
  }
  Eigen::VectorXd frame(TwoChains& s, const Eigen::VectorXd& q, const Eigen::MatrixXd& target,
                        const Eigen::MatrixXd& K) {
    topocoords::forward_kinematics_into(s.tree, q, s.state);
    step.set_chain(ca, topocoords::chain_points(s.state, s.a), topocoords::chain_jacobian(s.tree, s.state, s.a));
    step.set_chain(cb, topocoords::chain_points(s.state, s.b), topocoords::chain_jacobian(s.tree, s.state, s.b));
    step.set_target(track, target);
    step.set_kinematic_rows(hold, K, Eigen::VectorXd::Zero(1));
    return step.solve(q);
  }
};

}  // namespace

TEST_CASE("qp_ipopt: a TopologyStep driven by Ipopt takes the built-in step's dq", "[qp][ipopt][step]") {
  TwoChains scene;
  const Eigen::Index nq = scene.tree.num_coordinates();
  Driven<topocoords::TopologyStep<double>> builtin(scene);
  Driven<topocoords::TopologyStep<double, IpoptQpSolver<double>>> ipopt(scene);
  std::mt19937_64 rng(2009);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  Eigen::VectorXd q(nq);
  for (Eigen::Index i = 0; i < nq; ++i) q(i) = u(rng);
  // twist one way for 25 frames (joint limits and the trust region become active), then the
  // other (the penetration rows |T + J dq| <= 0.02 become active)
  const topocoords::TopologyCoordinates<double> plus{0.8, -0.785398, Eigen::Vector2d::Zero()};
  const topocoords::TopologyCoordinates<double> minus{-0.8, -0.785398, Eigen::Vector2d::Zero()};
  const Eigen::MatrixXd target_plus = topocoords::desired_writhe_matrix<double>(5, 5, plus);
  const Eigen::MatrixXd target_minus = topocoords::desired_writhe_matrix<double>(5, 5, minus);
  double worst = 0;
  int active_bounds = 0, active_rows = 0;
  for (int frame = 0; frame < 50; ++frame) {
    topocoords::forward_kinematics_into(scene.tree, q, scene.state);
    // hold the height of a's tip
    const Eigen::MatrixXd K = topocoords::point_jacobian(scene.tree, scene.state, scene.tip_a, Eigen::Vector3d::Zero()).row(2);
    const Eigen::MatrixXd& target = frame < 25 ? target_plus : target_minus;
    const Eigen::VectorXd dq_b = builtin.frame(scene, q, target, K);
    const Eigen::VectorXd dq_i = ipopt.frame(scene, q, target, K);
    CAPTURE(frame, topocoords::to_string(builtin.step.report().status), topocoords::to_string(ipopt.step.report().status),
            topocoords::to_string(ipopt.step.report().qp_status));
    REQUIRE(builtin.step.report().status == topocoords::StepStatus::Solved);
    REQUIRE(ipopt.step.report().status == topocoords::StepStatus::Solved);
    const double d = (dq_i - dq_b).lpNorm<Eigen::Infinity>();
    CHECK(d <= 1e-6);
    worst = std::max(worst, d);
    CHECK(ipopt.step.report().active_bounds == builtin.step.report().active_bounds);
    CHECK(ipopt.step.report().active_penetration == builtin.step.report().active_penetration);
    active_bounds += static_cast<int>(builtin.step.report().active_bounds);
    active_rows += static_cast<int>(builtin.step.report().active_penetration);
    q += dq_b;
  }
  std::fprintf(stderr, "[ipopt] step: 50 frames, max |dq_ipopt - dq_builtin| %.2e (active bounds %d, rows %d)\n",
               worst, active_bounds, active_rows);
  CHECK(active_bounds > 0);
  CHECK(active_rows > 0);
}
