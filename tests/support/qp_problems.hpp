// tests/support/qp_problems.hpp — the QP test problems shared by test_qp.cpp,
// test_qp_degenerate.cpp and the adapter tests (test_qp_ipopt.cpp): random strictly convex
// problems feasible by construction, relative KKT measures, small builders, and two case lists
// with the status every solver must give: infeasible problems of several kinds, and malformed
// input (docs/qp.md, "Statuses").
#pragma once

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "topocoords/qp.hpp"

namespace topocoords_test {


struct RandomQpShape {
  int n = 10;
  int me = 0;             // equality rows of A
  int mi = 10;            // rows of C
  double cond = 1e2;      // condition number of H
  bool bounds = false;    // simple bounds lb <= x <= ub around the feasible point
  double spread = 3.0;    // how far the unconstrained minimiser lies from the feasible point
};

/// The shape of the random strictly convex suite (test_qp, test_qp_ipopt): n in 1..60, mi in
/// 0..100, me in 0..min(10, n / 2), cond(H) in 1 .. 1e4, simple bounds on every third trial; the
/// draws from rng in this order, so the same seed gives the same problems in every test.
template <class Rng>
RandomQpShape random_suite_shape(Rng& rng, int trial) {
  RandomQpShape shape;
  shape.n = 1 + static_cast<int>(rng() % 60);
  shape.mi = static_cast<int>(rng() % 101);
  shape.me = static_cast<int>(rng() % static_cast<std::uint64_t>(std::min(10, shape.n / 2) + 1));
  shape.cond = std::pow(10.0, static_cast<double>(rng() % 5));
  shape.bounds = (trial % 3) == 0;
  return shape;
}

/// A strictly convex QP feasible by construction: H = Q diag(cond^(i/(n-1))) Q', rows through a
/// feasible point x_f with random slack, a mix of two-sided, lower-only and upper-only rows,
/// and g = -H x_t with x_t = x_f + spread * N(0, 1) so that a part of the rows is active.
template <class Scalar>
topocoords::QpProblem<Scalar> random_qp(std::mt19937_64& rng, const RandomQpShape& shape) {
  using Index = Eigen::Index;
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Index n = shape.n;
  Eigen::MatrixXd G(n, n);
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < n; ++i) G(i, j) = gauss(rng);
  const Eigen::MatrixXd Qm = Eigen::HouseholderQR<Eigen::MatrixXd>(G).householderQ();
  Eigen::VectorXd lambda(n);
  for (Index i = 0; i < n; ++i)
    lambda(i) = n == 1 ? 1.0 : std::pow(shape.cond, static_cast<double>(i) / static_cast<double>(n - 1));
  Eigen::MatrixXd H = Qm * lambda.asDiagonal() * Qm.transpose();
  H = (0.5 * (H + H.transpose())).eval();
  Eigen::VectorXd xf(n), xt(n);
  for (Index i = 0; i < n; ++i) {
    xf(i) = gauss(rng);
    xt(i) = xf(i) + shape.spread * gauss(rng);
  }
  topocoords::QpProblem<Scalar> p;
  p.H = H.cast<Scalar>();
  p.g = (-(H * xt)).cast<Scalar>();
  p.A.resize(shape.me, n);
  p.b.resize(shape.me);
  for (Index i = 0; i < shape.me; ++i) {
    for (Index j = 0; j < n; ++j) p.A(i, j) = static_cast<Scalar>(gauss(rng));
    p.b(i) = p.A.row(i).dot(xf.cast<Scalar>());
  }
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  p.C.resize(shape.mi, n);
  p.l.resize(shape.mi);
  p.u.resize(shape.mi);
  for (Index i = 0; i < shape.mi; ++i) {
    for (Index j = 0; j < n; ++j) p.C(i, j) = static_cast<Scalar>(gauss(rng));
    const Scalar v = p.C.row(i).dot(xf.cast<Scalar>());
    p.l(i) = v - static_cast<Scalar>(unit(rng));
    p.u(i) = v + static_cast<Scalar>(unit(rng));
    const double kind = unit(rng);
    if (kind < 0.2) p.l(i) = -inf;
    else if (kind < 0.4) p.u(i) = inf;
  }
  if (shape.bounds) {
    p.lb.resize(n);
    p.ub.resize(n);
    for (Index i = 0; i < n; ++i) {
      p.lb(i) = static_cast<Scalar>(xf(i) - 0.1 - unit(rng));
      p.ub(i) = static_cast<Scalar>(xf(i) + 0.1 + unit(rng));
    }
  }
  return p;
}

/// Relative KKT measures of a Solved result:
///   stationarity     |Hx + g + A'y + C'z + z_b| / max(|Hx|, |g|, |A'y|, |C'z|, |z_b|, 1)
///   primal           max over rows of violation / (1 + |bound| + |c| |x|)
///   dual, complementarity   the absolute residuals of qp_kkt_residuals divided by
///                    (1 + max |multiplier|) (1 + max |c| |x|)
/// The shape of the iteration-cap sweeps (test_qp_degenerate, test_qp_ipopt): n in 5..34, mi in
/// 10..59, me in 0..2, simple bounds on even trials, the unconstrained minimiser 6 away (many
/// active rows, so many iterations); draws in this order.
template <class Rng>
RandomQpShape iteration_cap_shape(Rng& rng, int trial) {
  RandomQpShape shape;
  shape.n = 5 + static_cast<int>(rng() % 30);
  shape.mi = 10 + static_cast<int>(rng() % 50);
  shape.me = static_cast<int>(rng() % 3);
  shape.bounds = trial % 2 == 0;
  shape.spread = 6;
  return shape;
}

/// The bad-input sweeps' problem (test_qp_degenerate, test_qp_ipopt): a random QP with n in 1..8,
/// mi in 0..9, me in 0..2 (simple bounds on even trials), then 1 to 3 hits, each overwriting an
/// entry of H, g, C, l, u, A or lb with NaN, +-inf, 0, +-1e300 or 1e-300, or negating H.
inline topocoords::QpProblem<double> corrupted_random_qp(std::mt19937_64& rng, int trial) {
  const double inf = std::numeric_limits<double>::infinity();
  const double specials[] = {std::numeric_limits<double>::quiet_NaN(), inf, -inf, 0.0, 1e300, -1e300, 1e-300};
  RandomQpShape shape;
  shape.n = 1 + static_cast<int>(rng() % 8);
  shape.mi = static_cast<int>(rng() % 10);
  shape.me = static_cast<int>(rng() % 3);
  shape.bounds = trial % 2 == 0;
  auto p = random_qp<double>(rng, shape);
  auto pick = [&rng](Eigen::Index size) {
    return static_cast<Eigen::Index>(rng() % static_cast<std::uint64_t>(size));
  };
  const int hits = 1 + static_cast<int>(rng() % 3);
  for (int h = 0; h < hits; ++h) {
    const double v = specials[rng() % 7];
    switch (rng() % 8) {
      case 0: p.H(pick(p.H.size())) = v; break;
      case 1: p.g(pick(p.g.size())) = v; break;
      case 2: if (p.C.size()) p.C(pick(p.C.size())) = v; break;
      case 3: if (p.l.size()) p.l(pick(p.l.size())) = v; break;
      case 4: if (p.u.size()) p.u(pick(p.u.size())) = v; break;
      case 5: if (p.A.size()) p.A(pick(p.A.size())) = v; break;
      case 6: p.H = -p.H; break;
      default: if (p.lb.size()) p.lb(0) = v; break;
    }
  }
  return p;
}

template <class Scalar>
struct RelativeKkt {
  double stationarity = 0, primal = 0, dual = 0, complementarity = 0;
  double worst() const { return std::max(std::max(stationarity, primal), std::max(dual, complementarity)); }
};

template <class Scalar>
RelativeKkt<Scalar> relative_kkt(const topocoords::QpProblem<Scalar>& p, const topocoords::QpResult<Scalar>& r) {
  using Index = Eigen::Index;
  const auto k = topocoords::qp_kkt_residuals(p, r);
  RelativeKkt<Scalar> out;
  out.stationarity = static_cast<double>(k.stationarity / k.scale);
  const double xn = static_cast<double>(r.x.norm());
  double row_scale = 1 + xn;
  for (Index i = 0; i < p.A.rows(); ++i) row_scale = std::max(row_scale, 1 + static_cast<double>(p.A.row(i).norm()) * xn);
  for (Index i = 0; i < p.C.rows(); ++i) {
    if (std::isinf(static_cast<double>(p.l(i))) && std::isinf(static_cast<double>(p.u(i))) && p.l(i) < 0 && p.u(i) > 0)
      continue;  // a free row is not data
    row_scale = std::max(row_scale, 1 + static_cast<double>(p.C.row(i).norm()) * xn);
  }
  double bound_scale = 1;
  for (Index i = 0; i < p.b.size(); ++i) bound_scale = std::max(bound_scale, 1 + std::abs(static_cast<double>(p.b(i))));
  for (Index i = 0; i < p.l.size(); ++i) {
    if (std::isfinite(static_cast<double>(p.l(i)))) bound_scale = std::max(bound_scale, 1 + std::abs(static_cast<double>(p.l(i))));
    if (std::isfinite(static_cast<double>(p.u(i)))) bound_scale = std::max(bound_scale, 1 + std::abs(static_cast<double>(p.u(i))));
  }
  double mult = 0;
  if (r.y.size()) mult = std::max(mult, static_cast<double>(r.y.template lpNorm<Eigen::Infinity>()));
  if (r.z.size()) mult = std::max(mult, static_cast<double>(r.z.template lpNorm<Eigen::Infinity>()));
  if (r.z_bounds.size()) mult = std::max(mult, static_cast<double>(r.z_bounds.template lpNorm<Eigen::Infinity>()));
  out.primal = static_cast<double>(k.primal) / std::max(row_scale, bound_scale);
  out.dual = static_cast<double>(k.dual) / (1 + mult);
  out.complementarity = static_cast<double>(k.complementarity) / ((1 + mult) * std::max(row_scale, bound_scale));
  return out;
}

/// What a bad-input sweep saw: solves that threw, statuses by QpStatus, and for the Solved ones
/// whether x was finite and the worst relative KKT residual.
struct CorruptedSweep {
  int threw = 0;
  int statuses[5] = {0, 0, 0, 0, 0};
  int solved_non_finite = 0;
  double worst_solved_kkt = 0;
  int worst_trial = -1;  ///< the trial of worst_solved_kkt (or of the first throw / non-finite x)
  int count(topocoords::QpStatus s) const { return statuses[static_cast<int>(s)]; }
};

/// `trials` problems of corrupted_random_qp(rng, trial) solved by `solver` (the bad-input sweeps
/// of test_qp_degenerate and test_qp_ipopt): a solver must never throw and never call a
/// problem Solved without a finite x that passes the KKT check.
template <class Solver>
CorruptedSweep corrupted_sweep(Solver& solver, std::mt19937_64& rng, int trials) {
  CorruptedSweep out;
  for (int trial = 0; trial < trials; ++trial) {
    const auto p = corrupted_random_qp(rng, trial);
    topocoords::QpResult<double> r;
    try {
      r = solver.solve(p);
    } catch (...) {
      if (out.threw++ == 0) out.worst_trial = trial;
      continue;
    }
    ++out.statuses[static_cast<int>(r.status)];
    if (r.status != topocoords::QpStatus::Solved) continue;
    if (!r.x.allFinite()) {
      if (out.solved_non_finite++ == 0 && out.threw == 0) out.worst_trial = trial;
      continue;
    }
    const double kkt = relative_kkt(p, r).worst();
    if (kkt > out.worst_solved_kkt && out.threw == 0 && out.solved_non_finite == 0) out.worst_trial = trial;
    out.worst_solved_kkt = std::max(out.worst_solved_kkt, kkt);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Builders.

inline topocoords::QpProblem<double> identity_problem(Eigen::Index n, double g = 0) {
  topocoords::QpProblem<double> p;
  p.H = Eigen::MatrixXd::Identity(n, n);
  p.g = Eigen::VectorXd::Constant(n, g);
  return p;
}

/// Appends the row lo <= c x <= hi to C.
inline void add_row(topocoords::QpProblem<double>& p, const Eigen::RowVectorXd& c, double lo, double hi) {
  const Eigen::Index m = p.C.rows();
  p.C.conservativeResize(m + 1, c.size());
  p.C.row(m) = c;
  p.l.conservativeResize(m + 1);
  p.u.conservativeResize(m + 1);
  p.l(m) = lo;
  p.u(m) = hi;
}

inline Eigen::RowVectorXd row(std::initializer_list<double> v) {
  Eigen::RowVectorXd r(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double x : v) r(i++) = x;
  return r;
}

/// Appends to a random_qp problem a row contradicting one of its two-sided rows (-2 c x >=
/// -2 (l - 0.1), i.e. c x <= l - 0.1 < l), so that the contradiction needs the active set to be
/// found. False (problem unchanged) when no row has both sides finite.
inline bool add_contradiction(topocoords::QpProblem<double>& p) {
  const double inf = std::numeric_limits<double>::infinity();
  Eigen::Index k = 0;
  while (k < p.C.rows() && !(std::isfinite(p.l(k)) && std::isfinite(p.u(k)))) ++k;
  if (k == p.C.rows()) return false;
  add_row(p, -2.0 * p.C.row(k), -2.0 * (p.l(k) - 0.1), inf);
  return true;
}

/// A problem, the settings to solve it with, and the status every solver must answer.
struct QpCase {
  std::string name;
  topocoords::QpProblem<double> problem;
  topocoords::QpSettings<double> settings;
  topocoords::QpStatus expected;
};

/// Small infeasible problems, one of each kind the documentation lists (all Infeasible).
inline std::vector<QpCase> infeasible_qp_cases() {
  using topocoords::QpStatus;
  const double kInf = std::numeric_limits<double>::infinity();
  std::vector<QpCase> cases;
  auto push = [&](const char* name, const topocoords::QpProblem<double>& p) {
    cases.push_back({name, p, topocoords::QpSettings<double>(), QpStatus::Infeasible});
  };
  {
    auto p = identity_problem(2);
    add_row(p, row({1, 1}), 1, 0);
    push("l > u on a row", p);
  }
  {
    auto p = identity_problem(2);
    p.lb = Eigen::Vector2d(0, 1);
    p.ub = Eigen::Vector2d(1, 0.5);
    push("lb > ub on a bound", p);
  }
  {
    auto p = identity_problem(2);
    add_row(p, row({1, 0}), kInf, kInf);
    push("l = +inf", p);
    auto q = identity_problem(2);
    add_row(q, row({1, 0}), -kInf, -kInf);
    push("u = -inf", q);
  }
  {
    auto p = identity_problem(2);
    add_row(p, row({1, 1}), 1, kInf);
    add_row(p, row({-2, -2}), 0, kInf);  // x1 + x2 <= 0
    push("two contradictory parallel rows", p);
  }
  {
    auto p = identity_problem(2);
    p.A = (Eigen::MatrixXd(2, 2) << 1, 1, 2, 2).finished();
    p.b = Eigen::Vector2d(1, 3);
    push("inconsistent dependent equalities", p);
  }
  {
    auto p = identity_problem(2);
    p.A = (Eigen::MatrixXd(1, 2) << 1, 1).finished();
    p.b = Eigen::VectorXd::Constant(1, 5);
    p.lb = Eigen::Vector2d::Zero();
    p.ub = Eigen::Vector2d::Ones();
    push("an equality outside the box", p);
  }
  {
    auto p = identity_problem(3, -1);
    p.lb = Eigen::Vector3d::Zero();
    p.ub = Eigen::Vector3d::Ones();
    add_row(p, row({1, 1, 1}), 3.5, kInf);
    push("box plus a row beyond its corner", p);
  }
  {
    auto p = identity_problem(2, 0.3);
    add_row(p, row({1, 0}), 1, kInf);
    add_row(p, row({0, 1}), 1, kInf);
    add_row(p, row({1, 1}), -kInf, 1.5);
    push("three half-planes, no two parallel, empty intersection", p);
  }
  {
    auto p = identity_problem(2);
    add_row(p, row({0, 0}), 1, 2);
    push("a zero row of C that cannot hold", p);
    auto q = identity_problem(2);
    q.A = Eigen::MatrixXd::Zero(1, 2);
    q.b = Eigen::VectorXd::Constant(1, 1e-3);
    push("a zero row of A that cannot hold", q);
  }
  {
    auto p = identity_problem(3);
    add_row(p, row({1, 2, 3}), 1, 1);
    add_row(p, row({2, 4, 6}), 3, 3);
    push("l = u rows that contradict each other", p);
  }
  return cases;
}

/// Malformed input and its documented status (InvalidInput, or Infeasible / NumericalFailure /
/// Solved where the documentation says so), built from a good 6-variable problem with 2
/// equality and 8 inequality rows and bounds, and its DiagonalPlusGram twin.
inline std::vector<QpCase> malformed_qp_cases() {
  using topocoords::QpHessianForm;
  using topocoords::QpStatus;
  const double kInf = std::numeric_limits<double>::infinity();
  const double kNaN = std::numeric_limits<double>::quiet_NaN();
  std::mt19937_64 rng(17);
  RandomQpShape shape;
  shape.n = 6;
  shape.me = 2;
  shape.mi = 8;
  shape.bounds = true;
  const auto good = random_qp<double>(rng, shape);
  topocoords::QpProblem<double> structured = good;
  structured.hessian_form = QpHessianForm::DiagonalPlusGram;
  structured.d = Eigen::VectorXd::Ones(6);
  structured.J = Eigen::MatrixXd::Ones(1, 6);
  std::vector<QpCase> cases;
  const topocoords::QpSettings<double> st;
  auto push = [&](std::string name, const topocoords::QpProblem<double>& p, QpStatus s) {
    cases.push_back({std::move(name), p, st, s});
  };
  push("good", good, QpStatus::Solved);
  push("good, structured", structured, QpStatus::Solved);
  // size mismatches
  { auto p = good; p.H.conservativeResize(5, 6); push("H rows", p, QpStatus::InvalidInput); }
  { auto p = good; p.H.conservativeResize(6, 7); push("H cols", p, QpStatus::InvalidInput); }
  { auto p = good; p.g.conservativeResize(5); push("g", p, QpStatus::InvalidInput); }
  { auto p = good; p.A.conservativeResize(2, 5); push("A cols", p, QpStatus::InvalidInput); }
  { auto p = good; p.b.conservativeResize(3); push("b", p, QpStatus::InvalidInput); }
  { auto p = good; p.C.conservativeResize(8, 7); push("C cols", p, QpStatus::InvalidInput); }
  { auto p = good; p.l.conservativeResize(7); push("l", p, QpStatus::InvalidInput); }
  { auto p = good; p.u.conservativeResize(9); push("u", p, QpStatus::InvalidInput); }
  { auto p = good; p.lb.conservativeResize(5); push("lb", p, QpStatus::InvalidInput); }
  { auto p = good; p.ub.conservativeResize(7); push("ub", p, QpStatus::InvalidInput); }
  { auto p = good; p.A.resize(0, 3); p.b.resize(0); push("A 0 x 3", p, QpStatus::InvalidInput); }
  { auto p = structured; p.d.conservativeResize(5); push("d", p, QpStatus::InvalidInput); }
  { auto p = structured; p.J.conservativeResize(1, 5); push("J cols", p, QpStatus::InvalidInput); }
  // empty A / C given as 0 x 0 or 0 x n are fine
  { auto p = good; p.A.resize(0, 0); p.b.resize(0); p.C.resize(0, 6); p.l.resize(0); p.u.resize(0);
    push("no rows", p, QpStatus::Solved); }
  // non-finite numbers
  for (double v : {kNaN, kInf, -kInf}) {
    const std::string tag = " = " + std::to_string(v);
    { auto p = good; p.H(2, 3) = p.H(3, 2) = v; push("H" + tag, p, QpStatus::InvalidInput); }
    { auto p = good; p.g(1) = v; push("g" + tag, p, QpStatus::InvalidInput); }
    { auto p = good; p.A(1, 4) = v; push("A" + tag, p, QpStatus::InvalidInput); }
    { auto p = good; p.b(0) = v; push("b" + tag, p, QpStatus::InvalidInput); }
    { auto p = good; p.C(7, 0) = v; push("C" + tag, p, QpStatus::InvalidInput); }
    { auto p = structured; p.d(0) = v; push("d" + tag, p, QpStatus::InvalidInput); }
    { auto p = structured; p.J(0, 5) = v; push("J" + tag, p, QpStatus::InvalidInput); }
  }
  { auto p = good; p.l(3) = kNaN; push("l NaN", p, QpStatus::InvalidInput); }
  { auto p = good; p.u(3) = kNaN; push("u NaN", p, QpStatus::InvalidInput); }
  { auto p = good; p.lb(0) = kNaN; push("lb NaN", p, QpStatus::InvalidInput); }
  { auto p = good; p.ub(5) = kNaN; push("ub NaN", p, QpStatus::InvalidInput); }
  // inconsistent bounds are Infeasible (documented), not InvalidInput
  { auto p = good; p.l(2) = p.u(2) + 1; push("l > u", p, QpStatus::Infeasible); }
  { auto p = good; p.lb(2) = p.ub(2) + 1e-9; push("lb > ub", p, QpStatus::Infeasible); }
  // a Hessian that is not positive definite, or not symmetric
  { auto p = good; p.H(0, 0) = -1; push("H indefinite", p, QpStatus::NumericalFailure); }
  { auto p = good; p.H.setZero(); push("H zero", p, QpStatus::NumericalFailure); }
  { auto p = good; const Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(6, 1, 2); p.H = v * v.transpose();
    push("H rank one", p, QpStatus::NumericalFailure); }
  { auto p = good; p.H = -Eigen::MatrixXd::Identity(6, 6); push("H negative", p, QpStatus::NumericalFailure); }
  { auto p = good; p.H(0, 1) += 1e-3; push("H not symmetric", p, QpStatus::InvalidInput); }
  { auto p = structured; p.d(3) = 0; push("d zero", p, QpStatus::InvalidInput); }
  { auto p = structured; p.d(3) = -1; push("d negative", p, QpStatus::InvalidInput); }
  // settings out of range
  { QpCase c{"feasibility_tolerance NaN", good, st, QpStatus::InvalidInput};
    c.settings.feasibility_tolerance = kNaN; cases.push_back(c); }
  { QpCase c{"dependency_tolerance < 0", good, st, QpStatus::InvalidInput};
    c.settings.dependency_tolerance = -1; cases.push_back(c); }
  // NaN in a row that does constrain; a free row may hold anything
  { auto p = identity_problem(3, 1.0); add_row(p, row({kNaN, 0, 0}), -1, kInf);
    push("NaN in a live row", p, QpStatus::InvalidInput); }
  { auto p = identity_problem(3, 1.0); add_row(p, row({kNaN, kInf, 1e300}), -kInf, kInf);
    push("NaN and inf in a free row", p, QpStatus::Solved); }
  // n = 0
  push("n = 0", topocoords::QpProblem<double>(), QpStatus::Solved);
  {
    topocoords::QpProblem<double> q;
    q.C.resize(1, 0);
    q.l = Eigen::VectorXd::Constant(1, 1);
    q.u = Eigen::VectorXd::Constant(1, 2);
    push("n = 0, 0 in [1, 2] fails", q, QpStatus::Infeasible);
  }
  return cases;
}

}  // namespace topocoords_test
