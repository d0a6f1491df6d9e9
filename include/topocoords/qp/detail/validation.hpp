// topocoords/qp/detail/validation.hpp — the input rules of topocoords/qp.hpp (docs/qp.md,
// "Statuses" and "Data range"), one copy for the built-in solver (qp/dual_active_set.hpp) and
// the adapters of external solvers (qp/ipopt.hpp): which problems are InvalidInput, and which
// constraints are trivially infeasible, ignored (free or zero rows), equalities (l == u) or
// inequalities. Not public.
#pragma once

#include "topocoords/qp.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace topocoords {
namespace detail {

/// How a row of A or C (or a bound) takes part in the problem.
enum class QpRowClass : unsigned char {
  Ignored = 0,     ///< free (l = -inf, u = +inf) or a zero row that holds: not passed on
  Inequality = 1,  ///< l < u, at least one side finite
  Equality = 2     ///< l == u
};

/// max |entry| (0 for an empty matrix, NaN when an entry is NaN): one vectorised pass that
/// tests finiteness and range together.
template <class Derived>
typename Derived::Scalar qp_largest_magnitude(const Eigen::DenseBase<Derived>& m) {
  using Scalar = typename Derived::Scalar;
  if (m.size() == 0) return Scalar(0);
  return m.derived().cwiseAbs().template maxCoeff<Eigen::PropagateNaN>();
}

/// Every |entry| <= sqrt(max()): beyond that, squares and products of the data overflow
/// (a NaN or an infinity fails as well).
template <class Derived>
bool qp_within_range(const Eigen::DenseBase<Derived>& m) {
  using Scalar = typename Derived::Scalar;
  using std::sqrt;
  return qp_largest_magnitude(m) <= sqrt(std::numeric_limits<Scalar>::max());
}

/// Any NaN entry (infinities are allowed here).
template <class Derived>
bool qp_any_nan(const Eigen::DenseBase<Derived>& m) {
  using std::isnan;
  return isnan(qp_largest_magnitude(m));
}

/// |H_ij - H_ji| <= tolerance for all i, j, compared by 32 x 32 tiles (the transposed reads
/// stay in cache).
template <class Matrix, class Scalar>
bool qp_symmetric(const Matrix& H, Scalar tolerance) {
  using Index = Eigen::Index;
  const Index n = H.rows();
  constexpr Index tile = 32;
  for (Index j = 0; j < n; j += tile) {
    const Index bj = std::min(tile, n - j);
    for (Index i = j; i < n; i += tile) {
      const Index bi = std::min(tile, n - i);
      const Scalar gap = (H.block(i, j, bi, bj) - H.block(j, i, bj, bi).transpose()).cwiseAbs().maxCoeff();
      if (!(gap <= tolerance)) return false;
    }
  }
  return true;
}

/// InvalidInput or Solved for everything but the live rows of C: shapes, NaN in the bounds,
/// NaN / infinite / out-of-range g, A, b, H, d, J (|entry| <= sqrt(max()): beyond that the
/// dependency and feasibility tests overflow), symmetry of a dense H, d > 0, non-negative
/// tolerances. The caller checks the rows of C that are not free (l = -inf, u = +inf) with
/// qp_within_range: a free row is not data.
template <class Scalar>
QpStatus qp_validate_data(const QpProblem<Scalar>& p, const QpSettings<Scalar>& s) {
  using Matrix = typename QpProblem<Scalar>::Matrix;
  using Index = Eigen::Index;
  const Index n = p.g.size();
  auto cols_ok = [n](const Matrix& M) { return M.cols() == n || (M.rows() == 0 && M.cols() == 0); };
  if (p.hessian_form == QpHessianForm::Dense) {
    if (p.H.rows() != n || p.H.cols() != n) return QpStatus::InvalidInput;
  } else {
    if (p.d.size() != n || !cols_ok(p.J)) return QpStatus::InvalidInput;
  }
  if (!cols_ok(p.A) || p.b.size() != p.A.rows()) return QpStatus::InvalidInput;
  if (!cols_ok(p.C) || p.l.size() != p.C.rows() || p.u.size() != p.C.rows()) return QpStatus::InvalidInput;
  if (p.lb.size() != 0 && p.lb.size() != n) return QpStatus::InvalidInput;
  if (p.ub.size() != 0 && p.ub.size() != n) return QpStatus::InvalidInput;
  if (!(s.feasibility_tolerance >= 0) || !(s.dependency_tolerance >= 0) ||
      !(s.symmetry_tolerance >= 0) || !(s.verification_tolerance >= 0))
    return QpStatus::InvalidInput;
  if (qp_any_nan(p.l) || qp_any_nan(p.u) || qp_any_nan(p.lb) || qp_any_nan(p.ub)) return QpStatus::InvalidInput;
  if (!qp_within_range(p.g) || !qp_within_range(p.A) || !qp_within_range(p.b)) return QpStatus::InvalidInput;
  const Scalar largest_h = qp_largest_magnitude(p.H);
  {
    using std::sqrt;
    if (!(largest_h <= sqrt(std::numeric_limits<Scalar>::max()))) return QpStatus::InvalidInput;
  }
  if (!qp_within_range(p.d) || !qp_within_range(p.J)) return QpStatus::InvalidInput;
  if (p.hessian_form == QpHessianForm::Dense) {
    if (!qp_symmetric(p.H, s.symmetry_tolerance * largest_h)) return QpStatus::InvalidInput;
  } else {
    if (n > 0 && !(p.d.minCoeff() > 0)) return QpStatus::InvalidInput;
  }
  return QpStatus::Solved;
}

/// qp_validate_data and the rows of C that are not free: the whole input check of qp.hpp.
template <class Scalar>
QpStatus qp_validate_input(const QpProblem<Scalar>& p, const QpSettings<Scalar>& s) {
  const QpStatus status = qp_validate_data(p, s);
  if (status != QpStatus::Solved) return status;
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  for (Eigen::Index i = 0; i < p.C.rows(); ++i) {
    if (p.l(i) == -inf && p.u(i) == inf) continue;  // a free row is not data
    if (!qp_within_range(p.C.row(i))) return QpStatus::InvalidInput;
  }
  return QpStatus::Solved;
}

/// Classifies one two-sided constraint lo <= c'x <= hi with |c| = norm: Infeasible for lo > hi,
/// lo = +inf, hi = -inf, or a zero row whose range misses 0 by more than feasibility_tol; else
/// Solved and its class in out.
template <class Scalar>
QpStatus qp_classify(Scalar lo, Scalar hi, Scalar norm, Scalar feasibility_tol, QpRowClass& out) {
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  if (lo > hi || lo == inf || hi == -inf) return QpStatus::Infeasible;
  if (norm == 0) {  // 0 in [lo, hi] up to the tolerance, else no x satisfies the row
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
/// (c_rows; free rows Ignored without being read) and the bounds (bound_class, n entries or
/// none) with qp_classify: Infeasible as it says, else Solved. Assumes qp_validate_input passed.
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
