// topocoords/qp/detail/polish.hpp — for adapters of solvers that do not land exactly on their
// active constraints (interior point, ADMM): QpPolish reads the active set from an approximate
// answer (x and multipliers in qp.hpp's sign convention), solves the equality-constrained KKT
// system of that set once, and corrects the set while a multiplier has the wrong sign or a
// constraint is violated. Also the built-in solver's final KKT check, on every constraint.
// Used by IpoptQpSolver (topocoords/qp/ipopt.hpp); docs/qp.md, "Third-party solvers: Ipopt".
#pragma once

#include "topocoords/qp/detail/validation.hpp"
#include "topocoords/qp.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <utility>
#include <vector>

namespace topocoords {
namespace detail {

class QpPolish {
 public:
  using Matrix = Eigen::MatrixXd;
  using Vector = Eigen::VectorXd;
  using Index = Eigen::Index;

  /// Dense H (the lower triangle of a dense H symmetrised; diag(d) + J'J formed) and its
  /// Cholesky factor. NumericalFailure for H not numerically positive definite: a failed
  /// factorisation or smallest pivot^2 <= n eps max H_ii (the built-in solver's first test).
  QpStatus factorize(const QpProblem<double>& p) {
    const Index n = p.g.size();
    have_factor_ = false;
    if (p.hessian_form == QpHessianForm::Dense) {
      H_ = p.H.selfadjointView<Eigen::Lower>();
    } else {
      H_ = dense_hessian(p);
    }
    if (n > 0) {
      L_ = H_;
      Eigen::LLT<Eigen::Ref<Matrix>, Eigen::Lower> llt(L_);
      if (llt.info() != Eigen::Success) return QpStatus::NumericalFailure;
      const double pivot = L_.diagonal().minCoeff();
      const double floor = static_cast<double>(n) * std::numeric_limits<double>::epsilon() *
                           H_.diagonal().maxCoeff();
      if (!(pivot * pivot > floor)) return QpStatus::NumericalFailure;
    }
    have_factor_ = true;
    return QpStatus::Solved;
  }
  bool has_factor() const noexcept { return have_factor_; }
  void forget_factor() noexcept { have_factor_ = false; }
  /// The dense H of the last factorize().
  const Matrix& hessian() const noexcept { return H_; }

  /// The constraints the polish and the check see: the bounds of class Inequality or Equality
  /// (bound_class, n entries or none), the rows a_rows of A, the rows c_rows of C (c_class says
  /// which of them are l == u rows). Rows left out (free, zero, dependent equalities) are not
  /// listed; their multipliers stay 0.
  void set_constraints(const QpProblem<double>& p, const std::vector<QpRowClass>& bound_class,
                       const std::vector<Index>& a_rows, const std::vector<Index>& c_rows,
                       const std::vector<QpRowClass>& c_class) {
    const double inf = std::numeric_limits<double>::infinity();
    cons_.clear();
    for (Index i = 0; i < static_cast<Index>(bound_class.size()); ++i) {
      const QpRowClass c = bound_class[static_cast<std::size_t>(i)];
      if (c == QpRowClass::Ignored) continue;
      cons_.push_back({QpConstraintKind::Bound, i, p.lb.size() != 0 ? p.lb(i) : -inf,
                       p.ub.size() != 0 ? p.ub(i) : inf, c == QpRowClass::Equality, 1.0});
    }
    for (Index i : a_rows)
      cons_.push_back({QpConstraintKind::Equality, i, p.b(i), p.b(i), true, p.A.row(i).norm()});
    for (Index i : c_rows)
      cons_.push_back({QpConstraintKind::Inequality, i, p.l(i), p.u(i),
                       c_class[static_cast<std::size_t>(i)] == QpRowClass::Equality,
                       p.C.row(i).norm()});
  }

  /// The polish of `raw` (x, y, z, z_bounds in qp.hpp's convention) into `r`: with the sides
  /// read from raw's multipliers (read_sides), solve  H x + g + N'mu = 0,  N x = beta  for the
  /// held constraints (equalities first, then inequalities by relative multiplier, strongest
  /// first), keeping those independent in the H^-1 metric (F^-1 N = Q R by Gram–Schmidt
  /// twice, H = F F'); held inequalities left out are inactive. Then drop the inequality whose
  /// multiplier has the wrong sign by more than feasibility_tolerance (largest first), else
  /// add the most violated constraint (feasibility_tolerance max(|c|, |beta|)), and solve again.
  /// True when that settles (r: x, multipliers, the independent working set as active_set);
  /// false after the pass cap or on an inconsistent equality, r untouched. O(n^2 q) a pass.
  bool polish(const QpProblem<double>& p, const QpSettings<double>& s, const QpResult<double>& raw,
              QpResult<double>& r) {
    changes_ = 0;
    if (!have_factor_) return false;
    const Index n = p.g.size();
    read_sides(p, raw);
    const std::size_t m = cons_.size();
    const double G = scales(p, raw.x).first;
    u_ = -p.g;  // -F^-1 g
    L_.triangularView<Eigen::Lower>().solveInPlace(u_);
    Q_.resize(n, n);
    R_.resize(n, n);
    beta_.resize(n);
    const int max_passes = 10 + 2 * static_cast<int>(std::min<std::size_t>(m, 50));
    for (int pass = 0; pass < max_passes; ++pass) {
      order_.clear();
      for (std::size_t k = 0; k < m; ++k)
        if (side_[k] != 0) order_.push_back(k);
      std::stable_sort(order_.begin(), order_.end(),
                       [this](std::size_t a, std::size_t b) { return strength_[a] > strength_[b]; });
      selected_.clear();
      Index q = 0;
      for (std::size_t k : order_) {
        if (q >= n) break;
        load_normal(p, cons_[k], w_);
        L_.triangularView<Eigen::Lower>().solveInPlace(w_);
        const double wnorm = w_.norm();
        c_.setZero(n);
        for (int rep = 0; rep < 2 && q > 0; ++rep) {
          coef_.noalias() = Q_.leftCols(q).transpose() * w_;
          w_.noalias() -= Q_.leftCols(q) * coef_;
          c_.head(q) += coef_;
        }
        const double rest = w_.norm();
        if (!(rest > s.dependency_tolerance * wnorm)) continue;  // dependent: multiplier 0
        Q_.col(q) = w_ / rest;
        R_.col(q).head(q) = c_.head(q);
        R_.col(q).tail(n - q).setZero();
        R_(q, q) = rest;
        beta_(q) = side_[k] < 0 ? cons_[k].lo : cons_[k].hi;
        selected_.push_back(k);
        ++q;
      }
      for (std::size_t k : order_)
        if (!cons_[k].equality && std::find(selected_.begin(), selected_.end(), k) == selected_.end())
          side_[k] = 0;
      // N x = beta with x = F^-T (u + Q v), mu = -R^-1 v:  R'(Q'u + v) = beta
      v_ = beta_.head(q);
      if (q > 0) {
        R_.topLeftCorner(q, q).triangularView<Eigen::Upper>().transpose().solveInPlace(v_);
        v_.noalias() -= Q_.leftCols(q).transpose() * u_;
      }
      x_ = u_;
      if (q > 0) x_.noalias() += Q_.leftCols(q) * v_;
      L_.triangularView<Eigen::Lower>().transpose().solveInPlace(x_);
      mult_ = -v_;
      if (q > 0) R_.topLeftCorner(q, q).triangularView<Eigen::Upper>().solveInPlace(mult_);
      if (!x_.allFinite() || !mult_.allFinite()) return false;
      // signs: z <= 0 at lo, >= 0 at hi (equalities: either)
      std::size_t worst = m;
      double worst_value = 0;
      for (Index j = 0; j < q; ++j) {
        const std::size_t k = selected_[static_cast<std::size_t>(j)];
        if (cons_[k].equality) continue;
        const double wrong = (side_[k] < 0 ? mult_(j) : -mult_(j)) * cons_[k].norm;
        if (wrong > s.feasibility_tolerance * G) {
          if (wrong > worst_value) {
            worst_value = wrong;
            worst = k;
          }
        } else if (wrong > 0) {
          mult_(j) = 0;  // rounding on a weakly active constraint
        }
      }
      if (worst < m) {
        side_[worst] = 0;
        ++changes_;
        continue;
      }
      // feasibility of every constraint
      std::size_t most = m;
      double most_value = 0;
      int most_side = 0;
      for (std::size_t k = 0; k < m; ++k) {
        const Con& c = cons_[k];
        const double value = row_value(p, c, x_);
        const double below = c.lo - value, above = value - c.hi;
        if (below > s.feasibility_tolerance * std::max(c.norm, std::abs(c.lo)) &&
            below / c.norm > most_value) {
          most_value = below / c.norm;
          most = k;
          most_side = -1;
        } else if (above > s.feasibility_tolerance * std::max(c.norm, std::abs(c.hi)) &&
                   above / c.norm > most_value) {
          most_value = above / c.norm;
          most = k;
          most_side = 1;
        }
      }
      if (most < m) {
        if (side_[most] != 0) return false;  // an equality violated: dependent, inconsistent
        side_[most] = static_cast<signed char>(most_side);
        strength_[most] = 0;  // after the others
        ++changes_;
        continue;
      }
      r.x = x_;
      r.y.setZero(p.A.rows());
      r.z.setZero(p.C.rows());
      r.z_bounds.setZero(p.has_bounds() ? n : 0);
      r.active_set.clear();
      for (Index j = 0; j < q; ++j) {
        const std::size_t k = selected_[static_cast<std::size_t>(j)];
        r.active_set.push_back(entry(k));
        multiplier(r, cons_[k]) = mult_(j);
      }
      return true;
    }
    return false;
  }

  /// Active-set corrections the last polish made (additions and removals).
  int changes() const noexcept { return changes_; }

  /// `r` as it is (an unpolished answer): active_set from the sides read_sides picks, every
  /// other listed constraint's multiplier set to 0.
  void raw_active_set(const QpProblem<double>& p, QpResult<double>& r) {
    read_sides(p, r);
    r.active_set.clear();
    for (std::size_t k = 0; k < cons_.size(); ++k) {
      if (side_[k] == 0) {
        multiplier(r, cons_[k]) = 0;
        continue;
      }
      r.active_set.push_back(entry(k));
    }
  }

  /// The built-in solver's final check, on every constraint: stationarity within
  /// verification_tolerance of its largest term (qp_kkt_residuals), each listed constraint and
  /// every l == u row of A and C (a_class, c_class) within verification_tolerance
  /// max(|c| max(1, |x|), |beta|), wrong-signed multipliers and complementarity |z| slack within
  /// verification_tolerance of the stationarity scale (times max(1, |x|)).
  bool verify(const QpProblem<double>& p, const QpSettings<double>& s, const QpResult<double>& r,
              const std::vector<QpRowClass>& a_class, const std::vector<QpRowClass>& c_class) const {
    const double inf = std::numeric_limits<double>::infinity();
    if (!r.x.allFinite() || !r.y.allFinite() || !r.z.allFinite() || !r.z_bounds.allFinite())
      return false;
    const QpKktResiduals<double> k = qp_kkt_residuals(p, r);
    const double tol = s.verification_tolerance;
    const double xnorm = std::max(1.0, r.x.lpNorm<Eigen::Infinity>());
    if (!(k.stationarity <= tol * k.scale)) return false;
    if (!(k.dual <= tol * k.scale)) return false;
    if (!(k.complementarity <= tol * k.scale * xnorm)) return false;
    for (const Con& c : cons_) {
      const double value = row_value(p, c, r.x);
      const double norm = c.norm * xnorm;
      if (c.lo > -inf && !(c.lo - value <= tol * std::max(norm, std::abs(c.lo)))) return false;
      if (c.hi < inf && !(value - c.hi <= tol * std::max(norm, std::abs(c.hi)))) return false;
    }
    auto equality_holds = [&](const auto& row, double beta) {
      const double norm = row.norm() * xnorm;
      return std::abs(row.dot(r.x) - beta) <= tol * std::max(norm, std::abs(beta));
    };
    for (Index i = 0; i < p.A.rows(); ++i)
      if (a_class[static_cast<std::size_t>(i)] == QpRowClass::Equality && !equality_holds(p.A.row(i), p.b(i)))
        return false;
    for (Index i = 0; i < p.C.rows(); ++i)
      if (c_class[static_cast<std::size_t>(i)] == QpRowClass::Equality && !equality_holds(p.C.row(i), p.l(i)))
        return false;
    return true;
  }

 private:
  // A constraint lo <= c'x <= hi: a row of A (kind Equality), of C (Inequality) or a bound.
  struct Con {
    QpConstraintKind kind;
    Index index;
    double lo, hi;
    bool equality;
    double norm;  // |c|
  };

  Matrix H_, L_, Q_, R_;
  bool have_factor_ = false;
  std::vector<Con> cons_;
  std::vector<signed char> side_;  // per constraint: 0 inactive, -1 at lo, +1 at hi (equalities +1)
  std::vector<double> strength_;   // relative multiplier: the order of the working set
  std::vector<std::size_t> order_, selected_;
  Vector w_, c_, coef_, beta_, mult_, u_, v_, x_;
  int changes_ = 0;

  // Gradient scale G = max(1, |g|, |Hx|) and solution scale X = max(1, |x|).
  static std::pair<double, double> scales(const QpProblem<double>& p, const Vector& x) {
    const double G = std::max({1.0, p.g.lpNorm<Eigen::Infinity>(),
                               hessian_times(p, x).lpNorm<Eigen::Infinity>()});
    return {G, std::max(1.0, x.lpNorm<Eigen::Infinity>())};
  }

  // The sides the multipliers of `raw` say are active: for lo <= c'x <= hi with multiplier z,
  // the side z's sign points to when the relative multiplier |z| |c| / G exceeds the relative
  // slack / (|c| X) (at an interior-point solution their product is about mu: one is large,
  // the other small). Equalities are always held.
  void read_sides(const QpProblem<double>& p, const QpResult<double>& raw) {
    const double inf = std::numeric_limits<double>::infinity();
    const auto sc = scales(p, raw.x);
    side_.assign(cons_.size(), 0);
    strength_.assign(cons_.size(), 0);
    for (std::size_t k = 0; k < cons_.size(); ++k) {
      const Con& c = cons_[k];
      if (c.equality) {
        side_[k] = 1;
        strength_[k] = inf;
        continue;
      }
      const double value = row_value(p, c, raw.x);
      const double z = multiplier(raw, c);
      const double strength = std::abs(z) * c.norm / sc.first;
      strength_[k] = strength;
      if (z < 0 && c.lo > -inf && strength > std::abs(value - c.lo) / (c.norm * sc.second)) side_[k] = -1;
      if (z > 0 && c.hi < inf && strength > std::abs(c.hi - value) / (c.norm * sc.second)) side_[k] = 1;
    }
  }

  QpActiveConstraint entry(std::size_t k) const {
    QpActiveConstraint a;
    a.kind = cons_[k].kind;
    a.index = cons_[k].index;
    a.side = cons_[k].equality ? QpSide::Equal : side_[k] < 0 ? QpSide::Lower : QpSide::Upper;
    return a;
  }

  static double& multiplier(QpResult<double>& r, const Con& c) {
    if (c.kind == QpConstraintKind::Bound) return r.z_bounds(c.index);
    if (c.kind == QpConstraintKind::Equality) return r.y(c.index);
    return r.z(c.index);
  }
  static double multiplier(const QpResult<double>& r, const Con& c) {
    if (c.kind == QpConstraintKind::Bound) return r.z_bounds(c.index);
    if (c.kind == QpConstraintKind::Equality) return r.y(c.index);
    return r.z(c.index);
  }

  static void load_normal(const QpProblem<double>& p, const Con& c, Vector& v) {
    if (c.kind == QpConstraintKind::Bound) {
      v.setZero(p.g.size());
      v(c.index) = 1;
    } else if (c.kind == QpConstraintKind::Equality) {
      v = p.A.row(c.index).transpose();
    } else {
      v = p.C.row(c.index).transpose();
    }
  }

  static double row_value(const QpProblem<double>& p, const Con& c, const Vector& x) {
    if (c.kind == QpConstraintKind::Bound) return x(c.index);
    if (c.kind == QpConstraintKind::Equality) return p.A.row(c.index).dot(x);
    return p.C.row(c.index).dot(x);
  }
};

}  // namespace detail
}  // namespace topocoords
