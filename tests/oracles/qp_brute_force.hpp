// tests/oracles/qp_brute_force.hpp — a second QP backend, for the tests only: brute force over
// active sets. It models the solver concept of topocoords/qp.hpp (solve(problem, settings)).
//
// For every assignment of the inequality rows and bounds to {inactive, at lower, at upper} (the
// equality rows, rows with l == u and fixed bounds always held), it solves the equality-
// constrained KKT system
//
//     [ H  M' ] [ x      ]   [ -g    ]
//     [ M  0  ] [ lambda ] = [ beta  ]       (M: the held rows, beta: their bound values)
//
// by a complete orthogonal decomposition (rank-deficient M allowed when consistent), keeps the
// solutions that satisfy every constraint, and returns the one of least objective: the minimiser
// of a strictly convex QP is the minimiser on the affine set of its own active constraints, so it
// is among the candidates, and every candidate is feasible. No candidate: Infeasible. The
// multipliers returned are those of the winning candidate in the sign convention of qp.hpp
// (they are unique only when the active normals are independent). Cost: 3^(rows) KKT solves,
// so only for tiny problems (refuses more than 12 free rows with MaxIterations).
#pragma once

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

#include "topocoords/qp.hpp"

namespace topocoords_test {

template <class Scalar_>
class BruteForceQpSolver {
 public:
  using Scalar = Scalar_;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Index = Eigen::Index;

  int max_free_rows = 12;

  topocoords::QpResult<Scalar> solve(const topocoords::QpProblem<Scalar>& p,
                                     const topocoords::QpSettings<Scalar>& s) const noexcept {
    topocoords::QpResult<Scalar> r;
    try {
      run(p, s, r);
    } catch (...) {
      r.status = topocoords::QpStatus::NumericalFailure;
    }
    return r;
  }

 private:
  struct Row {
    Vector c;
    Scalar lo, hi;
    int kind;  // 0 A, 1 C, 2 bound
    Index index;
  };

  void run(const topocoords::QpProblem<Scalar>& p, const topocoords::QpSettings<Scalar>& s,
           topocoords::QpResult<Scalar>& r) const {
    using topocoords::QpStatus;
    const Scalar inf = std::numeric_limits<Scalar>::infinity();
    const Index n = p.g.size();
    const Matrix H = topocoords::dense_hessian(p);
    std::vector<Row> rows;
    for (Index i = 0; i < p.A.rows(); ++i) rows.push_back({p.A.row(i).transpose(), p.b(i), p.b(i), 0, i});
    for (Index i = 0; i < p.C.rows(); ++i) rows.push_back({p.C.row(i).transpose(), p.l(i), p.u(i), 1, i});
    if (p.has_bounds()) {
      for (Index i = 0; i < n; ++i) {
        Vector e = Vector::Zero(n);
        e(i) = 1;
        rows.push_back({e, p.lb.size() ? p.lb(i) : -inf, p.ub.size() ? p.ub(i) : inf, 2, i});
      }
    }
    std::vector<std::size_t> fixed, free_rows;
    for (std::size_t k = 0; k < rows.size(); ++k) {
      if (rows[k].lo > rows[k].hi) {
        r.status = QpStatus::Infeasible;
        return;
      }
      if (rows[k].lo == rows[k].hi)
        fixed.push_back(k);
      else if (rows[k].lo > -inf || rows[k].hi < inf)
        free_rows.push_back(k);
    }
    if (static_cast<int>(free_rows.size()) > max_free_rows) {
      r.status = QpStatus::MaxIterations;
      return;
    }
    std::size_t combos = 1;
    for (std::size_t k = 0; k < free_rows.size(); ++k) combos *= 3;

    const Scalar tol = std::max(s.feasibility_tolerance, std::sqrt(std::numeric_limits<Scalar>::epsilon()) / Scalar(10));
    bool found = false;
    Scalar best = inf;
    Vector best_x, best_lambda;
    std::vector<std::size_t> best_held;
    std::vector<int> best_side;
    for (std::size_t code = 0; code < combos; ++code) {
      std::vector<std::size_t> held = fixed;
      std::vector<int> side(fixed.size(), 0);
      std::size_t c = code;
      bool skip = false;
      for (std::size_t k : free_rows) {
        const int state = static_cast<int>(c % 3);
        c /= 3;
        if (state == 1) {
          if (!(rows[k].lo > -inf)) skip = true;
          held.push_back(k);
          side.push_back(-1);
        } else if (state == 2) {
          if (!(rows[k].hi < inf)) skip = true;
          held.push_back(k);
          side.push_back(1);
        }
      }
      if (skip) continue;
      const Index q = static_cast<Index>(held.size());
      Matrix K = Matrix::Zero(n + q, n + q);
      Vector rhs(n + q);
      K.topLeftCorner(n, n) = H;
      rhs.head(n) = -p.g;
      for (Index j = 0; j < q; ++j) {
        const Row& row = rows[held[static_cast<std::size_t>(j)]];
        K.block(n + j, 0, 1, n) = row.c.transpose();
        K.block(0, n + j, n, 1) = row.c;
        rhs(n + j) = side[static_cast<std::size_t>(j)] > 0 ? row.hi : row.lo;
      }
      Eigen::CompleteOrthogonalDecomposition<Matrix> cod(K);
      const Vector sol = cod.solve(rhs);
      const Scalar scale = Scalar(1) + rhs.template lpNorm<Eigen::Infinity>() +
                           K.template lpNorm<Eigen::Infinity>() * sol.template lpNorm<Eigen::Infinity>();
      if (!((K * sol - rhs).template lpNorm<Eigen::Infinity>() <= tol * scale)) continue;  // inconsistent
      const Vector x = sol.head(n);
      bool feasible = true;
      for (const Row& row : rows) {
        const Scalar v = row.c.dot(x);
        const Scalar sc = Scalar(1) + (row.lo > -inf ? std::abs(row.lo) : Scalar(0)) +
                          (row.hi < inf ? std::abs(row.hi) : Scalar(0)) + row.c.norm() * x.norm();
        if ((row.lo > -inf && v < row.lo - tol * sc) || (row.hi < inf && v > row.hi + tol * sc)) {
          feasible = false;
          break;
        }
      }
      if (!feasible) continue;
      const Scalar f = Scalar(0.5) * x.dot(H * x) + p.g.dot(x);
      if (!found || f < best) {
        found = true;
        best = f;
        best_x = x;
        best_lambda = sol.tail(q);
        best_held = held;
        best_side = side;
      }
    }
    if (!found) {
      r.status = QpStatus::Infeasible;
      return;
    }
    r.status = QpStatus::Solved;
    r.x = best_x;
    r.objective = best;
    r.y = Vector::Zero(p.A.rows());
    r.z = Vector::Zero(p.C.rows());
    r.z_bounds = Vector::Zero(p.has_bounds() ? n : 0);
    // K [x; lambda] = [-g; beta] means H x + M' lambda = -g: lambda is the multiplier directly.
    for (std::size_t j = 0; j < best_held.size(); ++j) {
      const Row& row = rows[best_held[j]];
      const Scalar m = best_lambda(static_cast<Index>(j));
      topocoords::QpActiveConstraint a;
      a.index = row.index;
      a.side = best_side[j] == 0 ? topocoords::QpSide::Equal
               : best_side[j] < 0 ? topocoords::QpSide::Lower
                                  : topocoords::QpSide::Upper;
      if (row.kind == 0) {
        r.y(row.index) = m;
        a.kind = topocoords::QpConstraintKind::Equality;
      } else if (row.kind == 1) {
        r.z(row.index) = m;
        a.kind = topocoords::QpConstraintKind::Inequality;
      } else {
        r.z_bounds(row.index) = m;
        a.kind = topocoords::QpConstraintKind::Bound;
      }
      r.active_set.push_back(a);
    }
  }
};

}  // namespace topocoords_test
