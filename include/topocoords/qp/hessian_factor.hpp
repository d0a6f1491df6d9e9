// topocoords/qp/hessian_factor.hpp — H = F F', the factor of a QpProblem's Hessian that the
// built-in solver (qp/dual_active_set.hpp) applies as F^-1 and F^-T.
//   Dense            F = L, the Cholesky factor of H (of diag(d) + J'J formed by tiles when
//                    3k > n); H with lambda_min(H) <= n eps max H_ii is refused. Columns where
//                    J is zero are decoupled (H there is diag(d)): L is formed on the coupled
//                    columns S only, F = blockdiag(D_Z^1/2, L_S) in the original order.
//   DiagonalPlusGram with 3k <= n: D = diag(d), K = J D^-1/2, K' = V S (V n x r orthonormal),
//                    Ls Ls' = I + S S' (r x r):
//                      F = D^1/2 ((I - VV') + V Ls V'),   F^-1 = (I + V (Ls^-1 - I) V') D^-1/2,
//                    so F^-1 and F^-T cost O(nr) and the set-up O(nk^2); no n x n matrix.
// docs/qp.md, "Factorisation" and "Structure used". Not part of the public API.
#pragma once

#include "topocoords/qp.hpp"
#include "topocoords/qp/detail/gram_schmidt.hpp"
#include "topocoords/qp/detail/dense_kernels.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace topocoords {
namespace detail {

template <class Scalar>
class HessianFactor {
 public:
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Index = Eigen::Index;

  /// Factorises the Hessian of `problem`, whose shapes and entries the caller has validated.
  /// Returns Solved, or NumericalFailure when H is not numerically positive definite.
  QpStatus factorize(const QpProblem<Scalar>& problem) {
    const Index n = problem.g.size();
    const Index k = problem.hessian_form == QpHessianForm::Dense ? 0 : problem.J.rows();
    size_ = n;
    decoupled_ = false;
    low_rank_ = problem.hessian_form == QpHessianForm::DiagonalPlusGram && 3 * k <= n;
    probe_.resize(n);
    if (n == 0) return QpStatus::Solved;
    return low_rank_ ? factorize_low_rank(problem) : factorize_dense(problem);
  }

  Index size() const noexcept { return size_; }
  /// True for the DiagonalPlusGram form with 3k <= n (F^-1 applied in O(nr)).
  bool is_low_rank() const noexcept { return low_rank_; }

  /// v <- F^-1 v.
  void apply_inverse(Eigen::Ref<Vector> v) {
    if (!low_rank_) {
      if (!decoupled_) {
        cholesky_.template triangularView<Eigen::Lower>().solveInPlace(v);
        return;
      }
      auto s = gather_coupled(v);
      coupled_factor().template triangularView<Eigen::Lower>().solveInPlace(s);
      scatter_coupled(s, v);
      return;
    }
    v.array() *= inv_sqrt_diagonal_.array();
    if (rank_ > 0) {
      auto coords = coordinates_.head(rank_);
      coords.noalias() = range_basis_.leftCols(rank_).transpose() * v;
      correct_in_range(v, false);
    }
  }

  /// v <- F^-T v.
  void apply_inverse_transpose(Eigen::Ref<Vector> v) {
    if (!low_rank_) {
      if (!decoupled_) {
        cholesky_.template triangularView<Eigen::Lower>().adjoint().solveInPlace(v);
        return;
      }
      auto s = gather_coupled(v);
      coupled_factor().template triangularView<Eigen::Lower>().adjoint().solveInPlace(s);
      scatter_coupled(s, v);
      return;
    }
    if (rank_ > 0) {
      auto coords = coordinates_.head(rank_);
      coords.noalias() = range_basis_.leftCols(rank_).transpose() * v;
      correct_in_range(v, true);
    }
    v.array() *= inv_sqrt_diagonal_.array();
  }

  /// w <- F^-1 (sign e_i): a solve on the trailing block (dense), or one product with V' row i
  /// read directly (low rank).
  void apply_inverse_to_unit(Index i, Scalar sign, Eigen::Ref<Vector> w) {
    w.setZero();
    if (!low_rank_ && decoupled_) {
      const Index position = coupled_position_[static_cast<std::size_t>(i)];
      if (position < 0) {
        w(i) = sign * inv_sqrt_diagonal_(i);
        return;
      }
      const Index tail = coupled_count_ - position;
      auto s = coupled_scratch_.head(coupled_count_);
      s.setZero();
      s(position) = sign;
      coupled_factor()
          .bottomRightCorner(tail, tail)
          .template triangularView<Eigen::Lower>()
          .solveInPlace(s.tail(tail));
      for (Index c = position; c < coupled_count_; ++c)
        w(coupled_[static_cast<std::size_t>(c)]) = s(c);
      return;
    }
    if (!low_rank_) {
      w(i) = sign;
      const Index tail = size_ - i;
      cholesky_.bottomRightCorner(tail, tail).template triangularView<Eigen::Lower>().solveInPlace(w.tail(tail));
      return;
    }
    const Scalar scaled = sign * inv_sqrt_diagonal_(i);
    w(i) = scaled;
    if (rank_ > 0) {
      coordinates_.head(rank_) = scaled * range_basis_.row(i).head(rank_).transpose();
      correct_in_range(w, false);
    }
  }

  /// W <- F^-1 W for a block of right-hand sides (n x any).
  void apply_inverse_to_columns(Eigen::Ref<Matrix> W) {
    if (W.cols() == 0 || size_ == 0) return;
    if (!low_rank_ && decoupled_) {
      apply_inverse_to_columns_decoupled(W);
      return;
    }
    if (!low_rank_) {
      lower_solve_in_place<Scalar>(cholesky_, W);
      return;
    }
    W.array().colwise() *= inv_sqrt_diagonal_.array();
    if (rank_ == 0) return;
    const Index cols = W.cols();
    auto coords = block_coordinates_.topLeftCorner(rank_, cols);
    auto solved = block_solved_.topLeftCorner(rank_, cols);
    coords.setZero();
    multiply_transpose_add<Scalar>(Scalar(1), range_basis_.leftCols(rank_), W, coords);
    solved = coords;
    lower_solve_in_place<Scalar>(small_cholesky_.topLeftCorner(rank_, rank_), solved);
    solved -= coords;
    multiply_add<Scalar>(Scalar(1), range_basis_.leftCols(rank_), solved, W);
  }

 private:
  Index size_ = 0;
  bool low_rank_ = false;
  Matrix cholesky_;             // dense: the lower triangle holds L, H = L L'
  Vector inv_sqrt_diagonal_;    // low rank: d^-1/2
  Matrix range_basis_;          // low rank: V (n x k, first rank_ columns), K' = V S
  Matrix range_coordinates_;    // low rank: S (k x k, first rank_ rows)
  Matrix small_cholesky_;       // low rank: Ls (lower, rank_ x rank_), Ls Ls' = I + S S'
  Index rank_ = 0;
  Vector coordinates_, solved_coordinates_;  // rank-sized scratch of the applications
  Matrix block_coordinates_, block_solved_;  // their block versions (k x n)
  Vector probe_;                             // n: the lambda_min estimate, the basis rows
  // Dense with decoupled columns: coupled_[c] is the column of H behind row c of L_S (the
  // first coupled_count_ entries), coupled_position_[i] the inverse (-1: decoupled, H_ii = d_i).
  bool decoupled_ = false;
  Index coupled_count_ = 0;
  std::vector<Index> coupled_, coupled_position_, active_columns_;
  Matrix coupled_gram_factor_;  // J on the coupled columns (k x coupled_count_)
  Matrix coupled_block_;        // rows S of a block of right-hand sides (coupled_count_ x any)
  Vector coupled_scratch_;      // v on the coupled columns

  Eigen::Block<Matrix> coupled_factor() {
    return cholesky_.topLeftCorner(coupled_count_, coupled_count_);
  }

  // The coupled entries of v, gathered; the decoupled ones scaled by d^-1/2 in place (F^-1 and
  // F^-T agree there).
  Eigen::VectorBlock<Vector> gather_coupled(Eigen::Ref<Vector> v) {
    auto s = coupled_scratch_.head(coupled_count_);
    for (Index i = 0; i < size_; ++i) {
      const Index c = coupled_position_[static_cast<std::size_t>(i)];
      if (c < 0) {
        v(i) *= inv_sqrt_diagonal_(i);
      } else {
        s(c) = v(i);
      }
    }
    return s;
  }
  void scatter_coupled(const Eigen::VectorBlock<Vector>& s, Eigen::Ref<Vector> v) const {
    for (Index c = 0; c < coupled_count_; ++c) v(coupled_[static_cast<std::size_t>(c)]) = s(c);
  }

  // W <- F^-1 W with decoupled columns: rows Z scaled by d^-1/2, rows S solved with L_S, only
  // for the columns of W with a nonzero coupled entry (L_S^-1 0 = 0).
  void apply_inverse_to_columns_decoupled(Eigen::Ref<Matrix> W) {
    const Index cols = W.cols();
    active_columns_.clear();
    for (Index j = 0; j < cols; ++j) {
      bool any = false;
      for (Index c = 0; c < coupled_count_ && !any; ++c)
        any = W(coupled_[static_cast<std::size_t>(c)], j) != Scalar(0);
      if (any) active_columns_.push_back(j);
    }
    for (Index i = 0; i < size_; ++i) {
      if (coupled_position_[static_cast<std::size_t>(i)] < 0) W.row(i) *= inv_sqrt_diagonal_(i);
    }
    const Index active = static_cast<Index>(active_columns_.size());
    if (active == 0 || coupled_count_ == 0) return;
    auto block = coupled_block_.topLeftCorner(coupled_count_, active);
    for (Index a = 0; a < active; ++a) {
      const Index j = active_columns_[static_cast<std::size_t>(a)];
      for (Index c = 0; c < coupled_count_; ++c)
        block(c, a) = W(coupled_[static_cast<std::size_t>(c)], j);
    }
    lower_solve_in_place<Scalar>(coupled_factor(), block);
    for (Index a = 0; a < active; ++a) {
      const Index j = active_columns_[static_cast<std::size_t>(a)];
      for (Index c = 0; c < coupled_count_; ++c)
        W(coupled_[static_cast<std::size_t>(c)], j) = block(c, a);
    }
  }

  // v += V (Ls^-1 - I) t, or V (Ls^-T - I) t (transposed), with t = V'v in coordinates_.
  void correct_in_range(Eigen::Ref<Vector> v, bool transposed) {
    auto coords = coordinates_.head(rank_);
    auto solved = solved_coordinates_.head(rank_);
    solved = coords;
    const auto Ls = small_cholesky_.topLeftCorner(rank_, rank_);
    if (transposed) {
      Ls.template triangularView<Eigen::Lower>().adjoint().solveInPlace(solved);
    } else {
      Ls.template triangularView<Eigen::Lower>().solveInPlace(solved);
    }
    solved -= coords;
    v.noalias() += range_basis_.leftCols(rank_) * solved;
  }

  QpStatus factorize_dense(const QpProblem<Scalar>& p) {
    const Index n = size_;
    decoupled_ = false;
    coupled_count_ = n;
    bool diagonal_bounds_lambda = false;  // lambda_min(H) >= min d (the DiagonalPlusGram form)
    if (p.hessian_form == QpHessianForm::Dense) {
      cholesky_ = p.H;
    } else {
      diagonal_bounds_lambda = true;
      find_coupled_columns(p);
      if (decoupled_) return factorize_coupled(p);
      cholesky_.resize(n, n);
      gram_lower<Scalar>(p.J, cholesky_);
      cholesky_.diagonal() += p.d;
    }
    const Scalar max_diag = cholesky_.diagonal().maxCoeff();
    if (!cholesky_in_place<Scalar>(cholesky_)) return QpStatus::NumericalFailure;
    const Scalar min_pivot = cholesky_.diagonal().minCoeff();
    return check_definite(max_diag, min_pivot, diagonal_bounds_lambda ? p.d.minCoeff() : Scalar(0));
  }

  // The columns where J has a nonzero entry (coupled_, coupled_position_); decoupled_ when some
  // column has none.
  void find_coupled_columns(const QpProblem<Scalar>& p) {
    const Index n = size_, k = p.J.rows();
    coupled_.resize(static_cast<std::size_t>(n));
    coupled_position_.resize(static_cast<std::size_t>(n));
    active_columns_.reserve(static_cast<std::size_t>(n));
    Index count = 0;
    for (Index i = 0; i < n; ++i) {
      bool any = false;
      if (k > 0) any = !(p.J.col(i).cwiseAbs().maxCoeff() == Scalar(0));
      coupled_position_[static_cast<std::size_t>(i)] = any ? count : Index(-1);
      coupled_[static_cast<std::size_t>(count)] = i;
      count += any ? 1 : 0;
    }
    coupled_count_ = count;
    decoupled_ = count < n;
  }

  // H = P' blockdiag(D_Z, D_S + J_S'J_S) P: the Cholesky factor of the coupled block only (the
  // Cholesky factor of H in the original order has exactly these entries: its rows and columns
  // of Z are zero off the diagonal).
  QpStatus factorize_coupled(const QpProblem<Scalar>& p) {
    const Index n = size_, k = p.J.rows(), s = coupled_count_;
    inv_sqrt_diagonal_ = p.d.cwiseSqrt().cwiseInverse();
    cholesky_.resize(n, n);
    coupled_gram_factor_.resize(k, n);
    coupled_block_.resize(n, n);
    coupled_scratch_.resize(n);
    // the pivots of the decoupled columns are d_i^1/2
    Scalar max_diag = 0, min_pivot = std::numeric_limits<Scalar>::infinity();
    for (Index i = 0; i < n; ++i) {
      if (coupled_position_[static_cast<std::size_t>(i)] >= 0) continue;
      max_diag = std::max(max_diag, p.d(i));
      min_pivot = std::min(min_pivot, Scalar(1) / inv_sqrt_diagonal_(i));
    }
    if (s > 0) {
      auto Js = coupled_gram_factor_.leftCols(s);
      for (Index c = 0; c < s; ++c) Js.col(c) = p.J.col(coupled_[static_cast<std::size_t>(c)]);
      auto L = coupled_factor();
      gram_lower<Scalar>(Js, L);
      for (Index c = 0; c < s; ++c) L(c, c) += p.d(coupled_[static_cast<std::size_t>(c)]);
      max_diag = std::max(max_diag, L.diagonal().maxCoeff());
      if (!cholesky_in_place<Scalar>(L)) return QpStatus::NumericalFailure;
      min_pivot = std::min(min_pivot, L.diagonal().minCoeff());
    }
    return check_definite(max_diag, min_pivot, p.d.minCoeff());
  }

  // Refuse H that is singular to working precision: lambda_min(H) <= n eps max_ii H_ii. The
  // pivots bound lambda_min from above only loosely (min pivot^2 >= lambda_min), so two steps
  // of inverse iteration v <- H^-1 v / |H^-1 v| (four triangular solves, O(n^2)) estimate it:
  // 1 / |H^-1 v| >= lambda_min for unit v, so the test never refuses an H that passes it
  // exactly, and it catches the near-singular H whose pivots look harmless (a fuzz finding).
  // lower_bound: a known lower bound on lambda_min (min d for H = diag(d) + J'J; 0 if none);
  // when it clears the floor, the iteration cannot refuse H and is not run.
  QpStatus check_definite(Scalar max_diag, Scalar min_pivot, Scalar lower_bound) {
    const Index n = size_;
    const Scalar eps = std::numeric_limits<Scalar>::epsilon();
    const Scalar floor = Scalar(n) * eps * max_diag;
    if (!(min_pivot * min_pivot > floor)) return QpStatus::NumericalFailure;
    if (lower_bound > floor) return QpStatus::Solved;
    for (Index i = 0; i < n; ++i)
      probe_(i) = (i % 2 == 0 ? Scalar(1) : Scalar(-1)) * (Scalar(1) + Scalar(i) / Scalar(n));
    probe_ /= probe_.norm();
    Scalar inverse_norm = 0;
    for (int step = 0; step < 2; ++step) {
      apply_inverse(probe_);
      apply_inverse_transpose(probe_);
      inverse_norm = probe_.norm();
      if (!(inverse_norm < std::numeric_limits<Scalar>::infinity() && inverse_norm > 0))
        return QpStatus::NumericalFailure;
      probe_ /= inverse_norm;
    }
    if (!(Scalar(1) / inverse_norm > floor)) return QpStatus::NumericalFailure;
    return QpStatus::Solved;
  }

  // H = D + J'J = D^1/2 (I + K'K) D^1/2 with K = J D^-1/2 and K' = V S (Gram–Schmidt on the
  // rows of K; a row dependent on the previous ones adds no column to V).
  QpStatus factorize_low_rank(const QpProblem<Scalar>& p) {
    const Index n = size_, k = p.J.rows();
    const Scalar eps = std::numeric_limits<Scalar>::epsilon();
    inv_sqrt_diagonal_ = p.d.cwiseSqrt().cwiseInverse();
    range_basis_.resize(n, k);
    range_coordinates_.resize(k, k);
    range_coordinates_.setZero();
    small_cholesky_.resize(k, k);
    coordinates_.resize(k);
    solved_coordinates_.resize(k);
    block_coordinates_.resize(k, n);
    block_solved_.resize(k, n);
    rank_ = 0;
    for (Index j = 0; j < k; ++j) {
      probe_ = p.J.row(j).transpose().cwiseProduct(inv_sqrt_diagonal_);
      const Scalar norm_before = probe_.norm();
      if (norm_before == 0) continue;
      bool in_span = false;
      const Scalar norm_after =
          project_out(range_basis_, rank_, probe_, range_coordinates_.col(j), coordinates_, in_span);
      if (!in_span && norm_after > Scalar(16) * eps * norm_before) {
        range_basis_.col(rank_) = probe_ / norm_after;
        range_coordinates_(rank_, j) = norm_after;
        ++rank_;
      }
    }
    if (rank_ > 0) {
      auto Ls = small_cholesky_.topLeftCorner(rank_, rank_);
      Ls.noalias() = range_coordinates_.topRows(rank_) * range_coordinates_.topRows(rank_).transpose();
      Ls.diagonal().array() += Scalar(1);
      if (!cholesky_in_place<Scalar>(Ls)) return QpStatus::NumericalFailure;
    }
    return QpStatus::Solved;
  }
};

}  // namespace detail
}  // namespace topocoords
