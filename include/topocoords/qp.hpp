// topocoords/qp.hpp — the quadratic programs of the topology-space step (eq. (9)-(11)) and a
// pluggable solver interface (docs/qp.md: the problem, statuses, settings, the concept in full,
// how to write an adapter).
//
// QpProblem, n variables:  minimise 1/2 x'Hx + g'x  s.t.  A x = b (me x n),
//   l <= C x <= u (mi x n; entries may be -inf / +inf),  lb <= x <= ub (each n or empty),
// H symmetric positive definite, dense (n x n) or H = diag(d) + J'J (d > 0, J k x n: the step's
// I + J'J). Multipliers as OSQP's: H x + g + A'y + C'z + z_bounds = 0, z_i <= 0 at a lower
// bound, >= 0 at an upper bound, 0 when inactive, either sign when l_i == u_i; y free.
//
// The solver concept: `QpResult<Scalar> S::solve(const QpProblem&, const QpSettings&)` is
// required (never throws; fills status, x, iterations and, when Solved, y, z, z_bounds,
// active_set and objective); `solve(p, st, warm)` and `QpStatus solve_into(p, st, result,
// QpStart)` (allocation-free repeated solves) are optional, and qp_solve / qp_solve_into fall
// back when absent. is_qp_solver_v<S, Scalar> checks it at compile time. Built in:
// DualActiveSetSolver (topocoords/qp/dual_active_set.hpp); the tests add a brute force over
// active sets (tests/oracles/).
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>
#include <utility>
#include <vector>

namespace topocoords {

/// How a solve ended.
///   Solved           x is optimal within the tolerances; multipliers and active set are filled.
///   Infeasible       the constraints admit no point (within the tolerances), including l > u,
///                    l = +inf or u = -inf, and inconsistent equality rows. x is the last iterate.
///   MaxIterations    the iteration cap was reached first. x is the last iterate: it holds the
///                    constraints active at that point and may violate others.
///   InvalidInput     shapes do not match, an entry of H, g, A, b, C, d or J is NaN or infinite,
///                    a bound is NaN, H is not symmetric, or d has an entry <= 0. x is NaN.
///   NumericalFailure H (or diag(d) + J'J) is not numerically positive definite, the iteration
///                    produced a non-finite number or a point that fails the final KKT check, or
///                    memory could not be allocated. x is NaN.
enum class QpStatus { Solved, Infeasible, MaxIterations, InvalidInput, NumericalFailure };

inline const char* to_string(QpStatus status) noexcept {
  switch (status) {
    case QpStatus::Solved:
      return "Solved";
    case QpStatus::Infeasible:
      return "Infeasible";
    case QpStatus::MaxIterations:
      return "MaxIterations";
    case QpStatus::InvalidInput:
      return "InvalidInput";
    case QpStatus::NumericalFailure:
      return "NumericalFailure";
  }
  return "unknown";
}

/// How QpProblem gives its Hessian.
///   Dense             H (n x n), symmetric positive definite.
///   DiagonalPlusGram  H = diag(d) + J'J with d (size n, every entry > 0) and J (k x n, any k >=
///   0);
///                     the field H is ignored. The built-in solver uses the low-rank form when
///                     k is small against n (no n x n factorisation), else forms H densely.
enum class QpHessianForm { Dense, DiagonalPlusGram };

/// One QP. All matrices column-major Eigen; empty (0-row) A and C mean "no such rows" and may
/// be 0 x 0 or 0 x n. Empty lb / ub mean "no bound" (-inf / +inf for every variable).
template <class Scalar_>
struct QpProblem {
  using Scalar = Scalar_;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;

  Matrix H;   ///< n x n, symmetric positive definite (hessian_form == Dense)
  Vector g;   ///< n; its size defines n
  Matrix A;   ///< me x n equality rows, A x = b
  Vector b;   ///< me
  Matrix C;   ///< mi x n two-sided rows, l <= C x <= u
  Vector l;   ///< mi, entries may be -inf
  Vector u;   ///< mi, entries may be +inf
  Vector lb;  ///< n or empty: lb <= x (entries may be -inf)
  Vector ub;  ///< n or empty: x <= ub (entries may be +inf)

  QpHessianForm hessian_form = QpHessianForm::Dense;
  Vector d;  ///< n, every entry > 0 (hessian_form == DiagonalPlusGram)
  Matrix J;  ///< k x n (hessian_form == DiagonalPlusGram)

  Eigen::Index num_variables() const noexcept { return g.size(); }
  bool has_bounds() const noexcept { return lb.size() != 0 || ub.size() != 0; }
};

/// Settings. Every tolerance is relative, as described at each field.
template <class Scalar_>
struct QpSettings {
  using Scalar = Scalar_;

  /// Cap on the number of iterations (active-set changes). Negative: automatic,
  /// max(50, 5 (n + me + mi + number of bounds)). Zero is allowed: then only a problem whose
  /// unconstrained minimiser is feasible is Solved. Always honoured.
  int max_iterations = -1;

  /// A row (or bound) with bound value beta and normal c counts as violated when it is off by
  /// more than feasibility_tolerance * max(|c|_2, |beta|); the same test decides whether a
  /// linearly dependent equality row is consistent.
  Scalar feasibility_tolerance =
      std::pow(std::numeric_limits<Scalar>::epsilon(), Scalar(2) / Scalar(3));

  /// A constraint is treated as linearly dependent on the active ones when the part of its
  /// normal outside their span is smaller than this fraction of the normal (in the metric of
  /// H^-1).
  Scalar dependency_tolerance =
      std::pow(std::numeric_limits<Scalar>::epsilon(), Scalar(3) / Scalar(4));

  /// H is rejected (InvalidInput) when |H_ij - H_ji| > symmetry_tolerance * max |H_kl|.
  Scalar symmetry_tolerance = std::sqrt(std::numeric_limits<Scalar>::epsilon());

  /// Check every Solved answer against the KKT conditions before returning it: stationarity
  /// within verification_tolerance relative to the largest term, active rows within the
  /// feasibility test. A failed check returns NumericalFailure instead of a wrong Solved.
  bool verify_solution = true;
  Scalar verification_tolerance = std::sqrt(std::numeric_limits<Scalar>::epsilon());
};

/// How to start a solve from an existing result: from nothing (Cold), or from its active set
/// (Warm). WarmSameMatrices is Warm plus the caller's word that H (or d and J), A and C are the
/// same as in the previous solve with this solver object, only g, the row bounds and the
/// variable bounds having changed (a hot start, as in qpOASES): the built-in solver then keeps
/// its factor of H and of the previous answer's working set instead of forming them again.
/// Its answer is checked against the problem as given (QpSettings::verify_solution) and solved
/// again without the reuse when the check fails. Other solvers take it as Warm.
enum class QpStart { Cold, Warm, WarmSameMatrices };

/// Which kind of constraint an active-set entry is.
enum class QpConstraintKind : unsigned char {
  Equality,    ///< row `index` of A
  Inequality,  ///< row `index` of C
  Bound        ///< simple bound on x_index
};

/// Which side of a two-sided constraint holds. Equal: an A row, or a row / bound with l == u.
enum class QpSide : unsigned char { Lower, Upper, Equal };

struct QpActiveConstraint {
  QpConstraintKind kind = QpConstraintKind::Inequality;
  QpSide side = QpSide::Lower;
  Eigen::Index index = 0;

  friend bool operator==(const QpActiveConstraint& a, const QpActiveConstraint& b) noexcept {
    return a.kind == b.kind && a.side == b.side && a.index == b.index;
  }
  friend bool operator!=(const QpActiveConstraint& a, const QpActiveConstraint& b) noexcept {
    return !(a == b);
  }
};

/// The answer. Sizes: x n; y me; z mi; z_bounds n when the problem has bounds, else 0.
template <class Scalar_>
struct QpResult {
  using Scalar = Scalar_;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;

  Vector x;
  QpStatus status = QpStatus::InvalidInput;
  int iterations = 0;  ///< active-set changes made (see the backend's documentation)
  Vector y;            ///< multipliers of A x = b
  Vector z;            ///< multipliers of l <= C x <= u
  Vector z_bounds;     ///< multipliers of lb <= x <= ub
  /// The constraints held at a bound with linearly independent normals: the working set of an
  /// active-set method, the seed of a warm start. Rows not listed have a zero multiplier.
  std::vector<QpActiveConstraint> active_set;
  Scalar objective = std::numeric_limits<Scalar>::quiet_NaN();  ///< 1/2 x'Hx + g'x
};

/// H of a problem as a dense n x n matrix (diag(d) + J'J for the DiagonalPlusGram form): what
/// adapters for external solvers pass on.
template <class Scalar>
typename QpProblem<Scalar>::Matrix dense_hessian(const QpProblem<Scalar>& problem) {
  using Matrix = typename QpProblem<Scalar>::Matrix;
  if (problem.hessian_form == QpHessianForm::Dense) return problem.H;
  const Eigen::Index n = problem.d.size();
  Matrix H = Matrix::Zero(n, n);
  if (problem.J.rows() > 0 && problem.J.cols() == n)
    H.noalias() = problem.J.transpose() * problem.J;
  H.diagonal() += problem.d;
  return H;
}

/// H x for either Hessian form (shapes assumed valid).
template <class Scalar, class Derived>
typename QpProblem<Scalar>::Vector hessian_times(const QpProblem<Scalar>& problem,
                                                 const Eigen::MatrixBase<Derived>& x) {
  using Vector = typename QpProblem<Scalar>::Vector;
  if (problem.hessian_form == QpHessianForm::Dense) return Vector(problem.H * x);
  Vector hx = problem.d.cwiseProduct(x);
  if (problem.J.rows() > 0) hx.noalias() += problem.J.transpose() * (problem.J * x);
  return hx;
}

/// Absolute KKT residuals of a result (infinity norms), for tests and for checking a backend:
///   stationarity     |H x + g + A'y + C'z + z_bounds|
///   primal           largest violation of A x = b, l <= C x <= u, lb <= x <= ub
///   dual             largest multiplier of the wrong sign: z_i > 0 with u_i = +inf, z_i < 0
///                    with l_i = -inf (the same for z_bounds)
///   complementarity  largest |z_i| * distance of c_i x to the bound that sign of z_i refers to
///   scale            max(|Hx|, |g|, |A'y|, |C'z|, |z_bounds|, 1): stationarity / scale is
///                    the relative residual
/// Free rows of C (l = -inf, u = +inf) are skipped. Shapes must be those of a Solved result.
template <class Scalar>
struct QpKktResiduals {
  Scalar stationarity = 0;
  Scalar primal = 0;
  Scalar dual = 0;
  Scalar complementarity = 0;
  Scalar scale = 1;
};

template <class Scalar>
QpKktResiduals<Scalar> qp_kkt_residuals(const QpProblem<Scalar>& p, const QpResult<Scalar>& r) {
  using Vector = typename QpProblem<Scalar>::Vector;
  using std::abs;
  using std::max;
  QpKktResiduals<Scalar> k;
  const Eigen::Index n = p.g.size();
  const Vector hx = hessian_times(p, r.x);
  Vector grad = hx + p.g;
  k.scale = max(Scalar(1),
                max(hx.template lpNorm<Eigen::Infinity>(), p.g.template lpNorm<Eigen::Infinity>()));
  if (p.A.rows() > 0) {
    const Vector aty = p.A.transpose() * r.y;
    grad += aty;
    k.scale = max(k.scale, aty.template lpNorm<Eigen::Infinity>());
    k.primal = max(k.primal, (p.A * r.x - p.b).template lpNorm<Eigen::Infinity>());
  }
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  auto row_terms = [&](Scalar value, Scalar lo, Scalar hi, Scalar mult) {
    if (lo > -inf) k.primal = max(k.primal, lo - value);
    if (hi < inf) k.primal = max(k.primal, value - hi);
    if (hi == inf) k.dual = max(k.dual, mult);
    if (lo == -inf) k.dual = max(k.dual, -mult);
    if (mult < 0 && lo > -inf) k.complementarity = max(k.complementarity, -mult * abs(value - lo));
    if (mult > 0 && hi < inf) k.complementarity = max(k.complementarity, mult * abs(value - hi));
  };
  if (p.C.rows() > 0) {
    // Free rows (l = -inf, u = +inf) are not data: skipped, as the solver skips them.
    Vector ctz = Vector::Zero(n);
    for (Eigen::Index i = 0; i < p.C.rows(); ++i) {
      if (p.l(i) == -inf && p.u(i) == inf) continue;
      ctz += p.C.row(i).transpose() * r.z(i);
      row_terms(p.C.row(i).dot(r.x), p.l(i), p.u(i), r.z(i));
    }
    grad += ctz;
    k.scale = max(k.scale, ctz.template lpNorm<Eigen::Infinity>());
  }
  if (p.has_bounds()) {
    grad += r.z_bounds;
    k.scale = max(k.scale, r.z_bounds.template lpNorm<Eigen::Infinity>());
    for (Eigen::Index i = 0; i < n; ++i) {
      const Scalar lo = p.lb.size() == n ? p.lb(i) : -inf;
      const Scalar hi = p.ub.size() == n ? p.ub(i) : inf;
      row_terms(r.x(i), lo, hi, r.z_bounds(i));
    }
  }
  k.stationarity = grad.template lpNorm<Eigen::Infinity>();
  return k;
}

// ---------------------------------------------------------------------------------------------
// Compile-time check of the concept, and calls of its optional members.

namespace detail {
template <class S, class Scalar, class = void>
struct qp_has_solve : std::false_type {};
template <class S, class Scalar>
struct qp_has_solve<
    S, Scalar,
    std::void_t<decltype(std::declval<S&>().solve(std::declval<const QpProblem<Scalar>&>(),
                                                  std::declval<const QpSettings<Scalar>&>()))>>
    : std::is_same<decltype(std::declval<S&>().solve(std::declval<const QpProblem<Scalar>&>(),
                                                     std::declval<const QpSettings<Scalar>&>())),
                   QpResult<Scalar>> {};

template <class S, class Scalar, class = void>
struct qp_has_warm_solve : std::false_type {};
template <class S, class Scalar>
struct qp_has_warm_solve<
    S, Scalar,
    std::void_t<decltype(std::declval<S&>().solve(std::declval<const QpProblem<Scalar>&>(),
                                                  std::declval<const QpSettings<Scalar>&>(),
                                                  std::declval<const QpResult<Scalar>&>()))>>
    : std::is_same<decltype(std::declval<S&>().solve(std::declval<const QpProblem<Scalar>&>(),
                                                     std::declval<const QpSettings<Scalar>&>(),
                                                     std::declval<const QpResult<Scalar>&>())),
                   QpResult<Scalar>> {};

template <class S, class Scalar, class = void>
struct qp_has_solve_into : std::false_type {};
template <class S, class Scalar>
struct qp_has_solve_into<
    S, Scalar,
    std::void_t<decltype(std::declval<S&>().solve_into(
        std::declval<const QpProblem<Scalar>&>(), std::declval<const QpSettings<Scalar>&>(),
        std::declval<QpResult<Scalar>&>(), QpStart::Cold))>> : std::true_type {};

template <class S, class = void>
struct qp_has_scalar : std::false_type {};
template <class S>
struct qp_has_scalar<S, std::void_t<typename S::Scalar>> : std::true_type {};
}  // namespace detail

/// True when S satisfies the required part of the solver concept for Scalar.
template <class S, class Scalar>
inline constexpr bool is_qp_solver_v =
    detail::qp_has_scalar<S>::value&& detail::qp_has_solve<S, Scalar>::value;

/// True when S also offers the warm-started solve(p, st, warm).
template <class S, class Scalar>
inline constexpr bool qp_solver_has_warm_start_v = detail::qp_has_warm_solve<S, Scalar>::value;

/// True when S also offers the allocation-free solve_into(p, st, result, start).
template <class S, class Scalar>
inline constexpr bool qp_solver_has_solve_into_v = detail::qp_has_solve_into<S, Scalar>::value;

/// Solves with any solver, warm-started from `warm` when the solver supports it.
template <class Solver, class Scalar>
QpResult<Scalar> qp_solve(Solver& solver, const QpProblem<Scalar>& problem,
                          const QpSettings<Scalar>& settings, const QpResult<Scalar>* warm) {
  static_assert(is_qp_solver_v<Solver, Scalar>,
                "Solver does not model the QP solver concept (topocoords/qp.hpp)");
  if constexpr (qp_solver_has_warm_start_v<Solver, Scalar>) {
    if (warm != nullptr) return solver.solve(problem, settings, *warm);
  }
  return solver.solve(problem, settings);
}

/// Solves into `result` with any solver: allocation-free for solvers that have solve_into,
/// else by assignment. With start == Warm (or WarmSameMatrices) the active set in `result` seeds
/// the solve where the solver supports warm starts.
template <class Solver, class Scalar>
QpStatus qp_solve_into(Solver& solver, const QpProblem<Scalar>& problem,
                       const QpSettings<Scalar>& settings, QpResult<Scalar>& result,
                       QpStart start = QpStart::Cold) {
  static_assert(is_qp_solver_v<Solver, Scalar>,
                "Solver does not model the QP solver concept (topocoords/qp.hpp)");
  if constexpr (qp_solver_has_solve_into_v<Solver, Scalar>) {
    return solver.solve_into(problem, settings, result, start);
  } else {
    if (start != QpStart::Cold) {
      result = qp_solve(solver, problem, settings, &result);
    } else {
      result = solver.solve(problem, settings);
    }
    return result.status;
  }
}

}  // namespace topocoords
