// topocoords/qp/dual_active_set.hpp — the built-in QP solver: a dense dual active-set method of
// the Goldfarb–Idnani family for the strictly convex QPs of topocoords/qp.hpp.
//
// The method (Goldfarb & Idnani 1983): start from the unconstrained minimiser x0 = -H^-1 g,
// which is optimal for the empty active set; repeatedly take the most violated constraint p and
// move primal and dual variables along the directions that keep every active constraint held
// while increasing p's multiplier, dropping an active inequality whose multiplier reaches zero
// on the way (a "partial step") until p holds (a "full step", p joins the active set). The dual
// objective grows at every step, so no active set repeats; when p's normal depends linearly on
// active normals and no active multiplier can absorb it the problem is infeasible.
//
// Factorisation (what differs from the textbook J = L^-T Q representation). With H = F F',
// the active normals N (n x q) are kept as the thin QR factors of F^-1 N = Q R: Q (n x q)
// orthonormal, R (q x q) upper triangular. Per constraint added:
//   w  = F^-1 n+                          (one triangular solve)
//   c  = Q'w,  w_perp = w - Q c            (classical Gram–Schmidt, applied twice; a third
//                                           pass when the second still cancels, after
//                                           Kahan–Parlett / Daniel–Gragg–Kaufman–Stewart)
//   z  = F^-T w_perp                       (primal direction, one triangular solve)
//   r  = R^-1 c                            (dual direction)
//   t2 = -s / |w_perp|^2                   (full step length, s = n+'x - beta < 0)
// and a removal re-triangularises R by Givens rotations applied to the columns of Q. The cost
// of a step is two triangular solves plus O(nq) (the textbook form updates the full n x n
// matrix J = L^-T Q by O(n^2) rotations per step and inverts L up front), and the set-up is one
// Cholesky factorisation, n^3/3 flops, and no triangular inverse. Orthogonality is
// Euclidean in the F^-1 space, so it does not degrade with the condition of H.
//
// Hessian forms:
//   Dense            F = L, the Cholesky factor of H.
//   DiagonalPlusGram H = D + J'J (D = diag(d) > 0, J k x n). With K = J D^-1/2 and a thin
//                    orthonormal basis V (n x r) of range(K') with K' = V S (S r x k):
//                    I + K'K = (I - VV') + V (I + SS') V', and with I + SS' = Ls Ls'
//                    F = D^1/2 ((I - VV') + V Ls V'),   F^-1 = (I + V (Ls^-1 - I) V') D^-1/2.
//                    Applying F^-1 or F^-T costs O(nr); set-up O(n k^2). Used when
//                    3 k <= n (where it and forming H cost about the same, docs/qp.md);
//                    otherwise H is formed densely
//                    (lower triangle of J'J by tiles, n^2 k flops) and factorised.
// Constraints:
//   - Two-sided rows natively: a row violated below enters with normal c and bound l, above
//     with normal -c and bound -u; at most one side is active. Rows with l == u, the rows of A
//     and bounds with lb == ub are equality constraints, added first; one linearly dependent
//     on those before it is skipped when consistent (multiplier 0) and proves Infeasible when
//     not.
//   - Simple bounds natively: their normals are unit vectors, so F^-1 e_i is a solve on the
//     trailing (n - i) x (n - i) block, and no row products are needed for their scan.
//   - Degenerate (duplicate, scaled, over-determined) rows are linearly dependent on the active
//     set and go through the dual-only step; ties are broken by the lowest index, so the
//     result is deterministic.
//
// Warm start: the equality constraints and then the previous active set are factorised
// directly (no steps), x and the multipliers follow from R'R u = beta - N'x0 and
// x = x0 + F^-T Q R u, inequalities with negative multipliers are dropped one at a time (each
// an iteration), and the dual iteration continues from that dual-feasible point.
//
// `iterations` counts the active-set changes of the dual iteration (every full or partial
// step, and every warm-start removal); the initial factorisation of equality rows and of the
// warm-start set is not counted. The iteration cap is honoured exactly.
//
// Allocation: a DualActiveSetSolver owns every buffer. After one solve of a given size,
// solve_into() with a QpResult that has already held a result of that size allocates nothing
// (tested with Eigen's EIGEN_RUNTIME_NO_MALLOC and a counting operator new). solve() returns a
// fresh QpResult, so it allocates the result's vectors.
//
// Exceptions: none escape. Every public member is noexcept and catches internally (memory
// exhaustion is reported as NumericalFailure).
//
// References:
//   D. Goldfarb, A. Idnani, "A numerically stable dual method for solving strictly convex
//   quadratic programs", Mathematical Programming 27 (1983) 1-33.
//   M. J. D. Powell, "On the quadratic programming algorithm of Goldfarb and Idnani",
//   Mathematical Programming Study 25 (1985) 46-61 (the stability of the factored updates).
//   J. W. Daniel, W. B. Gragg, L. Kaufman, G. W. Stewart, "Reorthogonalization and stable
//   algorithms for updating the Gram-Schmidt QR factorization", Math. Comp. 30 (1976) 772-795.
#pragma once

#include "topocoords/qp.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Jacobi>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <new>
#include <type_traits>
#include <vector>

namespace topocoords {

template <class Scalar_>
class DualActiveSetSolver {
  static_assert(std::is_floating_point<Scalar_>::value,
                "DualActiveSetSolver needs float, double or long double (differentiate a QP "
                "through its KKT system, not through the active-set iteration)");

 public:
  using Scalar = Scalar_;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Index = Eigen::Index;
  using Problem = QpProblem<Scalar>;
  using Settings = QpSettings<Scalar>;
  using Result = QpResult<Scalar>;

  /// Solves `problem` from scratch.
  Result solve(const Problem& problem, const Settings& settings = Settings()) noexcept {
    Result result;
    solve_into(problem, settings, result, QpStart::Cold);
    return result;
  }

  /// Solves `problem` warm-started from the active set of `warm` (a result for a problem of the
  /// same sizes; entries that do not fit the problem are ignored).
  Result solve(const Problem& problem, const Settings& settings, const Result& warm) noexcept {
    Result result;
    try {
      result.active_set = warm.active_set;
    } catch (...) {
      result.active_set.clear();
    }
    solve_into(problem, settings, result, QpStart::Warm);
    return result;
  }

  /// Solves into `result`, reusing its storage. With start == QpStart::Warm the active set
  /// already in `result` (typically the previous frame's answer) seeds the solve.
  QpStatus solve_into(const Problem& problem, const Settings& settings, Result& result,
                      QpStart start = QpStart::Cold) noexcept {
    try {
      return run(problem, settings, result, start);
    } catch (...) {
      // std::bad_alloc from a buffer, or anything thrown by a user's Eigen configuration.
      try {
        fail(result, QpStatus::NumericalFailure);
      } catch (...) {
        result.status = QpStatus::NumericalFailure;
      }
      return result.status;
    }
  }

 private:
  enum RowType : unsigned char { kIgnored = 0, kInequality = 1, kEquality = 2 };

  // ----- problem description for the current solve -----
  const Problem* p_ = nullptr;
  Index n_ = 0, me_ = 0, mi_ = 0, nb_ = 0, m_ = 0;  // m_ = me_ + mi_ + nb_ constraint ids
  // Rows of C with l = -inf and u = +inf are left out before anything reads them: mi_ counts
  // the live rows, live_[k] is the row of C behind inequality k, pos_[i] the inverse (-1: left
  // out), mc_ = C.rows(). Buffers are sized for mc_ so a changing live count never allocates.
  Index mc_ = 0;
  std::vector<Index> live_, pos_;
  Vector zl_;
  bool dense_ = true;
  Scalar eps_ = std::numeric_limits<Scalar>::epsilon();
  Scalar feas_tol_ = 0, dep_tol_ = 0;
  int max_iterations_ = 0;
  int iterations_ = 0;

  // per constraint id: [0, me) rows of A, [me, me + mi) rows of C, then bounds
  Vector lo_, hi_, norm_;
  std::vector<unsigned char> type_;
  std::vector<signed char> active_;  // 0 inactive, +1 / -1: active with normal +row / -row

  // active set, in order of addition: F^-1 N = Q R, N(:, k) = sign_k * row(id_k)
  std::vector<Index> act_id_;
  Vector act_sign_, act_rhs_, mult_;  // n+ ' x >= rhs (or ==), GI multipliers u_k
  Index q_ = 0;
  Matrix Q_, R_;

  // factor of H
  Matrix L_;                 // dense: lower triangle holds the Cholesky factor
  Vector dis_;               // low rank: d^-1/2
  Matrix V_, S_, B_;         // low rank: V (n x k), S (k x k), B = I + S S' -> Ls (lower)
  Index rank_ = 0;

  // work vectors
  Vector x_, x0_, w_, wp_, zdir_, c_, c2_, r_, tn_, tk_, tk2_;

  // row screening: cx_(i) = c_i'x at the moment the path length of x was cx_drift_(i); since
  // then |c_i'x - cx_(i)| <= |c_i| (drift_ - cx_drift_(i)) (Cauchy–Schwarz along the path), so
  // a row is evaluated again only when that ball reaches one of its bounds.
  Matrix Ct_;  // C' (n x mi)
  Vector cx_, cx_drift_;
  Scalar drift_ = 0;
  bool cx_stale_ = true;
  const std::vector<QpActiveConstraint>* warm_ = nullptr;  // the caller's result.active_set

  static Scalar inf() { return std::numeric_limits<Scalar>::infinity(); }
  static Scalar nan() { return std::numeric_limits<Scalar>::quiet_NaN(); }

  /// Every |entry| <= sqrt(max()) (an empty matrix passes; NaN fails).
  template <class Derived>
  static bool within_range(const Eigen::DenseBase<Derived>& m) {
    using std::sqrt;
    const Scalar limit = sqrt(std::numeric_limits<Scalar>::max());
    // max of |v| and the limit comparison: a NaN entry compares false (max propagates it
    // through the reduction's comparisons only unreliably, so test it explicitly).
    if (m.size() == 0) return true;
    const Scalar largest = m.derived().array().abs().maxCoeff();
    return largest <= limit && !m.derived().hasNaN();
  }

  // Vectorised: x * 0 is NaN exactly when x is NaN or infinite.
  template <class Derived>
  static bool all_finite(const Eigen::DenseBase<Derived>& m) {
    return m.size() == 0 || !std::isnan((m.derived().array() * Scalar(0)).sum());
  }
  template <class Derived>
  static bool any_nan(const Eigen::DenseBase<Derived>& m) {
    return m.size() != 0 && m.hasNaN();
  }

  // ----- result filling -----
  void size_result(Result& r) const {
    r.x.resize(n_);
    r.y.resize(me_);
    r.z.resize(mc_);
    r.z_bounds.resize(nb_);
  }

  void fail(Result& r, QpStatus status) {
    r.status = status;
    r.iterations = iterations_;
    if (p_ == nullptr) return;
    const Problem& p = *p_;
    r.x.resize(p.g.size());
    r.x.setConstant(nan());
    r.y.resize(p.A.rows());
    r.y.setConstant(nan());
    r.z.resize(p.C.rows());
    r.z.setConstant(nan());
    r.z_bounds.resize(p.has_bounds() ? p.g.size() : 0);
    r.z_bounds.setConstant(nan());
    r.active_set.clear();
    r.objective = nan();
  }

  // c_id' x for constraint id (the row itself, without the active sign)
  Scalar row_value(Index id, const Vector& x) const {
    if (id < me_) return p_->A.row(id).dot(x);
    if (id < me_ + mi_) return Ct_.col(id - me_).dot(x);
    return x(id - me_ - mi_);
  }

  void load_normal(Index id, Scalar sign, Vector& v) const {
    if (id < me_) {
      v = sign * p_->A.row(id).transpose();
    } else if (id < me_ + mi_) {
      v = sign * Ct_.col(id - me_);
    } else {
      v.setZero();
      v(id - me_ - mi_) = sign;
    }
  }

  // v <- F^-1 v  or  v <- F^-T v
  void apply_factor_inverse(Vector& v, bool transposed) {
    if (dense_) {
      if (!transposed)
        L_.template triangularView<Eigen::Lower>().solveInPlace(v);
      else
        L_.template triangularView<Eigen::Lower>().adjoint().solveInPlace(v);
      return;
    }
    if (!transposed) v.array() *= dis_.array();
    if (rank_ > 0) {
      auto t = tk_.head(rank_);
      auto t2 = tk2_.head(rank_);
      t.noalias() = V_.leftCols(rank_).transpose() * v;
      t2 = t;
      if (!transposed)
        B_.topLeftCorner(rank_, rank_).template triangularView<Eigen::Lower>().solveInPlace(t2);
      else
        B_.topLeftCorner(rank_, rank_).template triangularView<Eigen::Lower>().adjoint().solveInPlace(t2);
      t2 -= t;
      v.noalias() += V_.leftCols(rank_) * t2;
    }
    if (transposed) v.array() *= dis_.array();
  }

  // w <- F^-1 (sign * row(id))
  void factor_inverse_normal(Index id, Scalar sign, Vector& w) {
    if (dense_ && id >= me_ + mi_) {
      const Index i = id - me_ - mi_;
      w.setZero();
      w(i) = sign;
      L_.bottomRightCorner(n_ - i, n_ - i).template triangularView<Eigen::Lower>().solveInPlace(w.tail(n_ - i));
      return;
    }
    load_normal(id, sign, w);
    apply_factor_inverse(w, false);
  }

  // Gram–Schmidt of v against the first q columns of Qb, twice (thrice when the second pass
  // still cancels more than half). Coefficients into c (size >= q). Returns |v_perp|; sets
  // in_span when the passes show v to lie in the span to working precision.
  template <class Basis, class Coef, class Coef2>
  static Scalar orthogonalize(const Basis& Qb, Index q, Vector& v, Coef&& c, Coef2&& c2, bool& in_span) {
    in_span = false;
    if (q == 0) {
      return v.norm();
    }
    auto Qq = Qb.leftCols(q);
    auto cq = c.head(q);
    auto c2q = c2.head(q);
    cq.noalias() = Qq.transpose() * v;
    v.noalias() -= Qq * cq;
    Scalar previous = v.norm();
    for (int pass = 0; pass < 2; ++pass) {
      c2q.noalias() = Qq.transpose() * v;
      v.noalias() -= Qq * c2q;
      cq += c2q;
      const Scalar now = v.norm();
      if (now >= Scalar(0.5) * previous) return now;
      previous = now;
    }
    in_span = true;
    return previous;
  }

  // ----- set-up -----
  QpStatus validate(const Settings& s) {
    const Problem& p = *p_;
    const Index n = p.g.size();
    n_ = n;
    me_ = p.A.rows();
    mc_ = p.C.rows();
    mi_ = mc_;
    nb_ = p.has_bounds() ? n : 0;
    m_ = me_ + mi_ + nb_;
    auto cols_ok = [n](const Matrix& M) { return M.cols() == n || (M.rows() == 0 && M.cols() == 0); };
    if (p.hessian_form == QpHessianForm::Dense) {
      if (p.H.rows() != n || p.H.cols() != n) return QpStatus::InvalidInput;
    } else {
      if (p.d.size() != n || !cols_ok(p.J)) return QpStatus::InvalidInput;
    }
    if (!cols_ok(p.A) || p.b.size() != me_) return QpStatus::InvalidInput;
    if (!cols_ok(p.C) || p.l.size() != mi_ || p.u.size() != mi_) return QpStatus::InvalidInput;
    if (p.lb.size() != 0 && p.lb.size() != n) return QpStatus::InvalidInput;
    if (p.ub.size() != 0 && p.ub.size() != n) return QpStatus::InvalidInput;
    if (!(s.feasibility_tolerance >= 0) || !(s.dependency_tolerance >= 0) ||
        !(s.symmetry_tolerance >= 0) || !(s.verification_tolerance >= 0))
      return QpStatus::InvalidInput;

    if (any_nan(p.l) || any_nan(p.u) || any_nan(p.lb) || any_nan(p.ub)) return QpStatus::InvalidInput;
    // The live rows of C (a row with l = -inf and u = +inf constrains nothing and is not read).
    live_.clear();
    live_.reserve(static_cast<std::size_t>(mc_));  // once: the live count varies frame to frame
    pos_.assign(static_cast<std::size_t>(mc_), Index(-1));
    for (Index i = 0; i < mc_; ++i) {
      if (p.l(i) == -inf() && p.u(i) == inf()) continue;
      pos_[static_cast<std::size_t>(i)] = static_cast<Index>(live_.size());
      live_.push_back(i);
    }
    mi_ = static_cast<Index>(live_.size());
    m_ = me_ + mi_ + nb_;
    if (!all_finite(p.g) || !all_finite(p.A) || !all_finite(p.b)) return QpStatus::InvalidInput;
    // Magnitudes beyond sqrt(max()) (1.3e154 in double): squares and products of the data would
    // overflow (dependency and feasibility tests included), so such a problem is rejected rather
    // than answered wrongly. Rescale it. (Found by fuzz_qp: a row 1e300 * x = 0 was accepted.)
    if (!within_range(p.g) || !within_range(p.A) || !within_range(p.b) ||
        !within_range(p.H) || !within_range(p.d) || !within_range(p.J))
      return QpStatus::InvalidInput;
    if (mi_ == mc_) {
      if (!all_finite(p.C) || !within_range(p.C)) return QpStatus::InvalidInput;
    } else {
      for (Index i : live_)
        if (!within_range(p.C.row(i))) return QpStatus::InvalidInput;  // NaN fails as well
    }
    if (p.hessian_form == QpHessianForm::Dense) {
      if (!all_finite(p.H)) return QpStatus::InvalidInput;
      if (n > 0) {
        const Scalar tol = s.symmetry_tolerance * p.H.cwiseAbs().maxCoeff();
        for (Index j = 0; j + 1 < n; ++j)
          if (!((p.H.col(j).tail(n - j - 1) - p.H.row(j).tail(n - j - 1).transpose()).cwiseAbs().maxCoeff() <= tol))
            return QpStatus::InvalidInput;
      }
    } else {
      if (!all_finite(p.d) || !all_finite(p.J)) return QpStatus::InvalidInput;
      for (Index i = 0; i < n; ++i)
        if (!(p.d(i) > 0)) return QpStatus::InvalidInput;
    }
    return QpStatus::Solved;
  }

  // Classifies every constraint; Infeasible for l > u, l = +inf, u = -inf, inconsistent zero rows.
  QpStatus classify() {
    const Problem& p = *p_;
    const Index capacity = me_ + mc_ + nb_;  // >= m_: no allocation when the live count changes
    lo_.resize(capacity);
    hi_.resize(capacity);
    norm_.resize(capacity);
    type_.reserve(static_cast<std::size_t>(capacity));
    active_.reserve(static_cast<std::size_t>(capacity));
    type_.resize(static_cast<std::size_t>(m_));
    active_.assign(static_cast<std::size_t>(m_), 0);
    if (me_ > 0) {
      lo_.head(me_) = p.b;
      hi_.head(me_) = p.b;
      norm_.head(me_) = p.A.rowwise().norm();
    }
    if (mi_ > 0) {
      // C' of the live rows, contiguous: scans, row products, normals
      if (mi_ == mc_) {
        lo_.segment(me_, mi_) = p.l;
        hi_.segment(me_, mi_) = p.u;
        Ct_ = p.C.transpose();
      } else {
        Ct_.resize(n_, mc_);
        for (Index k = 0; k < mi_; ++k) {
          const Index i = live_[static_cast<std::size_t>(k)];
          lo_(me_ + k) = p.l(i);
          hi_(me_ + k) = p.u(i);
          Ct_.col(k) = p.C.row(i).transpose();
        }
      }
      norm_.segment(me_, mi_) = Ct_.leftCols(mi_).colwise().norm().transpose();
    }
    if (nb_ > 0) {
      if (p.lb.size() != 0) lo_.segment(me_ + mi_, nb_) = p.lb;
      else lo_.segment(me_ + mi_, nb_).setConstant(-inf());
      if (p.ub.size() != 0) hi_.segment(me_ + mi_, nb_) = p.ub;
      else hi_.segment(me_ + mi_, nb_).setConstant(inf());
      norm_.segment(me_ + mi_, nb_).setOnes();
    }
    for (Index id = 0; id < m_; ++id) {
      const Scalar lo = lo_(id), hi = hi_(id);
      auto& t = type_[static_cast<std::size_t>(id)];
      if (lo > hi || lo == inf() || hi == -inf()) return QpStatus::Infeasible;
      if (norm_(id) == 0) {  // 0 in [lo, hi] up to the tolerance, else no x satisfies the row
        if (lo > feas_tol_ || hi < -feas_tol_) return QpStatus::Infeasible;
        t = kIgnored;
      } else if (lo == hi) {
        t = kEquality;
      } else if (lo == -inf() && hi == inf()) {
        t = kIgnored;
      } else {
        t = kInequality;
      }
    }
    return QpStatus::Solved;
  }

  // Lower triangle of J'J (J k x n) into G, by tiles small enough that Eigen's product kernel
  // keeps its packing buffers on the stack (no heap allocation) and without the upper half.
  static void gram_lower(const Matrix& J, Matrix& G) {
    const Index n = J.cols(), k = J.rows();
    constexpr Index tile = 64, depth = 128;
    for (Index j = 0; j < n; j += tile) {
      const Index bj = std::min(tile, n - j);
      for (Index i = j; i < n; i += tile) {
        const Index bi = std::min(tile, n - i);
        auto block = G.block(i, j, bi, bj);
        block.setZero();
        for (Index d = 0; d < k; d += depth) {
          const Index bd = std::min(depth, k - d);
          block.noalias() += J.block(d, i, bd, bi).transpose() * J.block(d, j, bd, bj);
        }
      }
    }
  }

  QpStatus factorize() {
    const Problem& p = *p_;
    const Index n = n_;
    const Index k = p.hessian_form == QpHessianForm::Dense ? 0 : p.J.rows();
    dense_ = p.hessian_form == QpHessianForm::Dense || 3 * k > n;
    if (n == 0) return QpStatus::Solved;
    if (dense_) {
      if (p.hessian_form == QpHessianForm::Dense) {
        L_ = p.H;
      } else {
        L_.resize(n, n);
        gram_lower(p.J, L_);
        L_.diagonal() += p.d;
      }
      const Scalar max_diag = L_.diagonal().maxCoeff();
      Eigen::Ref<Matrix> ref(L_);
      Eigen::LLT<Eigen::Ref<Matrix>, Eigen::Lower> llt(ref);
      if (llt.info() != Eigen::Success) return QpStatus::NumericalFailure;
      const Scalar min_pivot = L_.diagonal().minCoeff();
      // Refuse H that is singular to working precision: lambda_min(H) <= n eps max_ii H_ii.
      // The pivots bound lambda_min from above only loosely (min pivot^2 >= lambda_min), so two
      // steps of inverse iteration v <- H^-1 v / |H^-1 v| (four triangular solves, O(n^2))
      // estimate it: 1 / |H^-1 v| >= lambda_min for unit v, so the test never refuses an H that
      // passes it exactly, and it catches the near-singular H whose pivots look harmless (a fuzz
      // finding: eigenvalues 3e-15 .. 258 with pivots >= 1e-6 gave a wrong Solved).
      const Scalar floor = Scalar(n) * eps_ * max_diag;
      if (!(min_pivot * min_pivot > floor)) return QpStatus::NumericalFailure;
      for (Index i = 0; i < n; ++i)
        w_(i) = (i % 2 == 0 ? Scalar(1) : Scalar(-1)) * (Scalar(1) + Scalar(i) / Scalar(n));
      w_ /= w_.norm();
      Scalar inverse_norm = 0;
      for (int it = 0; it < 2; ++it) {
        apply_factor_inverse(w_, false);
        apply_factor_inverse(w_, true);
        inverse_norm = w_.norm();
        if (!(inverse_norm < std::numeric_limits<Scalar>::infinity() && inverse_norm > 0))
          return QpStatus::NumericalFailure;
        w_ /= inverse_norm;
      }
      if (!(Scalar(1) / inverse_norm > floor)) return QpStatus::NumericalFailure;
      return QpStatus::Solved;
    }
    // H = D + J'J = D^1/2 (I + K'K) D^1/2, K = J D^-1/2, K' = V S
    dis_ = p.d.cwiseSqrt().cwiseInverse();
    V_.resize(n, k);
    S_.resize(k, k);
    S_.setZero();
    B_.resize(k, k);
    tk_.resize(k);
    tk2_.resize(k);
    tn_.resize(n);
    rank_ = 0;
    for (Index j = 0; j < k; ++j) {
      tn_ = p.J.row(j).transpose().cwiseProduct(dis_);
      const Scalar norm0 = tn_.norm();
      if (norm0 == 0) continue;
      bool in_span = false;
      const Scalar nrm = orthogonalize(V_, rank_, tn_, S_.col(j), tk_, in_span);
      if (!in_span && nrm > Scalar(16) * eps_ * norm0) {
        V_.col(rank_) = tn_ / nrm;
        S_(rank_, j) = nrm;
        ++rank_;
      }
    }
    if (rank_ > 0) {
      auto Bq = B_.topLeftCorner(rank_, rank_);
      Bq.noalias() = S_.topRows(rank_) * S_.topRows(rank_).transpose();
      Bq.diagonal().array() += Scalar(1);
      Eigen::Ref<Matrix> ref(Bq);
      Eigen::LLT<Eigen::Ref<Matrix>, Eigen::Lower> llt(ref);
      if (llt.info() != Eigen::Success) return QpStatus::NumericalFailure;
    }
    return QpStatus::Solved;
  }

  void allocate_work() {
    const Index n = n_;
    Q_.resize(n, n);
    R_.resize(n, n);
    x_.resize(n);
    x0_.resize(n);
    w_.resize(n);
    wp_.resize(n);
    zdir_.resize(n);
    c_.resize(n);
    c2_.resize(n);
    r_.resize(n);
    tn_.resize(n);
    act_sign_.resize(n);
    act_rhs_.resize(n);
    mult_.resize(n);
    act_id_.resize(static_cast<std::size_t>(n));
    cx_.resize(mc_);
    cx_drift_.resize(mc_);
    zl_.resize(mc_);
    drift_ = 0;
    cx_stale_ = true;
    q_ = 0;
  }

  // ----- active-set updates -----
  void push_active(Index id, Scalar sign, Scalar rhs, Scalar multiplier, Scalar rho) {
    Q_.col(q_) = wp_ / rho;
    R_.col(q_).head(q_) = c_.head(q_);
    R_(q_, q_) = rho;
    act_id_[static_cast<std::size_t>(q_)] = id;
    act_sign_(q_) = sign;
    act_rhs_(q_) = rhs;
    mult_(q_) = multiplier;
    active_[static_cast<std::size_t>(id)] = static_cast<signed char>(sign > 0 ? 1 : -1);
    ++q_;
  }

  void drop_active(Index k) {
    active_[static_cast<std::size_t>(act_id_[static_cast<std::size_t>(k)])] = 0;
    for (Index j = k; j + 1 < q_; ++j) {
      R_.col(j).head(j + 2) = R_.col(j + 1).head(j + 2);
      act_id_[static_cast<std::size_t>(j)] = act_id_[static_cast<std::size_t>(j + 1)];
      act_sign_(j) = act_sign_(j + 1);
      act_rhs_(j) = act_rhs_(j + 1);
      mult_(j) = mult_(j + 1);
    }
    for (Index j = k; j + 1 < q_; ++j) {
      Eigen::JacobiRotation<Scalar> G;
      G.makeGivens(R_(j, j), R_(j + 1, j));
      R_.middleCols(j, q_ - 1 - j).applyOnTheLeft(j, j + 1, G.adjoint());
      R_(j + 1, j) = 0;
      Q_.leftCols(q_).applyOnTheRight(j, j + 1, G);
    }
    --q_;
  }

  bool is_inequality(Index k) const {
    return type_[static_cast<std::size_t>(act_id_[static_cast<std::size_t>(k)])] == kInequality;
  }

  void clamp_multipliers() {
    for (Index k = 0; k < q_; ++k)
      if (is_inequality(k) && mult_(k) < 0) mult_(k) = 0;
  }

  // r = R^-1 c
  void dual_direction() {
    if (q_ == 0) return;
    r_.head(q_) = c_.head(q_);
    R_.topLeftCorner(q_, q_).template triangularView<Eigen::Upper>().solveInPlace(r_.head(q_));
  }

  // x and multipliers of the minimiser on the current active set (warm start):
  // R'R u = rhs - N'x0,  x = x0 + F^-T Q R u.
  void recompute_on_active_set() {
    if (q_ == 0) {
      x_ = x0_;
      return;
    }
    for (Index k = 0; k < q_; ++k)
      c_(k) = act_rhs_(k) - act_sign_(k) * row_value(act_id_[static_cast<std::size_t>(k)], x0_);
    R_.topLeftCorner(q_, q_).template triangularView<Eigen::Upper>().adjoint().solveInPlace(c_.head(q_));
    mult_.head(q_) = c_.head(q_);
    R_.topLeftCorner(q_, q_).template triangularView<Eigen::Upper>().solveInPlace(mult_.head(q_));
    wp_.noalias() = Q_.leftCols(q_) * c_.head(q_);
    apply_factor_inverse(wp_, true);
    x_ = x0_ + wp_;
    cx_stale_ = true;
  }

  bool violation_exceeds(Scalar violation, Index id, Scalar bound) const {
    return violation > feas_tol_ * std::max(norm_(id), std::abs(bound));
  }

  // ----- phases -----
  QpStatus add_equalities() {
    for (Index id = 0; id < m_; ++id) {
      if (type_[static_cast<std::size_t>(id)] != kEquality) continue;
      const Scalar beta = lo_(id);
      const Scalar residual = row_value(id, x_) - beta;
      const Scalar sign = residual > 0 ? Scalar(-1) : Scalar(1);
      factor_inverse_normal(id, sign, w_);
      const Scalar wnorm = w_.norm();
      wp_ = w_;
      bool in_span = false;
      const Scalar rho = orthogonalize(Q_, q_, wp_, c_, c2_, in_span);
      if (!std::isfinite(rho)) return QpStatus::NumericalFailure;
      if (in_span || !(rho > dep_tol_ * wnorm)) {
        if (violation_exceeds(std::abs(residual), id, beta)) return QpStatus::Infeasible;
        continue;  // dependent and consistent: redundant, multiplier 0
      }
      dual_direction();
      const Scalar t = std::abs(residual) / (rho * rho);
      zdir_ = wp_;
      apply_factor_inverse(zdir_, true);
      x_.noalias() += t * zdir_;
      if (q_ > 0) mult_.head(q_).noalias() -= t * r_.head(q_);
      push_active(id, sign, sign * beta, t, rho);
    }
    return QpStatus::Solved;
  }

  void add_warm_start() {
    Index added = 0;
    for (const QpActiveConstraint& a : *warm_) {
      if (q_ >= n_) break;
      Index id = -1;
      if (a.kind == QpConstraintKind::Inequality && a.index >= 0 && a.index < mc_ &&
          pos_[static_cast<std::size_t>(a.index)] >= 0)
        id = me_ + pos_[static_cast<std::size_t>(a.index)];
      if (a.kind == QpConstraintKind::Bound && a.index >= 0 && a.index < nb_) id = me_ + mi_ + a.index;
      if (id < 0 || type_[static_cast<std::size_t>(id)] != kInequality ||
          active_[static_cast<std::size_t>(id)] != 0)
        continue;
      Scalar sign = 0, rhs = 0;
      if (a.side == QpSide::Lower && lo_(id) > -inf()) {
        sign = 1;
        rhs = lo_(id);
      } else if (a.side == QpSide::Upper && hi_(id) < inf()) {
        sign = -1;
        rhs = -hi_(id);
      } else {
        continue;
      }
      factor_inverse_normal(id, sign, w_);
      const Scalar wnorm = w_.norm();
      wp_ = w_;
      bool in_span = false;
      const Scalar rho = orthogonalize(Q_, q_, wp_, c_, c2_, in_span);
      if (!std::isfinite(rho) || in_span || !(rho > dep_tol_ * wnorm)) continue;
      push_active(id, sign, rhs, 0, rho);
      ++added;
    }
    if (added == 0) return;
    recompute_on_active_set();
  }

  // Removes warm-start inequalities with negative multipliers, most negative first.
  QpStatus restore_dual_feasibility() {
    for (;;) {
      Index worst = -1;
      Scalar most = 0;
      for (Index k = 0; k < q_; ++k)
        if (is_inequality(k) && mult_(k) < most) {
          most = mult_(k);
          worst = k;
        }
      if (worst < 0) return QpStatus::Solved;
      if (iterations_ >= max_iterations_) return QpStatus::MaxIterations;
      drop_active(worst);
      ++iterations_;
      recompute_on_active_set();
    }
  }

  // The most violated inactive inequality (largest violation / |row|), lowest id on ties.
  bool pick_violated(Index& id_out, Scalar& sign_out) {
    if (mi_ > 0) {
      if (!cx_stale_) {  // screen: which rows can have moved past a bound since evaluated?
        Index candidates = 0;
        for (Index i = 0; i < mi_; ++i) {
          const Index id = me_ + i;
          if (type_[static_cast<std::size_t>(id)] != kInequality || active_[static_cast<std::size_t>(id)] != 0) continue;
          const Scalar radius = norm_(id) * (drift_ - cx_drift_(i));
          if (cx_(i) - radius < lo_(id) || cx_(i) + radius > hi_(id)) ++candidates;
        }
        if (4 * candidates > mi_) cx_stale_ = true;  // a product is cheaper than many row dots
        else {
          for (Index i = 0; i < mi_; ++i) {
            const Index id = me_ + i;
            if (type_[static_cast<std::size_t>(id)] != kInequality || active_[static_cast<std::size_t>(id)] != 0) continue;
            const Scalar radius = norm_(id) * (drift_ - cx_drift_(i));
            if (cx_(i) - radius < lo_(id) || cx_(i) + radius > hi_(id)) {
              cx_(i) = Ct_.col(i).dot(x_);
              cx_drift_(i) = drift_;
            }
          }
        }
      }
      if (cx_stale_) {
        cx_.head(mi_).noalias() = Ct_.leftCols(mi_).transpose() * x_;
        cx_drift_.head(mi_).setConstant(drift_);
        cx_stale_ = false;
      }
    }
    Scalar best = 0;
    id_out = -1;
    auto consider = [&](Index id, Scalar value) {
      if (type_[static_cast<std::size_t>(id)] != kInequality || active_[static_cast<std::size_t>(id)] != 0) return;
      const Scalar below = lo_(id) - value;
      const Scalar above = value - hi_(id);
      if (below > 0 && violation_exceeds(below, id, lo_(id))) {
        const Scalar score = below / norm_(id);
        if (score > best) {
          best = score;
          id_out = id;
          sign_out = 1;
        }
      } else if (above > 0 && violation_exceeds(above, id, hi_(id))) {
        const Scalar score = above / norm_(id);
        if (score > best) {
          best = score;
          id_out = id;
          sign_out = -1;
        }
      }
    };
    for (Index i = 0; i < mi_; ++i) consider(me_ + i, cx_(i));
    for (Index i = 0; i < nb_; ++i) consider(me_ + mi_ + i, x_(i));
    return id_out >= 0;
  }

  QpStatus dual_iteration() {
    for (;;) {
      Index p = -1;
      Scalar sign = 1;
      if (!x_.allFinite()) return QpStatus::NumericalFailure;
      if (!pick_violated(p, sign)) return QpStatus::Solved;
      if (iterations_ >= max_iterations_) return QpStatus::MaxIterations;
      const Scalar rhs = sign > 0 ? lo_(p) : -hi_(p);
      factor_inverse_normal(p, sign, w_);
      const Scalar wnorm = w_.norm();
      Scalar up = 0;  // multiplier of p, grown along the steps
      for (;;) {
        wp_ = w_;
        bool in_span = false;
        const Scalar rho = orthogonalize(Q_, q_, wp_, c_, c2_, in_span);
        if (!std::isfinite(rho)) return QpStatus::NumericalFailure;
        const bool dependent = in_span || !(rho > dep_tol_ * wnorm);
        dual_direction();
        // partial step: the active inequality whose multiplier reaches zero first
        Index drop = -1;
        Scalar t1 = inf();
        for (Index k = 0; k < q_; ++k) {
          if (!is_inequality(k) || !(r_(k) > 0)) continue;
          const Scalar ratio = mult_(k) / r_(k);
          if (ratio < t1) {
            t1 = ratio;
            drop = k;
          }
        }
        if (dependent) {
          if (drop < 0) return QpStatus::Infeasible;
          mult_.head(q_).noalias() -= t1 * r_.head(q_);
          up += t1;
          mult_(drop) = 0;
          clamp_multipliers();
          drop_active(drop);
          ++iterations_;
          if (iterations_ >= max_iterations_) return QpStatus::MaxIterations;
          continue;
        }
        const Scalar s = sign * row_value(p, x_) - rhs;  // < 0 while p is violated
        const Scalar t2 = std::max(Scalar(0), -s / (rho * rho));
        if (!std::isfinite(t2)) return QpStatus::NumericalFailure;
        zdir_ = wp_;
        apply_factor_inverse(zdir_, true);
        const Scalar t = std::min(t1, t2);
        x_.noalias() += t * zdir_;
        drift_ += t * zdir_.norm() * (Scalar(1) + Scalar(8) * eps_);  // rounding margin
        if (q_ > 0) mult_.head(q_).noalias() -= t * r_.head(q_);
        up += t;
        ++iterations_;
        if (t2 <= t1) {
          clamp_multipliers();
          push_active(p, sign, rhs, up, rho);
          break;
        }
        mult_(drop) = 0;
        clamp_multipliers();
        drop_active(drop);
        if (iterations_ >= max_iterations_) return QpStatus::MaxIterations;
      }
    }
  }

  // Scalar objective 1/2 x'Hx + g'x, with H x left in zdir_.
  Scalar objective_and_hx() {
    const Problem& p = *p_;
    if (p.hessian_form == QpHessianForm::Dense) {
      zdir_.noalias() = p.H * x_;
    } else {
      zdir_ = p.d.cwiseProduct(x_);
      if (p.J.rows() > 0) {
        tk_.resize(p.J.rows());
        tk_.noalias() = p.J * x_;
        zdir_.noalias() += p.J.transpose() * tk_;
      }
    }
    return Scalar(0.5) * x_.dot(zdir_) + p.g.dot(x_);
  }

  void write_result(Result& r, QpStatus status) {
    size_result(r);
    r.status = status;
    r.iterations = iterations_;
    r.x = x_;
    r.y.setZero();
    r.z.setZero();
    r.z_bounds.setZero();
    r.active_set.clear();
    if (r.active_set.capacity() < static_cast<std::size_t>(n_)) r.active_set.reserve(static_cast<std::size_t>(n_));
    for (Index k = 0; k < q_; ++k) {
      const Index id = act_id_[static_cast<std::size_t>(k)];
      const Scalar value = -act_sign_(k) * mult_(k);  // H x + g + A'y + C'z + z_bounds = 0
      QpActiveConstraint a;
      a.side = type_[static_cast<std::size_t>(id)] == kEquality ? QpSide::Equal
               : act_sign_(k) > 0                                  ? QpSide::Lower
                                                                   : QpSide::Upper;
      if (id < me_) {
        a.kind = QpConstraintKind::Equality;
        a.index = id;
        r.y(id) = value;
      } else if (id < me_ + mi_) {
        a.kind = QpConstraintKind::Inequality;
        a.index = live_[static_cast<std::size_t>(id - me_)];
        r.z(a.index) = value;
      } else {
        a.kind = QpConstraintKind::Bound;
        a.index = id - me_ - mi_;
        r.z_bounds(a.index) = value;
      }
      r.active_set.push_back(a);
    }
    r.objective = objective_and_hx();
  }

  // KKT check of a Solved result (zdir_ holds H x): stationarity and the active rows.
  bool verify(const Result& r, const Settings& s) {
    const Problem& p = *p_;
    Scalar scale = std::max(zdir_.template lpNorm<Eigen::Infinity>(), p.g.template lpNorm<Eigen::Infinity>());
    wp_ = zdir_ + p.g;
    if (me_ > 0) {
      w_.noalias() = p.A.transpose() * r.y;
      scale = std::max(scale, w_.template lpNorm<Eigen::Infinity>());
      wp_ += w_;
    }
    if (mi_ > 0) {
      for (Index k = 0; k < mi_; ++k) zl_(k) = r.z(live_[static_cast<std::size_t>(k)]);
      w_.noalias() = Ct_.leftCols(mi_) * zl_.head(mi_);
      scale = std::max(scale, w_.template lpNorm<Eigen::Infinity>());
      wp_ += w_;
    }
    if (nb_ > 0) {
      scale = std::max(scale, r.z_bounds.template lpNorm<Eigen::Infinity>());
      wp_ += r.z_bounds;
    }
    if (!(wp_.template lpNorm<Eigen::Infinity>() <= s.verification_tolerance * scale)) return false;
    const Scalar xnorm = x_.template lpNorm<Eigen::Infinity>();
    for (Index k = 0; k < q_; ++k) {
      const Index id = act_id_[static_cast<std::size_t>(k)];
      const Scalar value = act_sign_(k) * row_value(id, x_);
      const Scalar slack = std::abs(value - act_rhs_(k));
      if (!(slack <= s.verification_tolerance * std::max(norm_(id) * std::max(Scalar(1), xnorm), std::abs(act_rhs_(k)))))
        return false;
      // Complementarity |z_k| slack_k against the scale of the stationarity terms: fails when
      // nearly dependent active rows carry huge cancelling multipliers on an ill-conditioned H
      // (a fuzz finding: z ~ 1e15, slack 0.06, scale 5e8, cond(H) 1e15 -> NumericalFailure).
      if (!(std::abs(mult_(k)) * slack <= s.verification_tolerance * scale * std::max(Scalar(1), xnorm)))
        return false;
    }
    return true;
  }

  QpStatus run(const Problem& problem, const Settings& settings, Result& result, QpStart start) {
    p_ = &problem;
    iterations_ = 0;
    q_ = 0;
    // read in place: `result` is written only at the end
    warm_ = start == QpStart::Warm ? &result.active_set : nullptr;
    QpStatus status = validate(settings);
    if (status != QpStatus::Solved) {
      fail(result, status);
      return status;
    }
    feas_tol_ = settings.feasibility_tolerance;
    dep_tol_ = settings.dependency_tolerance;
    {
      const Index automatic = std::max<Index>(50, 5 * (n_ + m_));
      const Index cap = settings.max_iterations >= 0 ? Index(settings.max_iterations) : automatic;
      max_iterations_ = static_cast<int>(std::min<Index>(cap, std::numeric_limits<int>::max()));
    }
    allocate_work();
    status = classify();
    if (status == QpStatus::Solved) status = factorize();
    if (status == QpStatus::NumericalFailure) {
      fail(result, status);
      return status;
    }
    if (status == QpStatus::Infeasible) {
      // no iterate: x is the unconstrained minimiser when H factorised, else NaN
      x_.setConstant(nan());
      if (factorize() == QpStatus::Solved && n_ > 0) {
        x0_ = -problem.g;
        apply_factor_inverse(x0_, false);
        apply_factor_inverse(x0_, true);
        x_ = x0_;
      }
      write_result(result, status);
      return status;
    }
    if (n_ > 0) {
      x0_ = -problem.g;
      apply_factor_inverse(x0_, false);
      apply_factor_inverse(x0_, true);
    }
    x_ = x0_;
    status = add_equalities();
    if (status == QpStatus::Solved && warm_ != nullptr && !warm_->empty()) {
      add_warm_start();
      status = restore_dual_feasibility();
    }
    if (status == QpStatus::Solved) status = dual_iteration();
    if (status == QpStatus::NumericalFailure || !x_.allFinite() ||
        !mult_.head(q_).allFinite()) {
      fail(result, QpStatus::NumericalFailure);
      return result.status;
    }
    write_result(result, status);
    if (status == QpStatus::Solved && settings.verify_solution && !verify(result, settings)) {
      fail(result, QpStatus::NumericalFailure);
      return result.status;
    }
    return status;
  }
};

/// Solves `problem` with the built-in solver (a fresh DualActiveSetSolver; keep one around and
/// call solve_into() to solve many problems without allocating).
template <class Scalar>
QpResult<Scalar> solve_qp(const QpProblem<Scalar>& problem,
                          const QpSettings<Scalar>& settings = QpSettings<Scalar>()) noexcept {
  DualActiveSetSolver<Scalar> solver;
  return solver.solve(problem, settings);
}

}  // namespace topocoords
