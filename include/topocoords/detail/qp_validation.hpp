// topocoords/detail/qp_validation.hpp — the input rules of topocoords/qp.hpp (docs/qp.md,
// "Statuses" and "Data range") as two functions, for adapters of external solvers: which
// problems are InvalidInput, and which rows / bounds are trivially infeasible, ignored (free or
// zero rows), equalities (l == u) or inequalities. The rules are those of DualActiveSetSolver's
// validate() and classify() (qp/dual_active_set.hpp), which keeps its own copy for now.
#pragma once

#include "topocoords/qp.hpp"

#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace topocoords {
namespace detail {

/// How a row of C (or a bound) takes part in the problem.
enum class QpRowClass : unsigned char {
  Ignored,     ///< free (l = -inf, u = +inf) or a zero row that holds: not passed on
  Inequality,  ///< l < u, at least one side finite
  Equality     ///< l == u
};

/// Every |entry| <= sqrt(max()); false for NaN (an empty matrix passes).
template <class Derived>
bool qp_within_range(const Eigen::DenseBase<Derived>& m) {
  using Scalar = typename Derived::Scalar;
  if (m.size() == 0) return true;
  const Scalar limit = std::sqrt(std::numeric_limits<Scalar>::max());
  return m.derived().array().abs().maxCoeff() <= limit && !m.derived().hasNaN();
}

/// No NaN and no infinity (x * 0 is NaN exactly for those).
template <class Derived>
bool qp_all_finite(const Eigen::DenseBase<Derived>& m) {
  using Scalar = typename Derived::Scalar;
  return m.size() == 0 || !std::isnan((m.derived().array() * Scalar(0)).sum());
}

/// InvalidInput or Solved (= the input is well formed): shapes, NaN / infinite data, the data
/// range, symmetry of a dense H, d > 0, non-negative tolerances. Free rows of C are not read.
template <class Scalar>
QpStatus qp_validate_input(const QpProblem<Scalar>& p, const QpSettings<Scalar>& s) {
  using Matrix = typename QpProblem<Scalar>::Matrix;
  using Index = Eigen::Index;
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  const Index n = p.g.size();
  auto cols_ok = [n](const Matrix& M) { return M.cols() == n || (M.rows() == 0 && M.cols() == 0); };
  if (p.hessian_form == QpHessianForm::Dense) {
    if (p.H.rows() != n || p.H.cols() != n) return QpStatus::InvalidInput;
  } else {
    if (p.d.size() != n || !cols_ok(p.J)) return QpStatus::InvalidInput;
  }
  if (!cols_ok(p.A) || p.b.size() != p.A.rows()) return QpStatus::InvalidInput;
  if (!cols_ok(p.C) || p.l.size() != p.C.rows() || p.u.size() != p.C.rows())
    return QpStatus::InvalidInput;
  if (p.lb.size() != 0 && p.lb.size() != n) return QpStatus::InvalidInput;
  if (p.ub.size() != 0 && p.ub.size() != n) return QpStatus::InvalidInput;
  if (!(s.feasibility_tolerance >= 0) || !(s.dependency_tolerance >= 0) ||
      !(s.symmetry_tolerance >= 0) || !(s.verification_tolerance >= 0))
    return QpStatus::InvalidInput;
  if (p.l.hasNaN() || p.u.hasNaN() || p.lb.hasNaN() || p.ub.hasNaN()) return QpStatus::InvalidInput;
  if (!qp_all_finite(p.g) || !qp_all_finite(p.A) || !qp_all_finite(p.b))
    return QpStatus::InvalidInput;
  if (!qp_within_range(p.g) || !qp_within_range(p.A) || !qp_within_range(p.b) ||
      !qp_within_range(p.H) || !qp_within_range(p.d) || !qp_within_range(p.J))
    return QpStatus::InvalidInput;
  for (Index i = 0; i < p.C.rows(); ++i) {
    if (p.l(i) == -inf && p.u(i) == inf) continue;  // a free row is not data
    if (!qp_within_range(p.C.row(i))) return QpStatus::InvalidInput;
  }
  if (p.hessian_form == QpHessianForm::Dense) {
    if (!qp_all_finite(p.H)) return QpStatus::InvalidInput;
    if (n > 0) {
      const Scalar tol = s.symmetry_tolerance * p.H.cwiseAbs().maxCoeff();
      for (Index j = 0; j + 1 < n; ++j)
        if (!((p.H.col(j).tail(n - j - 1) - p.H.row(j).tail(n - j - 1).transpose())
                  .cwiseAbs()
                  .maxCoeff() <= tol))
          return QpStatus::InvalidInput;
    }
  } else {
    if (!qp_all_finite(p.d) || !qp_all_finite(p.J)) return QpStatus::InvalidInput;
    for (Index i = 0; i < n; ++i)
      if (!(p.d(i) > 0)) return QpStatus::InvalidInput;
  }
  return QpStatus::Solved;
}

/// Classifies one two-sided constraint lo <= c'x <= hi with |c| = norm: Infeasible for lo > hi,
/// lo = +inf, hi = -inf, or a zero row whose range misses 0 by more than feasibility_tol.
template <class Scalar>
QpStatus qp_classify(Scalar lo, Scalar hi, Scalar norm, Scalar feasibility_tol, QpRowClass& out) {
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  if (lo > hi || lo == inf || hi == -inf) return QpStatus::Infeasible;
  if (norm == 0) {
    if (lo > feasibility_tol || hi < -feasibility_tol) return QpStatus::Infeasible;
    out = QpRowClass::Ignored;
  } else if (lo == hi) {
    out = QpRowClass::Equality;
  } else if (lo == -inf && hi == inf) {
    out = QpRowClass::Ignored;
  } else {
    out = QpRowClass::Inequality;
  }
  return QpStatus::Solved;
}

/// Classifies the rows of A (into a_rows: Equality, or Ignored for a zero row with b = 0), of C
/// (c_rows) and the bounds (bound_class, n entries or none). Infeasible as qp_classify says;
/// else Solved. Assumes qp_validate_input passed.
template <class Scalar>
QpStatus qp_classify_constraints(const QpProblem<Scalar>& p, Scalar feasibility_tol,
                                 std::vector<QpRowClass>& a_rows, std::vector<QpRowClass>& c_rows,
                                 std::vector<QpRowClass>& bound_class) {
  using Index = Eigen::Index;
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  a_rows.assign(static_cast<std::size_t>(p.A.rows()), QpRowClass::Equality);
  c_rows.assign(static_cast<std::size_t>(p.C.rows()), QpRowClass::Ignored);
  const Index n = p.g.size();
  bound_class.assign(p.has_bounds() ? static_cast<std::size_t>(n) : 0, QpRowClass::Ignored);
  for (Index i = 0; i < p.A.rows(); ++i) {
    if (qp_classify(p.b(i), p.b(i), Scalar(p.A.row(i).norm()), feasibility_tol,
                    a_rows[static_cast<std::size_t>(i)]) != QpStatus::Solved)
      return QpStatus::Infeasible;
  }
  for (Index i = 0; i < p.C.rows(); ++i) {
    if (p.l(i) == -inf && p.u(i) == inf) continue;  // free: never read
    if (qp_classify(p.l(i), p.u(i), Scalar(p.C.row(i).norm()), feasibility_tol,
                    c_rows[static_cast<std::size_t>(i)]) != QpStatus::Solved)
      return QpStatus::Infeasible;
  }
  if (p.has_bounds()) {
    for (Index i = 0; i < n; ++i) {
      const Scalar lo = p.lb.size() != 0 ? p.lb(i) : -inf;
      const Scalar hi = p.ub.size() != 0 ? p.ub(i) : inf;
      if (qp_classify(lo, hi, Scalar(1), feasibility_tol, bound_class[static_cast<std::size_t>(i)]) !=
          QpStatus::Solved)
        return QpStatus::Infeasible;
    }
  }
  return QpStatus::Solved;
}

}  // namespace detail
}  // namespace topocoords
