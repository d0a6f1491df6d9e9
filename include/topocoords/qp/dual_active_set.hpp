// topocoords/qp/dual_active_set.hpp — the built-in QP solver: a dense dual active-set method of
// the Goldfarb–Idnani family (Goldfarb & Idnani 1983) for the QPs of topocoords/qp.hpp.
//
// From x0 = -H^-1 g it adds the most violated constraint p at a time, moving x along
// z = F^-T w_perp and the multipliers along r = R^-1 c, and drops an inequality whose
// multiplier reaches zero first (partial step). With H = F F' (qp/hessian_factor.hpp) the
// working set N is kept as F^-1 N = Q R (Q orthonormal, R upper triangular):
//   w = F^-1 n+,  c = Q'w,  w_perp = w - Q c,  full step t = -(n+'x - beta) / |w_perp|^2.
// The initial working set (equality rows, then a warm start's set) is factorised in one block,
// W = F^-1 N and R'R = W'W, with x and u from R'R u = beta - N'x0, x = x0 + F^-T W u; Q is formed
// only if the iteration has to move. Every Solved answer is checked against the KKT conditions.
// docs/qp.md ("Algorithm", "Factorisation") has the details, the statuses and the references.
#pragma once

#include "topocoords/detail/numeric.hpp"
#include "topocoords/qp.hpp"
#include "topocoords/qp/detail/gram_schmidt.hpp"
#include "topocoords/qp/detail/dense_kernels.hpp"
#include "topocoords/qp/detail/validation.hpp"
#include "topocoords/qp/hessian_factor.hpp"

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
  /// already in `result` (typically the previous frame's answer) seeds the solve; with
  /// QpStart::WarmSameMatrices (H, A and C unchanged since this solver's previous solve) the
  /// factor of H and of the previous answer's working set are kept too, when the seed is that
  /// working set (docs/qp.md, "Hot starts").
  /// (Defined after the class: not inline, so TOPOCOORDS_EXTERN_TEMPLATES can keep it out of a
  /// translation unit; see topocoords/instantiate.hpp.)
  QpStatus solve_into(const Problem& problem, const Settings& settings, Result& result,
                      QpStart start = QpStart::Cold) noexcept;

 private:
  // The classes of qp/detail/validation.hpp, the rules shared with the adapters.
  using ConstraintKind = detail::QpRowClass;
  static constexpr ConstraintKind kIgnored = ConstraintKind::Ignored;
  static constexpr ConstraintKind kInequality = ConstraintKind::Inequality;
  static constexpr ConstraintKind kEquality = ConstraintKind::Equality;

  // How the working set's factor is held: Orthonormal, F^-1 N = Q R with Q in basis_; Gram,
  // basis_ holds W = F^-1 N itself and R'R = W'W (the initial block, before any step).
  enum class WorkingSetForm { Orthonormal, Gram };

  // ----- the problem of the current solve -----
  const Problem* problem_ = nullptr;
  // n variables; constraint ids [0, me) rows of A, [me, me + mi) live rows of C, then nb bounds.
  Index n_ = 0, me_ = 0, mi_ = 0, nb_ = 0, num_constraints_ = 0;
  // Rows of C with l = -inf and u = +inf are left out before anything reads them: mi_ counts
  // the live rows, live_rows_[k] is the row of C behind inequality k, live_index_of_row_[i] the
  // inverse (-1: left out). Buffers are sized for all rows_of_c_ rows so that a changing live
  // count never allocates.
  Index rows_of_c_ = 0;
  std::vector<Index> live_rows_, live_index_of_row_;
  Scalar feasibility_tolerance_ = 0, dependency_tolerance_ = 0;
  int max_iterations_ = 0;
  int iterations_ = 0;

  // per constraint id
  Vector lower_, upper_, normal_norm_;
  std::vector<ConstraintKind> kind_;
  std::vector<signed char> active_side_;  // 0 inactive, +1 / -1: active with normal +row / -row
  // The scan for a violated constraint: value < scan_lower_ or value > scan_upper_ (the bounds
  // moved out by half the feasibility tolerance: a superset of violation_exceeds, filtered in
  // one vectorised pass), scan_exclusion_ 0 for an inactive inequality and -inf otherwise.
  Vector scan_lower_, scan_upper_, scan_exclusion_, scan_excess_, scan_score_;

  // the working set, in order of addition: column k of N is active_signs_(k) * row(active_ids_[k])
  std::vector<Index> active_ids_;
  Vector active_signs_, active_rhs_, multipliers_;  // n+'x >= rhs (== for equalities), GI's u
  Index active_count_ = 0;
  WorkingSetForm form_ = WorkingSetForm::Orthonormal;
  bool used_gram_form_ = false;
  Matrix basis_;       // Q (Orthonormal form) or W = F^-1 N (Gram form), n x active_count_
  Matrix triangle_;    // R, upper triangular: F^-1 N = Q R, R'R = N' H^-1 N
  Matrix gram_;        // W'W of the initial block (lower triangle, then its Cholesky factor)
  std::vector<Index> support_first_, support_end_;  // rows where each column of W can be nonzero

  detail::HessianFactor<Scalar> factor_;

  // iterates and work vectors
  Vector x_, unconstrained_x_;
  Vector transformed_normal_;   // w = F^-1 n+
  Vector normal_residual_;      // w_perp = w - Q Q'w
  Vector primal_direction_;     // z = F^-T w_perp; H x at the end
  Vector coefficients_, correction_;  // c = Q'w and the re-orthogonalisation's part of it
  Vector dual_direction_;       // r = R^-1 c
  Vector live_row_multipliers_;
  Vector gram_factor_times_x_;  // J x (DiagonalPlusGram), for the objective and H x
  Vector equality_row_values_;  // A x for the working set's rows of A

  // Row screening: row_values_(i) = c_i'x at the moment the path length of x was
  // row_value_path_length_(i); since then |c_i'x - row_values_(i)| <= |c_i| (path_length_ -
  // row_value_path_length_(i)) (Cauchy–Schwarz along the path), so a row is evaluated again only
  // when that ball reaches one of its bounds.
  Matrix row_normals_;  // C' of the live rows (n x mi), contiguous
  Vector row_values_, row_value_path_length_;
  Scalar path_length_ = 0;
  bool row_values_stale_ = true;
  const std::vector<QpActiveConstraint>* warm_set_ = nullptr;  // the caller's result.active_set

  // What a WarmSameMatrices start may reuse (kept_valid_: the previous solve ended Solved): the
  // factor of H in factor_, and basis_ / triangle_ (form kept_form_) of that solve's final
  // working set, kept_ids_ with kept_signs_ in order, with the sizes and live rows it had.
  bool kept_valid_ = false;
  bool reusing_ = false;  // this solve's first iterate() takes the kept working set
  Index kept_n_ = 0, kept_me_ = 0, kept_nb_ = 0, kept_count_ = 0;
  QpHessianForm kept_hessian_form_ = QpHessianForm::Dense;
  WorkingSetForm kept_form_ = WorkingSetForm::Orthonormal;
  std::vector<Index> kept_ids_, kept_live_rows_;
  Vector kept_signs_;

  static Scalar inf() { return std::numeric_limits<Scalar>::infinity(); }

  static std::size_t at(Index i) { return static_cast<std::size_t>(i); }

  // ----- result filling -----
  void size_result(Result& r) const {
    r.x.resize(n_);
    r.y.resize(me_);
    r.z.resize(rows_of_c_);
    r.z_bounds.resize(nb_);
  }

  void fail(Result& r, QpStatus status) {
    r.status = status;
    r.iterations = iterations_;
    if (problem_ == nullptr) return;
    const Problem& p = *problem_;
    const Scalar nan = detail::quiet_nan<Scalar>();
    r.x.resize(p.g.size());
    r.x.setConstant(nan);
    r.y.resize(p.A.rows());
    r.y.setConstant(nan);
    r.z.resize(p.C.rows());
    r.z.setConstant(nan);
    r.z_bounds.resize(p.has_bounds() ? p.g.size() : 0);
    r.z_bounds.setConstant(nan);
    r.active_set.clear();
    r.objective = nan;
  }

  // ----- constraint rows -----
  bool is_bound(Index id) const { return id >= me_ + mi_; }

  // c_id' x for constraint id (the row itself, without the active sign)
  template <class Derived>
  Scalar row_value(Index id, const Eigen::MatrixBase<Derived>& x) const {
    if (id < me_) return problem_->A.row(id).dot(x);
    if (id < me_ + mi_) return row_normals_.col(id - me_).dot(x);
    return x(id - me_ - mi_);
  }

  // v <- sign * row(id)
  template <class Target>
  void load_normal(Index id, Scalar sign, Target&& v) const {
    if (id < me_) {
      v = sign * problem_->A.row(id).transpose();
    } else if (id < me_ + mi_) {
      v = sign * row_normals_.col(id - me_);
    } else {
      v.setZero();
      v(id - me_ - mi_) = sign;
    }
  }

  // w <- F^-1 (sign * row(id))
  void transform_normal(Index id, Scalar sign, Vector& w) {
    if (is_bound(id)) {
      factor_.apply_inverse_to_unit(id - me_ - mi_, sign, w);
      return;
    }
    load_normal(id, sign, w);
    factor_.apply_inverse(w);
  }

  bool violation_exceeds(Scalar violation, Index id, Scalar bound) const {
    return violation > feasibility_tolerance_ * std::max(normal_norm_(id), std::abs(bound));
  }

  // ----- set-up -----
  QpStatus validate(const Settings& s) {
    const Problem& p = *problem_;
    const Index n = p.g.size();
    n_ = n;
    me_ = p.A.rows();
    rows_of_c_ = p.C.rows();
    mi_ = rows_of_c_;
    nb_ = p.has_bounds() ? n : 0;
    num_constraints_ = me_ + mi_ + nb_;
    // Shapes, tolerances, NaN, the data range (|entry| <= sqrt(max()), 1.3e154 in double:
    // beyond it squares and products overflow, dependency and feasibility tests included, so
    // such a problem is rejected rather than answered wrongly; found by fuzz_qp), symmetry, d > 0.
    const QpStatus valid = detail::qp_validate_data(p, s);
    if (valid != QpStatus::Solved) return valid;
    // The live rows of C, gathered transposed into row_normals_ (a row with l = -inf and
    // u = +inf constrains nothing and is not read), then checked in one contiguous pass.
    live_rows_.resize(at(rows_of_c_));  // first mi_ entries used
    live_index_of_row_.resize(at(rows_of_c_));
    {
      const Scalar* lower = p.l.data();
      const Scalar* upper = p.u.data();
      Index live = 0;
      for (Index i = 0; i < rows_of_c_; ++i) {
        const bool is_free = lower[i] == -inf() && upper[i] == inf();
        live_index_of_row_[at(i)] = is_free ? Index(-1) : live;
        live_rows_[at(live)] = i;
        live += is_free ? 0 : 1;
      }
      mi_ = live;
    }
    num_constraints_ = me_ + mi_ + nb_;
    if (mi_ == rows_of_c_) {
      if (!detail::qp_within_range(p.C)) return QpStatus::InvalidInput;
      row_normals_ = p.C.transpose();
    } else {
      row_normals_.resize(n_, rows_of_c_);
      for (Index k = 0; k < mi_; ++k) row_normals_.col(k) = p.C.row(live_rows_[at(k)]).transpose();
      if (!detail::qp_within_range(row_normals_.leftCols(mi_))) return QpStatus::InvalidInput;
    }
    return QpStatus::Solved;
  }

  // Classifies every constraint; Infeasible for l > u, l = +inf, u = -inf, inconsistent zero rows.
  QpStatus classify() {
    const Problem& p = *problem_;
    const Index capacity = me_ + rows_of_c_ + nb_;  // no allocation when the live count changes
    lower_.resize(capacity);
    upper_.resize(capacity);
    normal_norm_.resize(capacity);
    kind_.reserve(at(capacity));
    active_side_.reserve(at(capacity));
    kind_.resize(at(num_constraints_));
    active_side_.assign(at(num_constraints_), 0);
    if (me_ > 0) {
      lower_.head(me_) = p.b;
      upper_.head(me_) = p.b;
      normal_norm_.head(me_) = p.A.rowwise().norm();
    }
    if (mi_ > 0) {
      if (mi_ == rows_of_c_) {
        lower_.segment(me_, mi_) = p.l;
        upper_.segment(me_, mi_) = p.u;
      } else {
        for (Index k = 0; k < mi_; ++k) {
          lower_(me_ + k) = p.l(live_rows_[at(k)]);
          upper_(me_ + k) = p.u(live_rows_[at(k)]);
        }
      }
      normal_norm_.segment(me_, mi_) = row_normals_.leftCols(mi_).colwise().norm().transpose();
    }
    if (nb_ > 0) {
      if (p.lb.size() != 0) lower_.segment(me_ + mi_, nb_) = p.lb;
      else lower_.segment(me_ + mi_, nb_).setConstant(-inf());
      if (p.ub.size() != 0) upper_.segment(me_ + mi_, nb_) = p.ub;
      else upper_.segment(me_ + mi_, nb_).setConstant(inf());
      normal_norm_.segment(me_ + mi_, nb_).setOnes();
    }
    scan_lower_.resize(capacity);
    scan_upper_.resize(capacity);
    scan_exclusion_.resize(capacity);
    scan_excess_.resize(capacity);
    scan_score_.resize(capacity);
    for (Index id = 0; id < num_constraints_; ++id) {
      const Scalar lo = lower_(id), hi = upper_(id);
      const Scalar half = Scalar(0.5) * feasibility_tolerance_;
      scan_lower_(id) = lo == -inf() ? lo : lo - half * std::max(normal_norm_(id), std::abs(lo));
      scan_upper_(id) = hi == inf() ? hi : hi + half * std::max(normal_norm_(id), std::abs(hi));
      if (detail::qp_classify(lo, hi, normal_norm_(id), feasibility_tolerance_, kind_[at(id)]) != QpStatus::Solved)
        return QpStatus::Infeasible;
    }
    return QpStatus::Solved;
  }

  void allocate_work() {
    const Index n = n_;
    basis_.resize(n, n);
    triangle_.resize(n, n);
    gram_.resize(n, n);
    x_.resize(n);
    unconstrained_x_.resize(n);
    transformed_normal_.resize(n);
    normal_residual_.resize(n);
    primal_direction_.resize(n);
    coefficients_.resize(n);
    correction_.resize(n);
    dual_direction_.resize(n);
    active_signs_.resize(n);
    active_rhs_.resize(n);
    multipliers_.resize(n);
    active_ids_.resize(at(n));
    kept_ids_.reserve(at(n));
    kept_signs_.resize(n);
    kept_live_rows_.reserve(at(rows_of_c_));
    support_first_.resize(at(n));
    support_end_.resize(at(n));
    row_values_.resize(rows_of_c_);
    row_value_path_length_.resize(rows_of_c_);
    live_row_multipliers_.resize(rows_of_c_);
    gram_factor_times_x_.resize(problem_->hessian_form == QpHessianForm::Dense ? 0 : problem_->J.rows());
    equality_row_values_.resize(me_);
    path_length_ = 0;
    row_values_stale_ = true;
    active_count_ = 0;
    form_ = WorkingSetForm::Orthonormal;
  }

  // ----- the working set -----
  bool is_inequality(Index k) const { return kind_[at(active_ids_[at(k)])] == kInequality; }

  void record_active(Index k, Index id, Scalar sign, Scalar rhs, Scalar multiplier) {
    active_ids_[at(k)] = id;
    active_signs_(k) = sign;
    active_rhs_(k) = rhs;
    multipliers_(k) = multiplier;
    active_side_[at(id)] = static_cast<signed char>(sign > 0 ? 1 : -1);
    scan_exclusion_(id) = -inf();
  }

  void mark_inactive(Index id) {
    active_side_[at(id)] = 0;
    scan_exclusion_(id) = kind_[at(id)] == kInequality ? Scalar(0) : -inf();
  }

  // No constraint in the working set.
  void clear_working_set_marks() {
    active_count_ = 0;
    for (Index id = 0; id < num_constraints_; ++id) mark_inactive(id);
  }

  // Appends a constraint whose w_perp (normal_residual_, norm rho) and c = Q'w (coefficients_)
  // are computed (Orthonormal form).
  void push_active(Index id, Scalar sign, Scalar rhs, Scalar multiplier, Scalar rho) {
    const Index q = active_count_;
    basis_.col(q) = normal_residual_ / rho;
    triangle_.col(q).head(q) = coefficients_.head(q);
    triangle_(q, q) = rho;
    record_active(q, id, sign, rhs, multiplier);
    ++active_count_;
  }

  // Removes working-set entry k: R re-triangularised by Givens rotations, applied to the
  // columns of Q as well (Orthonormal form); in the Gram form W loses its column k, and R'R =
  // W'W still holds.
  void drop_active(Index k) {
    const Index q = active_count_;
    mark_inactive(active_ids_[at(k)]);
    for (Index j = k; j + 1 < q; ++j) {
      triangle_.col(j).head(j + 2) = triangle_.col(j + 1).head(j + 2);
      active_ids_[at(j)] = active_ids_[at(j + 1)];
      active_signs_(j) = active_signs_(j + 1);
      active_rhs_(j) = active_rhs_(j + 1);
      multipliers_(j) = multipliers_(j + 1);
      if (form_ == WorkingSetForm::Gram) basis_.col(j) = basis_.col(j + 1);
    }
    for (Index j = k; j + 1 < q; ++j) {
      Eigen::JacobiRotation<Scalar> G;
      G.makeGivens(triangle_(j, j), triangle_(j + 1, j));
      triangle_.middleCols(j, q - 1 - j).applyOnTheLeft(j, j + 1, G.adjoint());
      triangle_(j + 1, j) = 0;
      if (form_ == WorkingSetForm::Orthonormal) basis_.leftCols(q).applyOnTheRight(j, j + 1, G);
    }
    --active_count_;
    if (active_count_ == 0) form_ = WorkingSetForm::Orthonormal;
  }

  void clamp_multipliers() {
    for (Index k = 0; k < active_count_; ++k)
      if (is_inequality(k) && multipliers_(k) < 0) multipliers_(k) = 0;
  }

  // out(k) = row(active_ids_[k])' v for the working set (without the signs); the rows of A by
  // one product when the working set holds any.
  template <class Derived, class Out>
  void working_set_row_values(const Eigen::MatrixBase<Derived>& v, Out&& out) {
    const Index q = active_count_;
    bool holds_rows_of_a = false;
    for (Index k = 0; k < q && !holds_rows_of_a; ++k) holds_rows_of_a = active_ids_[at(k)] < me_;
    if (holds_rows_of_a) equality_row_values_.noalias() = problem_->A * v;
    for (Index k = 0; k < q; ++k) {
      const Index id = active_ids_[at(k)];
      out(k) = id < me_ ? equality_row_values_(id) : row_value(id, v);
    }
  }

  // r = R^-1 c
  void compute_dual_direction() {
    const Index q = active_count_;
    if (q == 0) return;
    dual_direction_.head(q) = coefficients_.head(q);
    triangle_.topLeftCorner(q, q).template triangularView<Eigen::Upper>().solveInPlace(dual_direction_.head(q));
  }

  // x and the multipliers u of the minimiser on the working set:
  //   R'R u = rhs - N'x0,  x = x0 + F^-T Q R u  (Orthonormal form: Q R u = Q R^-T (rhs - N'x0)),
  //                        x = x0 + F^-T W u    (Gram form), then one step of refinement on the
  //                        residual rhs - N'x (the corrected semi-normal equations).
  void solve_on_working_set() {
    const Index q = active_count_;
    row_values_stale_ = true;
    if (q == 0) {
      x_ = unconstrained_x_;
      return;
    }
    const auto R = triangle_.topLeftCorner(q, q);
    auto rhs = coefficients_.head(q);
    working_set_row_values(unconstrained_x_, rhs);
    rhs = active_rhs_.head(q) - active_signs_.head(q).cwiseProduct(rhs);
    R.template triangularView<Eigen::Upper>().adjoint().solveInPlace(rhs);
    multipliers_.head(q) = rhs;
    R.template triangularView<Eigen::Upper>().solveInPlace(multipliers_.head(q));
    if (form_ == WorkingSetForm::Orthonormal) {
      normal_residual_.noalias() = basis_.leftCols(q) * rhs;
      factor_.apply_inverse_transpose(normal_residual_);
      x_ = unconstrained_x_ + normal_residual_;
      return;
    }
    normal_residual_.noalias() = basis_.leftCols(q) * multipliers_.head(q);
    factor_.apply_inverse_transpose(normal_residual_);
    x_ = unconstrained_x_ + normal_residual_;
    auto residual = coefficients_.head(q);
    working_set_row_values(x_, residual);
    residual = active_rhs_.head(q) - active_signs_.head(q).cwiseProduct(residual);
    R.template triangularView<Eigen::Upper>().adjoint().solveInPlace(residual);
    R.template triangularView<Eigen::Upper>().solveInPlace(residual);
    multipliers_.head(q) += residual;
    normal_residual_.noalias() = basis_.leftCols(q) * residual;
    factor_.apply_inverse_transpose(normal_residual_);
    x_ += normal_residual_;
  }

  // A warm-start entry as (id, sign, rhs), or false when it does not fit the problem (index out
  // of range, a free row, a side whose bound is infinite, a constraint that is now an equality).
  bool warm_entry(const QpActiveConstraint& a, Index& id, Scalar& sign, Scalar& rhs) const {
    id = -1;
    if (a.kind == QpConstraintKind::Inequality && a.index >= 0 && a.index < rows_of_c_ &&
        live_index_of_row_[at(a.index)] >= 0)
      id = me_ + live_index_of_row_[at(a.index)];
    if (a.kind == QpConstraintKind::Bound && a.index >= 0 && a.index < nb_) id = me_ + mi_ + a.index;
    if (id < 0 || kind_[at(id)] != kInequality) return false;
    if (a.side == QpSide::Lower && lower_(id) > -inf()) {
      sign = 1;
      rhs = lower_(id);
      return true;
    }
    if (a.side == QpSide::Upper && upper_(id) < inf()) {
      sign = -1;
      rhs = -upper_(id);
      return true;
    }
    return false;
  }

  // The candidates of the initial working set, in order: every equality constraint (rows of A,
  // rows and bounds with l = u), then the warm start's entries that fit, at most n in all;
  // written to active_ids_ / active_signs_ / active_rhs_. False when there are more than n
  // equality constraints (then they cannot all be independent).
  bool collect_initial_candidates(Index& count) {
    count = 0;
    for (Index id = 0; id < num_constraints_; ++id) {
      if (kind_[at(id)] != kEquality) continue;
      if (count >= n_) return false;
      record_active(count++, id, Scalar(1), lower_(id), Scalar(0));
    }
    if (warm_set_ == nullptr) return true;
    for (const QpActiveConstraint& a : *warm_set_) {
      if (count >= n_) break;
      Index id = -1;
      Scalar sign = 1, rhs = 0;
      if (!warm_entry(a, id, sign, rhs) || active_side_[at(id)] != 0) continue;
      record_active(count++, id, sign, rhs, Scalar(0));
    }
    return true;
  }

  // The Gram form of the candidates: W = F^-1 N by one block solve, R'R = W'W by one Cholesky
  // factorisation. Accepted only when every column keeps at least eps^(1/4) of its norm outside
  // the span of the previous ones (far from the dependency tolerance); otherwise false, and the
  // candidates are factorised one by one.
  bool factorize_in_gram_form(Index count) {
    using std::sqrt;
    auto W = basis_.leftCols(count);
    for (Index k = 0; k < count; ++k) load_normal(active_ids_[at(k)], active_signs_(k), W.col(k));
    factor_.apply_inverse_to_columns(W);
    auto G = gram_.topLeftCorner(count, count);
    detail::gram_lower_by_support<Scalar>(W, support_first_, support_end_, G);
    if (!detail::cholesky_in_place<Scalar>(G)) return false;
    const Scalar accept = sqrt(sqrt(std::numeric_limits<Scalar>::epsilon()));
    for (Index k = 0; k < count; ++k) {
      const Scalar column_norm = sqrt(G.row(k).head(k + 1).squaredNorm());  // = |w_k|
      if (!(G(k, k) >= accept * column_norm) || !detail::is_finite(column_norm)) return false;
      triangle_.col(k).head(k + 1) = G.row(k).head(k + 1).transpose();
    }
    return true;
  }

  // Appends constraint id unless its normal depends on the working set's (Orthonormal form).
  bool add_if_independent(Index id, Scalar sign, Scalar rhs) {
    transform_normal(id, sign, transformed_normal_);
    const Scalar norm = transformed_normal_.norm();
    normal_residual_ = transformed_normal_;
    bool in_span = false;
    const Scalar rho =
        detail::project_out(basis_, active_count_, normal_residual_, coefficients_, correction_, in_span);
    if (!detail::is_finite(rho) || in_span || !(rho > dependency_tolerance_ * norm)) return false;
    push_active(id, sign, rhs, Scalar(0), rho);
    return true;
  }

  // The initial working set one constraint at a time (Orthonormal form): every equality
  // constraint, then the warm start's entries; one whose normal depends on those before it is
  // left out (an equality then has to hold at the end, see dependent_equalities_hold).
  void factorize_one_by_one() {
    clear_working_set_marks();
    form_ = WorkingSetForm::Orthonormal;
    for (Index id = 0; id < num_constraints_; ++id) {
      if (kind_[at(id)] != kEquality || active_count_ >= n_) continue;
      add_if_independent(id, Scalar(1), lower_(id));
    }
    if (warm_set_ == nullptr) return;
    for (const QpActiveConstraint& a : *warm_set_) {
      if (active_count_ >= n_) break;
      Index id = -1;
      Scalar sign = 1, rhs = 0;
      if (!warm_entry(a, id, sign, rhs) || active_side_[at(id)] != 0) continue;
      add_if_independent(id, sign, rhs);
    }
  }

  // Gram form -> Orthonormal form: Q from W column by column (Gram–Schmidt, in place). False
  // when a column turns out dependent after all.
  bool orthonormalize_working_set() {
    const Index q = active_count_;
    for (Index k = 0; k < q; ++k) {
      normal_residual_ = basis_.col(k);
      const Scalar norm = normal_residual_.norm();
      bool in_span = false;
      const Scalar rho = detail::project_out(basis_, k, normal_residual_, coefficients_, correction_, in_span);
      if (!detail::is_finite(rho) || in_span || !(rho > dependency_tolerance_ * norm)) return false;
      basis_.col(k) = normal_residual_ / rho;
      triangle_.col(k).head(k) = coefficients_.head(k);
      triangle_(k, k) = rho;
    }
    form_ = WorkingSetForm::Orthonormal;
    return true;
  }

  // Equality rows left out as dependent must hold at x (they do everywhere on the affine set of
  // the rows they depend on); else the equality rows contradict each other.
  bool dependent_equalities_hold() const {
    for (Index id = 0; id < num_constraints_; ++id) {
      if (kind_[at(id)] != kEquality || active_side_[at(id)] != 0) continue;
      const Scalar residual = row_value(id, x_) - lower_(id);
      if (violation_exceeds(std::abs(residual), id, lower_(id))) return false;
    }
    return true;
  }

  // Removes working-set inequalities with negative multipliers, most negative first (a warm
  // start's set need not be dual feasible for the new problem).
  QpStatus restore_dual_feasibility() {
    for (;;) {
      Index worst = -1;
      Scalar most = 0;
      for (Index k = 0; k < active_count_; ++k)
        if (is_inequality(k) && multipliers_(k) < most) {
          most = multipliers_(k);
          worst = k;
        }
      if (worst < 0) return QpStatus::Solved;
      if (iterations_ >= max_iterations_) return QpStatus::MaxIterations;
      drop_active(worst);
      ++iterations_;
      solve_on_working_set();
    }
  }

  // The most violated inactive inequality (largest violation / |row|), lowest id on ties.
  bool pick_violated(Index& id_out, Scalar& sign_out) {
    if (mi_ > 0) {
      const auto lower = lower_.segment(me_, mi_), upper = upper_.segment(me_, mi_);
      auto values = row_values_.head(mi_);
      auto margin = scan_excess_.head(mi_);
      if (!row_values_stale_) {
        // Screen: which rows can have moved past a bound since they were evaluated? A row is a
        // candidate when the ball of radius |c_i| (path length since) around its value reaches
        // a bound: margin > 0.
        const auto radius = normal_norm_.segment(me_, mi_).cwiseProduct(
            (Vector::Constant(mi_, path_length_) - row_value_path_length_.head(mi_)));
        margin = (lower - (values - radius)).cwiseMax((values + radius) - upper) + scan_exclusion_.segment(me_, mi_);
        Index candidates = 0;
        for (Index i = 0; i < mi_; ++i) candidates += margin(i) > 0 ? 1 : 0;
        if (4 * candidates > mi_) {
          row_values_stale_ = true;  // a product is cheaper than many row dots
        } else {
          for (Index i = 0; i < mi_; ++i) {
            if (!(margin(i) > 0)) continue;
            values(i) = row_normals_.col(i).dot(x_);
            row_value_path_length_(i) = path_length_;
          }
        }
      }
      if (row_values_stale_) {
        values.noalias() = row_normals_.leftCols(mi_).transpose() * x_;
        row_value_path_length_.head(mi_).setConstant(path_length_);
        row_values_stale_ = false;
      }
    }
    // One vectorised pass: excess > 0 marks the candidates (the bounds moved out by half the
    // tolerance), score the violation / |row|; the exact test decides for a candidate that
    // would become the best.
    Scalar best = 0;
    id_out = -1;
    auto scan = [&](Index first, Index count, const auto& values) {
      auto excess = scan_excess_.head(count);
      auto score = scan_score_.head(count);
      const auto lower = lower_.segment(first, count), upper = upper_.segment(first, count);
      excess = (scan_lower_.segment(first, count) - values).cwiseMax(values - scan_upper_.segment(first, count)) +
               scan_exclusion_.segment(first, count);
      score = (lower - values).cwiseMax(values - upper).cwiseQuotient(normal_norm_.segment(first, count));
      for (Index i = 0; i < count; ++i) {
        if (!(excess(i) > 0) || !(score(i) > best)) continue;
        const Index id = first + i;
        const Scalar below = lower(i) - values(i);
        const Scalar above = values(i) - upper(i);
        if (below > 0 && violation_exceeds(below, id, lower(i))) {
          best = score(i);
          id_out = id;
          sign_out = 1;
        } else if (above > 0 && violation_exceeds(above, id, upper(i))) {
          best = score(i);
          id_out = id;
          sign_out = -1;
        }
      }
    };
    if (mi_ > 0) scan(me_, mi_, row_values_.head(mi_));
    if (nb_ > 0) scan(me_ + mi_, nb_, x_);
    return id_out >= 0;
  }

  QpStatus dual_iteration() {
    for (;;) {
      Index p = -1;
      Scalar sign = 1;
      if (!detail::all_finite(x_)) return QpStatus::NumericalFailure;
      if (!pick_violated(p, sign)) return QpStatus::Solved;
      if (iterations_ >= max_iterations_) return QpStatus::MaxIterations;
      const Scalar rhs = sign > 0 ? lower_(p) : -upper_(p);
      transform_normal(p, sign, transformed_normal_);
      const Scalar norm = transformed_normal_.norm();
      Scalar multiplier = 0;  // of p, grown along the steps
      for (;;) {
        const Index q = active_count_;
        normal_residual_ = transformed_normal_;
        bool in_span = false;
        const Scalar rho = detail::project_out(basis_, q, normal_residual_, coefficients_, correction_, in_span);
        if (!detail::is_finite(rho)) return QpStatus::NumericalFailure;
        const bool dependent = in_span || !(rho > dependency_tolerance_ * norm);
        compute_dual_direction();
        // partial step: the active inequality whose multiplier reaches zero first
        Index drop = -1;
        Scalar t1 = inf();
        for (Index k = 0; k < q; ++k) {
          if (!is_inequality(k) || !(dual_direction_(k) > 0)) continue;
          const Scalar ratio = multipliers_(k) / dual_direction_(k);
          if (ratio < t1) {
            t1 = ratio;
            drop = k;
          }
        }
        if (dependent) {
          if (drop < 0) return QpStatus::Infeasible;
          multipliers_.head(q).noalias() -= t1 * dual_direction_.head(q);
          multiplier += t1;
          multipliers_(drop) = 0;
          clamp_multipliers();
          drop_active(drop);
          ++iterations_;
          if (iterations_ >= max_iterations_) return QpStatus::MaxIterations;
          continue;
        }
        const Scalar s = sign * row_value(p, x_) - rhs;  // < 0 while p is violated
        const Scalar t2 = std::max(Scalar(0), -s / (rho * rho));
        if (!detail::is_finite(t2)) return QpStatus::NumericalFailure;
        primal_direction_ = normal_residual_;
        factor_.apply_inverse_transpose(primal_direction_);
        const Scalar t = std::min(t1, t2);
        x_.noalias() += t * primal_direction_;
        const Scalar eps = std::numeric_limits<Scalar>::epsilon();
        path_length_ += t * primal_direction_.norm() * (Scalar(1) + Scalar(8) * eps);  // rounding margin
        if (q > 0) multipliers_.head(q).noalias() -= t * dual_direction_.head(q);
        multiplier += t;
        ++iterations_;
        if (t2 <= t1) {
          clamp_multipliers();
          push_active(p, sign, rhs, multiplier, rho);
          break;
        }
        multipliers_(drop) = 0;
        clamp_multipliers();
        drop_active(drop);
        if (iterations_ >= max_iterations_) return QpStatus::MaxIterations;
      }
    }
  }

  // The initial working set and the dual iteration from it. allow_gram: try the Gram form
  // first. Returns the status; `retry` is set when a Gram-form path met a dependency that the
  // one-by-one factorisation must handle.
  QpStatus iterate(bool allow_gram, bool& retry) {
    retry = false;
    iterations_ = 0;
    active_count_ = 0;
    form_ = WorkingSetForm::Orthonormal;
    used_gram_form_ = false;
    path_length_ = 0;
    row_values_stale_ = true;
    clear_working_set_marks();
    if (n_ == 0) {
      x_ = unconstrained_x_;
      return dual_iteration();
    }
    Index count = 0;
    const bool complete = collect_initial_candidates(count);
    const bool reuse = reusing_ && complete && kept_working_set_matches(count);
    reusing_ = false;
    if (reuse) {
      active_count_ = count;  // basis_ and triangle_ are the previous answer's
      form_ = kept_form_;
      used_gram_form_ = form_ == WorkingSetForm::Gram;
    } else if (allow_gram && complete && count > 0 && factorize_in_gram_form(count)) {
      active_count_ = count;
      form_ = WorkingSetForm::Gram;
      used_gram_form_ = true;
    } else {
      factorize_one_by_one();
    }
    solve_on_working_set();
    if (!dependent_equalities_hold()) return QpStatus::Infeasible;
    QpStatus status = restore_dual_feasibility();
    if (status != QpStatus::Solved) return status;
    if (form_ == WorkingSetForm::Gram) {
      Index p = -1;
      Scalar sign = 1;
      if (!detail::all_finite(x_)) {
        retry = true;
        return QpStatus::NumericalFailure;
      }
      if (!pick_violated(p, sign)) return QpStatus::Solved;
      if (!orthonormalize_working_set()) {
        retry = true;
        return QpStatus::NumericalFailure;
      }
      solve_on_working_set();
      status = restore_dual_feasibility();
      if (status != QpStatus::Solved) return status;
    }
    return dual_iteration();
  }

  // Whether the initial candidates (count of them, in active_ids_ / active_signs_) are the kept
  // working set of the previous solve, in the same order and with the same signs.
  bool kept_working_set_matches(Index count) const {
    if (count != kept_count_) return false;
    for (Index k = 0; k < count; ++k) {
      if (active_ids_[at(k)] != kept_ids_[at(k)] || active_signs_(k) != kept_signs_(k)) return false;
    }
    return true;
  }

  // Whether this solve's sizes and live rows are those of the kept state.
  bool kept_state_fits(const Problem& p) const {
    return n_ == kept_n_ && me_ == kept_me_ && nb_ == kept_nb_ &&
           p.hessian_form == kept_hessian_form_ && mi_ == static_cast<Index>(kept_live_rows_.size()) &&
           std::equal(kept_live_rows_.begin(), kept_live_rows_.end(), live_rows_.begin());
  }

  // Records the final working set of a Solved answer for the next WarmSameMatrices start.
  void keep_working_set(const Problem& p) {
    kept_n_ = n_;
    kept_me_ = me_;
    kept_nb_ = nb_;
    kept_hessian_form_ = p.hessian_form;
    kept_form_ = form_;
    kept_count_ = active_count_;
    kept_ids_.assign(active_ids_.begin(), active_ids_.begin() + active_count_);
    kept_signs_.head(active_count_) = active_signs_.head(active_count_);
    kept_live_rows_.assign(live_rows_.begin(), live_rows_.begin() + mi_);
    kept_valid_ = true;
  }

  // Scalar objective 1/2 x'Hx + g'x, with H x left in primal_direction_.
  Scalar objective_and_hx() {
    const Problem& p = *problem_;
    if (p.hessian_form == QpHessianForm::Dense) {
      primal_direction_.noalias() = p.H * x_;
    } else {
      primal_direction_ = p.d.cwiseProduct(x_);
      if (p.J.rows() > 0) {
        gram_factor_times_x_.noalias() = p.J * x_;
        primal_direction_.noalias() += p.J.transpose() * gram_factor_times_x_;
      }
    }
    return Scalar(0.5) * x_.dot(primal_direction_) + p.g.dot(x_);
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
    if (r.active_set.capacity() < at(n_)) r.active_set.reserve(at(n_));
    for (Index k = 0; k < active_count_; ++k) {
      const Index id = active_ids_[at(k)];
      const Scalar value = -active_signs_(k) * multipliers_(k);  // H x + g + A'y + C'z + z_bounds = 0
      QpActiveConstraint a;
      a.side = kind_[at(id)] == kEquality ? QpSide::Equal
               : active_signs_(k) > 0     ? QpSide::Lower
                                          : QpSide::Upper;
      if (id < me_) {
        a.kind = QpConstraintKind::Equality;
        a.index = id;
        r.y(id) = value;
      } else if (id < me_ + mi_) {
        a.kind = QpConstraintKind::Inequality;
        a.index = live_rows_[at(id - me_)];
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

  // KKT check of a Solved result (primal_direction_ holds H x): stationarity and the active rows.
  bool verify(const Result& r, const Settings& s) {
    const Problem& p = *problem_;
    Scalar scale = std::max(primal_direction_.template lpNorm<Eigen::Infinity>(), p.g.template lpNorm<Eigen::Infinity>());
    normal_residual_ = primal_direction_ + p.g;
    if (me_ > 0) {
      transformed_normal_.noalias() = p.A.transpose() * r.y;
      scale = std::max(scale, transformed_normal_.template lpNorm<Eigen::Infinity>());
      normal_residual_ += transformed_normal_;
    }
    if (mi_ > 0) {
      for (Index k = 0; k < mi_; ++k) live_row_multipliers_(k) = r.z(live_rows_[at(k)]);
      transformed_normal_.noalias() = row_normals_.leftCols(mi_) * live_row_multipliers_.head(mi_);
      scale = std::max(scale, transformed_normal_.template lpNorm<Eigen::Infinity>());
      normal_residual_ += transformed_normal_;
    }
    if (nb_ > 0) {
      scale = std::max(scale, r.z_bounds.template lpNorm<Eigen::Infinity>());
      normal_residual_ += r.z_bounds;
    }
    if (!(normal_residual_.template lpNorm<Eigen::Infinity>() <= s.verification_tolerance * scale)) return false;
    const Scalar xnorm = x_.template lpNorm<Eigen::Infinity>();
    working_set_row_values(x_, correction_);
    for (Index k = 0; k < active_count_; ++k) {
      const Index id = active_ids_[at(k)];
      const Scalar value = active_signs_(k) * correction_(k);
      const Scalar slack = std::abs(value - active_rhs_(k));
      if (!(slack <= s.verification_tolerance * std::max(normal_norm_(id) * std::max(Scalar(1), xnorm), std::abs(active_rhs_(k)))))
        return false;
      // Complementarity |z_k| slack_k against the scale of the stationarity terms: fails when
      // nearly dependent active rows carry huge cancelling multipliers on an ill-conditioned H
      // (a fuzz finding: z ~ 1e15, slack 0.06, scale 5e8, cond(H) 1e15 -> NumericalFailure).
      if (!(std::abs(multipliers_(k)) * slack <= s.verification_tolerance * scale * std::max(Scalar(1), xnorm)))
        return false;
    }
    return true;
  }

  // x0 = -H^-1 g = -F^-T F^-1 g
  void compute_unconstrained_minimiser() {
    unconstrained_x_ = -problem_->g;
    factor_.apply_inverse(unconstrained_x_);
    factor_.apply_inverse_transpose(unconstrained_x_);
  }

  QpStatus run(const Problem& problem, const Settings& settings, Result& result, QpStart start) {
    const bool hot = start == QpStart::WarmSameMatrices && kept_valid_;
    kept_valid_ = false;  // until this solve ends Solved
    reusing_ = false;
    problem_ = &problem;
    iterations_ = 0;
    active_count_ = 0;
    // read in place: `result` is written only at the end
    warm_set_ = start != QpStart::Cold && !result.active_set.empty() ? &result.active_set : nullptr;
    QpStatus status = validate(settings);
    if (status != QpStatus::Solved) {
      fail(result, status);
      return status;
    }
    feasibility_tolerance_ = settings.feasibility_tolerance;
    dependency_tolerance_ = settings.dependency_tolerance;
    {
      const Index automatic = std::max<Index>(50, 5 * (n_ + num_constraints_));
      const Index cap = settings.max_iterations >= 0 ? Index(settings.max_iterations) : automatic;
      max_iterations_ = static_cast<int>(std::min<Index>(cap, std::numeric_limits<int>::max()));
    }
    allocate_work();
    status = classify();
    if (status == QpStatus::Infeasible) {
      // no iterate: x is the unconstrained minimiser when H factorises, else NaN
      x_.setConstant(detail::quiet_nan<Scalar>());
      if (factor_.factorize(problem) == QpStatus::Solved && n_ > 0) {
        compute_unconstrained_minimiser();
        x_ = unconstrained_x_;
      }
      write_result(result, status);
      return status;
    }
    // A hot start keeps factor_ (H is the previous solve's) and, in the first iterate(), the
    // previous answer's working set when the seed is that set.
    const bool reuse = hot && warm_set_ != nullptr && kept_state_fits(problem);
    if (!reuse) {
      status = factor_.factorize(problem);
      if (status == QpStatus::NumericalFailure) {
        fail(result, status);
        return status;
      }
    }
    reusing_ = reuse;
    if (n_ > 0) compute_unconstrained_minimiser();
    bool retry = false;
    status = iterate(true, retry);
    bool gram_answer = used_gram_form_;
    if (retry) {
      status = iterate(false, retry);
      gram_answer = false;
    }
    for (int attempt = 0;; ++attempt) {
      if (status == QpStatus::NumericalFailure || !detail::all_finite(x_) ||
          !detail::all_finite(multipliers_.head(active_count_))) {
        if (reuse) return run(problem, settings, result, QpStart::Warm);
        fail(result, QpStatus::NumericalFailure);
        return result.status;
      }
      write_result(result, status);
      if (status == QpStatus::Solved && (!settings.verify_solution || verify(result, settings))) {
        keep_working_set(problem);
        return status;
      }
      // A hot start's answer is solved again from a fresh factor of H (its promise may not
      // have held), seeded by the active set it reached.
      if (reuse) return run(problem, settings, result, QpStart::Warm);
      if (status != QpStatus::Solved) return status;
      if (!gram_answer || attempt > 0) break;
      // The Gram form's answer failed the check: the one-by-one factorisation decides.
      status = iterate(false, retry);
      gram_answer = false;
    }
    if (reuse) return run(problem, settings, result, QpStart::Warm);
    fail(result, QpStatus::NumericalFailure);
    return result.status;
  }
};

template <class Scalar_>
QpStatus DualActiveSetSolver<Scalar_>::solve_into(const Problem& problem, const Settings& settings,
                                                  Result& result, QpStart start) noexcept {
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

/// Solves `problem` with the built-in solver (a fresh DualActiveSetSolver; keep one around and
/// call solve_into() to solve many problems without allocating).
template <class Scalar>
QpResult<Scalar> solve_qp(const QpProblem<Scalar>& problem,
                          const QpSettings<Scalar>& settings = QpSettings<Scalar>()) noexcept {
  DualActiveSetSolver<Scalar> solver;
  return solver.solve(problem, settings);
}

#ifdef TOPOCOORDS_EXTERN_TEMPLATES
// The solver for float, double and long double is compiled in the one translation unit that
// includes topocoords/instantiate.hpp.
extern template class DualActiveSetSolver<float>;
extern template class DualActiveSetSolver<double>;
extern template class DualActiveSetSolver<long double>;
#endif

}  // namespace topocoords
