// topocoords/detail/step_qp.hpp — the state behind TopologyStep (step.hpp) and eq. (9) written
// as a QP: the chains, pairs and task rows of one frame (StepModel), the writhe matrices and
// their compact Jacobians (evaluate_pair), the assembly of H = I + G'G, g = G'e and the rows of
// eq. (9)-(11) (StepQpAssembly), the linear predictions T + J_T dq and the report. Not part of
// the public API; docs/step.md has the formulation.
//
// Compact Jacobians: a chain's point Jacobian covers only its own coordinates (`columns`); a
// pair's dT_dq covers a's columns then b's. Full-width rows (nq columns) are written only where
// the QP needs them, through scatter_rows / scatter_row / scatter_column_sums.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "topocoords/distance.hpp"
#include "topocoords/jacobian.hpp"
#include "topocoords/qp.hpp"
#include "topocoords/step_settings.hpp"
#include "topocoords/writhe.hpp"

namespace topocoords {
namespace detail {
namespace step_qp {

template <class Scalar>
using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
template <class Scalar>
using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
template <class Scalar>
using RowVector = Eigen::Matrix<Scalar, 1, Eigen::Dynamic>;
template <class Scalar>
using Matrix3X = Eigen::Matrix<Scalar, 3, Eigen::Dynamic>;
using Index = Eigen::Index;

// ----- column maps: compact (a chain's or a pair's own coordinates) <-> full q -----

/// out(j) = full(columns[j]).
template <class Scalar>
inline void gather_columns(const Vector<Scalar>& full, const std::vector<int>& columns,
                           Vector<Scalar>& out) {
  for (std::size_t j = 0; j < columns.size(); ++j) out(static_cast<Index>(j)) = full(columns[j]);
}
/// Rows [r0, r0 + compact.rows()) of M (nq columns) = scale * compact scattered by `columns`
/// (columns may repeat: their contributions add).
template <class Scalar>
inline void scatter_rows(const Matrix<Scalar>& compact, const std::vector<int>& columns,
                         Scalar scale, Matrix<Scalar>& M, Index r0) {
  auto block = M.middleRows(r0, compact.rows());
  block.setZero();
  for (std::size_t j = 0; j < columns.size(); ++j) {
    block.col(columns[j]) += scale * compact.col(static_cast<Index>(j));
  }
}
/// Row `row` of M = row k of compact scattered by `columns`.
template <class Scalar>
inline void scatter_row(const Matrix<Scalar>& compact, Index k, const std::vector<int>& columns,
                        Matrix<Scalar>& M, Index row) {
  M.row(row).setZero();
  for (std::size_t j = 0; j < columns.size(); ++j) {
    M(row, columns[j]) += compact(k, static_cast<Index>(j));
  }
}
/// out (1 x nq) = the column sums of compact, scattered: 1' J for a sum of rows (dw/dq = 1' J_T).
template <class Scalar>
inline void scatter_column_sums(const Matrix<Scalar>& compact, const std::vector<int>& columns,
                                RowVector<Scalar>& out) {
  out.setZero();
  for (std::size_t j = 0; j < columns.size(); ++j) {
    out(columns[j]) += compact.col(static_cast<Index>(j)).sum();
  }
}

// ----- the model of one frame -----

template <class Scalar>
struct Chain {
  Index num_points = 0;
  std::vector<int> columns;  // coordinate of q behind each column of dP_dq
  Matrix3X<Scalar> points;   // 3 x N
  Matrix<Scalar> dP_dq;      // 3N x columns.size()
  bool valid = false;
  Scalar length = Scalar(0);        // chain_length(points) (far-pair rule)
  Scalar displacement = Scalar(0);  // max over points of |dP_dq dq| (far-pair rule)
  Vector<Scalar> dq_columns;        // dq on `columns`
  Vector<Scalar> point_motion;      // dP_dq dq (3N)
};

/// Tracking: a target writhe matrix (and, when bounded, the penetration rows). Guard: the
/// penetration rows only. WritheSumOnly: only the total writhe sum T is used (by writhe tracking
/// tasks or writhe bounds); no rows of its own.
enum class PairKind { Tracking, Guard, WritheSumOnly };

template <class Scalar>
struct Pair {
  int a = 0, b = 0;
  PairKind kind = PairKind::Tracking;
  Scalar weight = Scalar(1);
  bool bounded = true;  // penetration rows |T + J_T dq| <= max(s, |T|)
  Index n1 = 0, n2 = 0;
  Matrix<Scalar> T, target, predicted;
  Matrix<Scalar> dT_dq;            // (n1 n2) x columns.size(), compact
  std::vector<int> columns;        // a's columns, then b's
  Vector<Scalar> dq_columns;       // dq on `columns`
  mutable Matrix<Scalar> dT_dq_full;  // (n1 n2) x nq, built only by writhe_jacobian()
  bool has_target = false;
  bool sum_tracked = false;       // a writhe tracking task uses w (never skipped)
  bool needs_sum = false;         // a writhe task or bound uses w and dw_dq
  bool skipped = false;           // by the far-pair rule, this frame
  bool predicted_valid = false;   // `predicted` holds last frame's T + J_T dq
  bool restored = false;          // put back by the far-pair check this frame
  Scalar w = Scalar(0);           // sum of T
  RowVector<Scalar> dw_dq;        // 1' J_T (1 x nq)
  Scalar far_bound = Scalar(0);   // gli_far_bound of w when skipped
  Scalar box_distance = Scalar(0);
};

template <class Scalar>
struct WritheTask {
  std::vector<std::pair<int, Scalar>> terms;  // (pair index, coefficient)
  Scalar weight = Scalar(1);
  Scalar target = Scalar(0);
  bool has_target = false;
  Scalar value = Scalar(0);
};

template <class Scalar>
struct WritheBound {
  int pair = 0;
  Scalar limit = Scalar(0.5);
};

template <class Scalar>
struct KinematicRows {
  Index m = 0;
  KinematicMode mode = KinematicMode::Hard;
  Scalar weight = Scalar(1);
  Matrix<Scalar> K;  // m x nq
  Vector<Scalar> r;  // m
  bool valid = false;
};

/// Everything the tasks define, and the row counts of the QP they give (set by shape()).
template <class Scalar>
struct StepModel {
  Index nq = 0;
  std::vector<Chain<Scalar>> chains;
  std::vector<Pair<Scalar>> pairs;
  std::vector<KinematicRows<Scalar>> kinematic_tasks;
  std::vector<WritheTask<Scalar>> writhe_tasks;
  std::vector<WritheBound<Scalar>> writhe_bounds;
  Vector<Scalar> lower_limits, upper_limits;  // empty: no joint limits

  Index tracking_rows = 0, penetration_rows = 0, hard_rows = 0, soft_rows = 0, bound_rows = 0;

  /// The pair of chains a and b in either order, or -1.
  int find_pair(int a, int b) const {
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      const Pair<Scalar>& p = pairs[k];
      if ((p.a == a && p.b == b) || (p.a == b && p.b == a)) return static_cast<int>(k);
    }
    return -1;
  }

  /// Sizes every buffer for the current tasks (no allocation when called again with the same
  /// tasks and chains).
  void shape() {
    tracking_rows = penetration_rows = hard_rows = soft_rows = 0;
    for (Pair<Scalar>& p : pairs) {
      const Chain<Scalar>& ca = chains[static_cast<std::size_t>(p.a)];
      const Chain<Scalar>& cb = chains[static_cast<std::size_t>(p.b)];
      const Index r = p.n1 * p.n2;
      // zero-filled: a pair skipped by the far-pair rule keeps these (finite) values
      p.T.setZero(p.n1, p.n2);
      p.predicted.setZero(p.n1, p.n2);
      p.dT_dq.setZero(r, ca.dP_dq.cols() + cb.dP_dq.cols());
      p.columns = ca.columns;
      p.columns.insert(p.columns.end(), cb.columns.begin(), cb.columns.end());
      p.dq_columns.setZero(static_cast<Index>(p.columns.size()));
      p.dw_dq.setZero(nq);
      p.predicted_valid = false;
      if (p.kind == PairKind::Tracking) tracking_rows += r;
      if (p.bounded) penetration_rows += r;
    }
    tracking_rows += static_cast<Index>(writhe_tasks.size());
    bound_rows = static_cast<Index>(writhe_bounds.size());
    for (const KinematicRows<Scalar>& k : kinematic_tasks) {
      (k.mode == KinematicMode::Hard ? hard_rows : soft_rows) += k.m;
    }
    for (Chain<Scalar>& c : chains) {
      c.dq_columns.setZero(c.dP_dq.cols());
      c.point_motion.setZero(3 * c.num_points);
    }
  }
  Index max_chain_points() const {
    Index n = 0;
    for (const Chain<Scalar>& c : chains) n = std::max(n, c.num_points);
    return n;
  }
};

// ----- evaluation: writhe matrices, compact Jacobians, sums -----

/// T, dT_dq (chain rule on the compact point Jacobians) and w of pair p; the largest deviation
/// of T from last frame's prediction goes into prediction_error when that prediction is valid.
template <class Scalar>
inline void evaluate_pair(const StepModel<Scalar>& model, Pair<Scalar>& p, bool have_prediction,
                          WritheWorkspace<Scalar>& writhe_workspace,
                          WritheGradients<Scalar>& gradients, Scalar& prediction_error) {
  const Chain<Scalar>& A = model.chains[static_cast<std::size_t>(p.a)];
  const Chain<Scalar>& B = model.chains[static_cast<std::size_t>(p.b)];
  writhe_matrix_into(A.points, B.points, p.T, writhe_workspace);
  if (have_prediction && p.predicted_valid) {
    prediction_error = std::max(prediction_error, (p.T - p.predicted).cwiseAbs().maxCoeff());
  }
  writhe_matrix_gradients_into(A.points, B.points, gradients, writhe_workspace);
  p.dT_dq.setZero();
  detail::accumulate_chain(gradients, 0, A.dP_dq, p.dT_dq, 0);
  detail::accumulate_chain(gradients, 1, B.dP_dq, p.dT_dq, A.dP_dq.cols());
  p.w = p.T.sum();
  if (p.needs_sum) scatter_column_sums(p.dT_dq, p.columns, p.dw_dq);
}

/// A pair skipped by the far-pair rule: no writhe computed, its rows ignored this frame.
template <class Scalar>
inline void skip_pair(const StepModel<Scalar>& model, Pair<Scalar>& p, StepReport<Scalar>& report) {
  const Chain<Scalar>& A = model.chains[static_cast<std::size_t>(p.a)];
  const Chain<Scalar>& B = model.chains[static_cast<std::size_t>(p.b)];
  p.skipped = true;
  p.far_bound = gli_far_bound(A.length, B.length, p.box_distance);
  ++report.skipped_pairs;
  report.far_writhe_bound = std::max(report.far_writhe_bound, p.far_bound);
  p.T.setZero();
  p.w = Scalar(0);
  p.predicted_valid = false;  // dT_dq and dw_dq keep finite stale values; no row reads them
}

template <class Scalar>
inline void evaluate_writhe_tasks(StepModel<Scalar>& model) {
  for (WritheTask<Scalar>& t : model.writhe_tasks) {
    t.value = Scalar(0);
    for (const auto& term : t.terms) {
      t.value += term.second * model.pairs[static_cast<std::size_t>(term.first)].w;
    }
  }
}

/// After a solve with skipped pairs: each chain's largest point displacement |dP_dq dq| (first
/// order); a skipped pair whose chains could come within far_distance (box distance minus both
/// displacements) is put back (restored). Returns whether any was.
template <class Scalar>
inline bool restore_approached_pairs(StepModel<Scalar>& model, const Vector<Scalar>& dq,
                                     Scalar far_distance, StepReport<Scalar>& report) {
  for (Chain<Scalar>& c : model.chains) {
    c.displacement = Scalar(0);
    if (c.dP_dq.cols() == 0) continue;
    gather_columns(dq, c.columns, c.dq_columns);
    c.point_motion.noalias() = c.dP_dq * c.dq_columns;
    for (Index k = 0; k < c.num_points; ++k) {
      c.displacement = std::max(c.displacement, c.point_motion.template segment<3>(3 * k).norm());
    }
  }
  bool any = false;
  for (Pair<Scalar>& p : model.pairs) {
    if (!p.skipped) continue;
    const Scalar reach = model.chains[static_cast<std::size_t>(p.a)].displacement +
                         model.chains[static_cast<std::size_t>(p.b)].displacement;
    if (!(p.box_distance - reach > far_distance)) {
      p.skipped = false;
      p.restored = true;
      --report.skipped_pairs;
      any = true;
    }
  }
  if (any) {  // the bound over what is still skipped
    report.far_writhe_bound = Scalar(0);
    for (const Pair<Scalar>& p : model.pairs) {
      if (p.skipped) report.far_writhe_bound = std::max(report.far_writhe_bound, p.far_bound);
    }
  }
  return any;
}

// ----- eq. (9) as a QP -----

/// Writes the QP of one frame: H = I + G'G (DiagonalPlusGram, d = 1, J = G), g = G'e, the
/// hard kinematic rows as A dq = b, the penetration rows and writhe bounds as l <= C dq <= u,
/// joint limits and the trust region as bounds. relaxed: the hard kinematic rows become soft
/// rows of weight fallback_kinematic_weight. Owns the residual e and the "C filled" flags, so
/// that repeated calls with one shape allocate nothing.
template <class Scalar>
class StepQpAssembly {
 public:
  /// Rows of C with finite bounds and rows dropped (infinite bounds) in the last assemble().
  Index live_rows() const noexcept { return live_rows_; }
  Index dropped_rows() const noexcept { return dropped_rows_; }
  /// A new shape: C is zero-filled again on the next assemble of each problem.
  void reset() noexcept { c_filled_[0] = c_filled_[1] = false; }

  void assemble(const StepModel<Scalar>& model, const StepSettings<Scalar>& settings,
                const Eigen::Ref<const Vector<Scalar>>& q, QpProblem<Scalar>& p, bool relaxed) {
    const int which = relaxed ? 1 : 0;
    const Index nq = model.nq;
    const Index hard = relaxed ? 0 : model.hard_rows;
    const Index gram = model.tracking_rows + model.soft_rows + (relaxed ? model.hard_rows : 0);
    const Index crows = model.penetration_rows + model.bound_rows;
    p.hessian_form = QpHessianForm::DiagonalPlusGram;
    p.d.setOnes(nq);
    p.J.resize(gram, nq);
    residual_.resize(gram);
    p.g.resize(nq);
    p.A.resize(hard, nq);
    p.b.resize(hard);
    if (p.C.rows() != crows || p.C.cols() != nq || !c_filled_[which]) {
      p.C.setZero(crows, nq);  // once per shape: free rows keep finite values from here on
      c_filled_[which] = true;
    }
    p.l.resize(crows);
    p.u.resize(crows);
    p.lb.resize(nq);
    p.ub.resize(nq);
    dropped_rows_ = 0;
    Index gram_row = 0, c_row = 0;
    for (const Pair<Scalar>& pair : model.pairs) {
      if (pair.kind == PairKind::Tracking) add_tracking_rows(pair, p, gram_row);
      if (pair.bounded) add_penetration_rows(pair, settings, p, c_row);
    }
    for (const WritheBound<Scalar>& bound : model.writhe_bounds) {
      add_writhe_bound_row(model.pairs[static_cast<std::size_t>(bound.pair)], bound.limit,
                           settings, p, c_row);
    }
    // Writhe tracking rows: sqrt(weight) (sum_k c_k dw_dq_k) dq ~ -sqrt(weight) (value - target).
    for (const WritheTask<Scalar>& t : model.writhe_tasks) {
      const Scalar sw = std::sqrt(t.weight);
      p.J.row(gram_row).setZero();
      for (const auto& term : t.terms) {
        p.J.row(gram_row) += (sw * term.second) * model.pairs[static_cast<std::size_t>(term.first)].dw_dq;
      }
      residual_(gram_row) = sw * (t.value - t.target);
      ++gram_row;
    }
    Index a_row = 0;
    for (const KinematicRows<Scalar>& k : model.kinematic_tasks) {
      if (k.mode == KinematicMode::Hard && !relaxed) {
        p.A.middleRows(a_row, k.m) = k.K;
        p.b.segment(a_row, k.m) = k.r;
        a_row += k.m;
      } else {
        const Scalar w =
            k.mode == KinematicMode::Hard ? settings.fallback_kinematic_weight : k.weight;
        const Scalar sw = std::sqrt(w);
        p.J.middleRows(gram_row, k.m) = sw * k.K;
        residual_.segment(gram_row, k.m) = -sw * k.r;
        gram_row += k.m;
      }
    }
    // g = G' e (H = I + G'G, the 1/2-scaled objective of eq. (9) with delta eliminated).
    p.g.noalias() = p.J.transpose() * residual_;
    add_bounds(model, settings, q, p);
    live_rows_ = crows - dropped_rows_;
  }

 private:
  void add_tracking_rows(const Pair<Scalar>& pair, QpProblem<Scalar>& p, Index& gram_row) {
    const Scalar sw = std::sqrt(pair.weight);
    scatter_rows(pair.dT_dq, pair.columns, sw, p.J, gram_row);
    for (Index j = 0; j < pair.n2; ++j) {
      for (Index i = 0; i < pair.n1; ++i) {
        residual_(gram_row + i + pair.n1 * j) = sw * (pair.T(i, j) - pair.target(i, j));
      }
    }
    gram_row += pair.n1 * pair.n2;
  }

  /// Row (i, j): -b - T_ij <= (J_T dq)_ij <= b - T_ij, b = max(s, |T_ij|) (the relaxation rule);
  /// dropped (infinite bounds) when the trust region proves it inactive.
  void add_penetration_rows(const Pair<Scalar>& pair, const StepSettings<Scalar>& settings,
                            QpProblem<Scalar>& p, Index& c_row) {
    const Scalar inf = std::numeric_limits<Scalar>::infinity();
    const Scalar s = settings.penetration_bound;
    const Scalar step = settings.max_step;
    const Index r = pair.n1 * pair.n2;
    if (pair.skipped) {
      // far-pair rule: free rows, not read by the solver; C keeps finite stale values there
      p.l.segment(c_row, r).setConstant(-inf);
      p.u.segment(c_row, r).setConstant(inf);
      dropped_rows_ += r;
      c_row += r;
      return;
    }
    for (Index j = 0; j < pair.n2; ++j) {
      for (Index i = 0; i < pair.n1; ++i) {
        const Index k = i + pair.n1 * j, row = c_row + k;
        const Scalar t = pair.T(i, j);
        const Scalar bound = std::max(s, std::abs(t));
        if (settings.drop_inactive_rows && step < inf &&
            std::abs(t) + reach(pair.dT_dq.row(k), step) < s) {
          p.l(row) = -inf;  // a free row: C keeps finite stale values, never read
          p.u(row) = inf;
          ++dropped_rows_;
        } else {
          scatter_row(pair.dT_dq, k, pair.columns, p.C, row);
          p.l(row) = -bound - t;
          p.u(row) = bound - t;
        }
      }
    }
    c_row += r;
  }

  /// Tangle avoidance: |w + dw_dq dq| <= max(limit, |w|), the same drop rule.
  void add_writhe_bound_row(const Pair<Scalar>& pair, Scalar limit,
                            const StepSettings<Scalar>& settings, QpProblem<Scalar>& p,
                            Index& c_row) {
    const Scalar inf = std::numeric_limits<Scalar>::infinity();
    bool drop = pair.skipped;
    if (!pair.skipped) {
      p.C.row(c_row) = pair.dw_dq;
      if (settings.drop_inactive_rows && settings.max_step < inf) {
        drop = std::abs(pair.w) + reach(pair.dw_dq, settings.max_step) < limit;
      }
    } else {
      p.C.row(c_row).setZero();
    }
    if (drop) {
      p.l(c_row) = -inf;
      p.u(c_row) = inf;
      ++dropped_rows_;
    } else {
      const Scalar bound = std::max(limit, std::abs(pair.w));
      p.l(c_row) = -bound - pair.w;
      p.u(c_row) = bound - pair.w;
    }
    ++c_row;
  }

  /// max_step * |row|_1 * 1.01: the largest |row dq| the trust region admits (>= the merged
  /// row's when chains share coordinates: conservative), with a margin for the solver's
  /// feasibility tolerance on the bounds.
  template <class Row>
  static Scalar reach(const Row& row, Scalar max_step) {
    return row.cwiseAbs().sum() * max_step * Scalar(1.01);
  }

  /// Joint limits and the trust region; a coordinate outside its limits may not move further out.
  static void add_bounds(const StepModel<Scalar>& model, const StepSettings<Scalar>& settings,
                         const Eigen::Ref<const Vector<Scalar>>& q, QpProblem<Scalar>& p) {
    const Index nq = model.nq;
    const bool limits = model.lower_limits.size() == nq && model.upper_limits.size() == nq;
    for (Index i = 0; i < nq; ++i) {
      Scalar lo = -settings.max_step, hi = settings.max_step;
      if (limits) {
        lo = std::max(lo, model.lower_limits(i) - q(i));
        hi = std::min(hi, model.upper_limits(i) - q(i));
      }
      p.lb(i) = std::min(lo, Scalar(0));
      p.ub(i) = std::max(hi, Scalar(0));
    }
  }

  Vector<Scalar> residual_;  // e of g = G'e
  bool c_filled_[2] = {false, false};
  Index live_rows_ = 0, dropped_rows_ = 0;
};

// ----- after the solve: predictions and the report -----

/// predicted = T + J_T dq of every evaluated pair (valid for the next frame's prediction_error
/// when `solved`).
template <class Scalar>
inline void predict_pairs(StepModel<Scalar>& model, const Vector<Scalar>& dq, bool solved) {
  for (Pair<Scalar>& p : model.pairs) {
    if (p.skipped) continue;
    Eigen::Map<Vector<Scalar>> predicted(p.predicted.data(), p.n1 * p.n2);
    gather_columns(dq, p.columns, p.dq_columns);
    predicted.noalias() = p.dT_dq * p.dq_columns;
    p.predicted += p.T;
    p.predicted_valid = solved;
  }
}

/// The errors, excesses and counts of StepReport for dq (after predict_pairs).
template <class Scalar>
inline void write_report(const StepModel<Scalar>& model, const StepSettings<Scalar>& settings,
                         const Vector<Scalar>& dq, const QpResult<Scalar>& result, bool solved,
                         StepReport<Scalar>& report) {
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  const Scalar s = settings.penetration_bound;
  Scalar track = 0, predicted_track = 0, excess = -inf;
  for (const Pair<Scalar>& p : model.pairs) {
    if (p.skipped) continue;
    for (Index j = 0; j < p.n2; ++j) {
      for (Index i = 0; i < p.n1; ++i) {
        const Scalar linear = p.predicted(i, j);
        if (p.kind == PairKind::Tracking) {
          track = std::max(track, std::abs(p.T(i, j) - p.target(i, j)));
          predicted_track = std::max(predicted_track, std::abs(linear - p.target(i, j)));
        }
        if (p.bounded) excess = std::max(excess, std::abs(linear) - std::max(s, std::abs(p.T(i, j))));
      }
    }
  }
  report.tracking_error = track;
  report.predicted_tracking_error = predicted_track;
  report.penetration_excess = excess == -inf ? Scalar(0) : excess;
  Scalar kinematic = 0;
  for (const KinematicRows<Scalar>& k : model.kinematic_tasks) {
    if (k.mode != KinematicMode::Hard) continue;
    for (Index i = 0; i < k.m; ++i) kinematic = std::max(kinematic, std::abs(k.K.row(i).dot(dq) - k.r(i)));
  }
  report.kinematic_residual = kinematic;
  Scalar writhe_track = 0, writhe_predicted = 0, bound_excess = -inf;
  for (const WritheTask<Scalar>& t : model.writhe_tasks) {
    if (t.weight == Scalar(0)) continue;
    Scalar linear = t.value;
    for (const auto& term : t.terms) {
      linear += term.second * model.pairs[static_cast<std::size_t>(term.first)].dw_dq.dot(dq);
    }
    writhe_track = std::max(writhe_track, std::abs(t.value - t.target));
    writhe_predicted = std::max(writhe_predicted, std::abs(linear - t.target));
  }
  for (const WritheBound<Scalar>& wb : model.writhe_bounds) {
    const Pair<Scalar>& pr = model.pairs[static_cast<std::size_t>(wb.pair)];
    if (pr.skipped) continue;
    const Scalar linear = pr.w + pr.dw_dq.dot(dq);
    bound_excess = std::max(bound_excess, std::abs(linear) - std::max(wb.limit, std::abs(pr.w)));
  }
  report.writhe_tracking_error = writhe_track;
  report.predicted_writhe_tracking_error = writhe_predicted;
  report.writhe_bound_excess = bound_excess == -inf ? Scalar(0) : bound_excess;
  if (solved) {
    for (const QpActiveConstraint& a : result.active_set) {
      if (a.kind == QpConstraintKind::Inequality) ++report.active_penetration;
      if (a.kind == QpConstraintKind::Bound) ++report.active_bounds;
    }
  }
}

}  // namespace step_qp
}  // namespace detail
}  // namespace topocoords
