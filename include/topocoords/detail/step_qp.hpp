// topocoords/detail/step_qp.hpp — the state behind TopologyStep (step.hpp) and eq. (9) written
// as a QP: the chains, pairs and task rows of one frame (StepModel), the writhe matrices and
// their compact Jacobians (evaluate_pair), the assembly of H = W + G'G (W the metric), g = G'e
// and the rows of eq. (9)-(11) (StepQpAssembly), the linear predictions T + J_T dq and the
// report. Not part of the public API; docs/step.md has the formulation.
//
// Compact Jacobians: a chain's point Jacobian covers only its own coordinates (`columns`); a
// pair's dT_dq covers a's columns then b's (a self pair, a == b: the chain's columns once). Full-width rows (nq columns) are written only where
// the QP needs them, through scatter_rows / scatter_row / writhe_sum_gradient.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "topocoords/detail/first_touch.hpp"
#include "topocoords/detail/step_guard.hpp"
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
/// The layout of a pair's compact dT_dq: row i + n1 j (an entry of T) is contiguous, as the
/// chain rule (chain_rule_rows) writes it and a penetration row of C reads it.
template <class Scalar>
using RowMajorMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <class Scalar>
using Matrix3X = Eigen::Matrix<Scalar, 3, Eigen::Dynamic>;
using Index = Eigen::Index;

// ----- column maps: compact (a chain's or a pair's own coordinates) <-> full q -----

/// out(j) = full(columns[j]).
template <class Scalar, class Full>
inline void gather_columns(const Eigen::MatrixBase<Full>& full, const std::vector<int>& columns,
                           Vector<Scalar>& out) {
  for (std::size_t j = 0; j < columns.size(); ++j) out(static_cast<Index>(j)) = full(columns[j]);
}
/// Rows [r0, r0 + compact.rows()) of M (nq columns) = scale * compact scattered by `columns`
/// (columns may repeat: their contributions add).
template <class Scalar>
inline void scatter_rows(const RowMajorMatrix<Scalar>& compact, const std::vector<int>& columns,
                         Scalar scale, Matrix<Scalar>& M, Index r0) {
  auto block = M.middleRows(r0, compact.rows());
  block.setZero();
  for (std::size_t j = 0; j < columns.size(); ++j) {
    block.col(columns[j]) += scale * compact.col(static_cast<Index>(j));
  }
}
/// Row `row` of M = row k of compact scattered by `columns` (repeated columns add), formed in
/// `full` (1 x M.cols(), contiguous) and stored with one pass over the row of M: a row of a
/// column-major M is M.rows() entries apart, so each entry is written once.
template <class Scalar, class Compact>
inline void scatter_row(const Compact& compact, Index k, const std::vector<int>& columns,
                        Matrix<Scalar>& M, Index row, RowVector<Scalar>& full) {
  full.setZero(M.cols());  // no allocation once sized
  for (std::size_t j = 0; j < columns.size(); ++j) {
    full(columns[j]) += compact(k, static_cast<Index>(j));
  }
  M.row(row) = full;
}
/// dw/dq (1 x nq, scattered by the pair's columns) of w = the sum of T's entries (triangle: a
/// self pair's i < j - 1 only, each non-neighbouring segment pair once) by the chain rule on the
/// points: dw/dP = the sum of every entry's gradient blocks at its four points (3N per chain),
/// then dw/dq = dw/dP' dP/dq per chain: O(12 n1 n2 + 3N nq) instead of the O(n1 n2 nq) of
/// summing the columns of dT_dq (= 1' dT_dq to rounding). dw_dP_a / dw_dP_b / compact: scratch.
template <class Scalar>
inline void writhe_sum_gradient(const WritheGradients<Scalar>& G, const Matrix<Scalar>& dPa_dq,
                                const Matrix<Scalar>& dPb_dq, bool self, bool triangle,
                                const std::vector<int>& columns, RowVector<Scalar>& out,
                                Vector<Scalar>& dw_dP_a, Vector<Scalar>& dw_dP_b,
                                Vector<Scalar>& compact) {
  const Index n1 = G.n1, n2 = G.n2, ld = G.g.rows();
  const Index rows_a = dPa_dq.rows(), rows_b = self ? dPa_dq.rows() : dPb_dq.rows();
  if (dw_dP_a.size() < rows_a) dw_dP_a.resize(rows_a);
  if (dw_dP_b.size() < rows_b) dw_dP_b.resize(rows_b);
  auto wa = dw_dP_a.head(rows_a);
  auto wb = self ? dw_dP_a.head(rows_a) : dw_dP_b.head(rows_b);  // a self pair: one chain
  wa.setZero();
  wb.setZero();
  const Scalar* g = G.g.data();
  if (triangle) {
    for (Index j = 2; j < n2; ++j) {
      for (Index i = 0; i < std::min(n1, j - 1); ++i) {
        const Scalar* gr = g + i + n1 * j;
        for (int x = 0; x < 6; ++x) wa(3 * i + x) += gr[x * ld];       // points i, i+1 of a
        for (int x = 0; x < 6; ++x) wb(3 * j + x) += gr[(6 + x) * ld];  // points j, j+1 of b
      }
    }
  } else {
    // gradient column c seen as n1 x n2 (entry (i, j) of T): points of a gather its row sums,
    // points of b its column sums
    using Block = Eigen::Map<const Matrix<Scalar>>;
    using Strided = Eigen::Map<Vector<Scalar>, 0, Eigen::InnerStride<3>>;
    for (int x = 0; x < 3; ++x) {
      Strided(wa.data() + x, n1) += Block(g + x * ld, n1, n2).rowwise().sum();            // point i
      Strided(wa.data() + 3 + x, n1) += Block(g + (3 + x) * ld, n1, n2).rowwise().sum();  // i + 1
      Strided(wb.data() + x, n2) += Block(g + (6 + x) * ld, n1, n2).colwise().sum().transpose();
      Strided(wb.data() + 3 + x, n2) += Block(g + (9 + x) * ld, n1, n2).colwise().sum().transpose();
    }
  }
  const Index nqa = dPa_dq.cols(), nqb = self ? 0 : dPb_dq.cols();
  if (compact.size() < nqa + nqb) compact.resize(nqa + nqb);
  compact.head(nqa).noalias() = dPa_dq.transpose() * wa;
  if (nqb > 0) compact.segment(nqa, nqb).noalias() = dPb_dq.transpose() * wb;
  out.setZero();
  for (std::size_t c = 0; c < columns.size(); ++c) out(columns[c]) += compact(static_cast<Index>(c));
}
/// The sum over i < j - 1 of an n x n self-writhe matrix: each non-neighbouring segment pair
/// once (half of self_writhe, which counts both triangles).
// The drop rule of a bounded row (a penetration row, a writhe bound): over the whole trust region
// |dq_k| <= max_step a row moves by at most reach = 1.01 max_step ||row||_1 (the 1.01 covers the
// solver's feasibility tolerance on the bounds), so a row with |value| + reach < the backed-off
// bound max(bound - margin, 0) cannot become active and is dropped (unless a certification
// tightened it). One definition for the assembly and for jacobian_read's bound of it.

/// max(bound - margin, 0): the bound the rows are held to (the margin absorbs the second-order
/// error of the linear prediction).
template <class Scalar>
inline Scalar backed_off_bound(Scalar bound, Scalar margin) {
  return std::max(bound - margin, Scalar(0));
}

/// The largest |row dq| the trust region admits, from the row's 1-norm: (norm max_step) 1.01.
template <class Scalar>
inline Scalar row_reach_of_norm(Scalar row_l1, Scalar max_step) {
  return row_l1 * max_step * Scalar(1.01);
}

/// True when the row cannot become active (false for NaN: a NaN row is kept).
template <class Scalar>
inline bool row_inactive(Scalar value, Scalar reach, Scalar backed_off) {
  return std::abs(value) + reach < backed_off;
}

template <class Scalar>
inline Scalar triangle_sum(const Matrix<Scalar>& T) {
  const Index n = T.cols();
  Scalar sum(0);
  for (Index j = 2; j < n; ++j) {
    for (Index i = 0; i + 1 < j; ++i) sum += T(i, j);
  }
  return sum;
}

// ----- the model of one frame -----

template <class Scalar>
struct Chain {
  Index num_points = 0;
  std::vector<int> columns;  // coordinate of q behind each column of dP_dq
  Matrix3X<Scalar> points;   // 3 x N
  Matrix<Scalar> dP_dq;      // 3N x columns.size()
  RowMajorMatrix<Scalar> dP_dq_rows;  // dP_dq row-major, as chain_rule_rows reads it (evaluate)
  Vector<Scalar> dP_dq_row_sums;      // sum_c |dP_dq(r, c)| per row r (3N): reach bounds
  bool valid = false;
  Scalar length = Scalar(0);        // chain_length(points) (far-pair rule)
  Scalar displacement = Scalar(0);  // max over points of |dP_dq dq| (far-pair rule)
  Vector<Scalar> dq_columns;        // dq on `columns`
  Vector<Scalar> point_motion;      // dP_dq dq (3N)
  Vector<Scalar> point_speed;       // |dP_dq dq| per point (N)
  Scalar radius = Scalar(0);        // capsule radius of the distance guard
  Matrix3X<Scalar> trial_points;    // the points a trial dq gives (certification)
  /// dP_dq dq of the step's answer, N x 3 (row k: point k's motion): predict_pairs.
  Eigen::Matrix<Scalar, Eigen::Dynamic, 3> motion_by_point;
};

/// Tracking: a target writhe matrix (and, when bounded, the penetration rows). Guard: the
/// penetration rows only. WritheSumOnly: only the total writhe sum T is used (by writhe tracking
/// tasks or writhe bounds); no rows of its own. A self pair (a == b) is always WritheSumOnly.
enum class PairKind { Tracking, Guard, WritheSumOnly };

template <class Scalar>
struct Pair {
  int a = 0, b = 0;
  // a chain with itself (a == b): T = self_writhe_matrix (n x n, symmetric), w its sum over
  // i < j - 1, columns the chain's once; never tracked, bounded or skipped by the far-pair rule
  bool self = false;
  PairKind kind = PairKind::Tracking;
  Scalar weight = Scalar(1);
  bool bounded = true;  // penetration rows |T + J_T dq| <= max(s, |T|)
  Index n1 = 0, n2 = 0;
  Matrix<Scalar> T, target, predicted;
  RowMajorMatrix<Scalar> dT_dq;    // (n1 n2) x columns.size(), compact, row-major; formed
                                   // only when a row reads it (form_needed_jacobians)
  bool dT_dq_current = false;      // dT_dq is this frame's
  WritheGradients<Scalar> dT_dP;   // the entries' gradient blocks (n1 n2) x 12 (jacobian.hpp)
  std::vector<int> columns;        // a's columns, then b's
  Vector<Scalar> dq_columns;       // dq on `columns`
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
  bool distance_guard_requested = true;  // guarded unless the user opted out (set_distance_guard)
  bool distance_guard = true;     // requested and GuardSettings::enabled (set by the step's shape)
  step_guard::PairGuard<Scalar> guard;
  Matrix<Scalar> trial_T;         // the writhe matrix at trial points (certification)
  Matrix<Scalar> penetration_tightening;  // subtracted from penetration bounds by re-solves
  Scalar bound_tightening = Scalar(0);  // subtracted from a writhe bound's limit by re-solves

  /// Whether T and dT_dq are needed (false only for a self pair that only the distance guard uses).
  bool uses_writhe() const { return kind == PairKind::Tracking || bounded || needs_sum; }
  /// The pair's w of a writhe matrix T of it: the sum of T, for a self pair one triangle's.
  Scalar writhe_sum(const Matrix<Scalar>& M) const { return self ? triangle_sum(M) : M.sum(); }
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

/// lower <= K dq <= upper (K m x nq; entries of lower / upper may be -+inf). Hard: rows of C;
/// Soft: lower <= K dq + sigma <= upper with weight/2 |sigma|^2 in the objective.
template <class Scalar>
struct InequalityRows {
  Index m = 0;
  KinematicMode mode = KinematicMode::Hard;
  Scalar weight = Scalar(1);
  Matrix<Scalar> K;
  Vector<Scalar> lower, upper;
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
  std::vector<InequalityRows<Scalar>> inequality_tasks;
  Vector<Scalar> lower_limits, upper_limits;  // empty: no joint limits
  Vector<Scalar> step_lower, step_upper;      // empty: no per-coordinate step limits
  Vector<Scalar> metric_diagonal;             // nq: W = diag(.) (empty: the identity)
  Matrix<Scalar> metric_dense;                // nq x nq SPD W (empty: diagonal or identity)

  Index tracking_rows = 0, penetration_rows = 0, hard_rows = 0, soft_rows = 0, bound_rows = 0;
  Index guard_rows = 0;                                       // capacity: n1 n2 per guarded pair
  Index hard_inequality_rows = 0, soft_inequality_rows = 0;

  /// Scratch of evaluate_pair, sized by shape() (no allocation per frame): writhe_sum_gradient's
  /// vectors.
  struct EvaluationScratch {
    Vector<Scalar> dw_dP_a, dw_dP_b;     // dw / d(points) of a and b (writhe_sum_gradient)
    Vector<Scalar> compact_dw_dq;        // dw / d(the pair's columns)
  };
  EvaluationScratch scratch;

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
    tracking_rows = penetration_rows = hard_rows = soft_rows = guard_rows = 0;
    hard_inequality_rows = soft_inequality_rows = 0;
    for (Pair<Scalar>& p : pairs) {
      const Chain<Scalar>& ca = chains[static_cast<std::size_t>(p.a)];
      const Chain<Scalar>& cb = chains[static_cast<std::size_t>(p.b)];
      const Index r = p.n1 * p.n2;
      // zero-filled: a pair skipped by the far-pair rule keeps these (finite) values
      p.T.setZero(p.n1, p.n2);
      p.predicted.setZero(p.n1, p.n2);
      p.dT_dq.setZero(r, p.self ? ca.dP_dq.cols() : ca.dP_dq.cols() + cb.dP_dq.cols());
      // sized here, so that a pair first evaluated later (far-pair rule) does not allocate
      detail::resize_gradients(p.dT_dP, p.n1, p.n2, p.self ? Index(0) : ca.num_points,
                               p.self ? ca.num_points : ca.num_points + cb.num_points);
      p.columns = ca.columns;
      if (!p.self) p.columns.insert(p.columns.end(), cb.columns.begin(), cb.columns.end());
      p.dq_columns.setZero(static_cast<Index>(p.columns.size()));
      p.dw_dq.setZero(nq);
      p.predicted_valid = false;
      if (p.kind == PairKind::Tracking) tracking_rows += r;
      if (p.bounded) penetration_rows += r;
      if (p.distance_guard) {
        p.guard.resize(p.n1, p.n2);
        guard_rows += r;
      }
      p.trial_T.setZero(p.n1, p.n2);
      p.penetration_tightening.setZero(p.n1, p.n2);
      p.bound_tightening = Scalar(0);
    }
    for (const InequalityRows<Scalar>& k : inequality_tasks) {
      (k.mode == KinematicMode::Hard ? hard_inequality_rows : soft_inequality_rows) += k.m;
    }
    tracking_rows += static_cast<Index>(writhe_tasks.size());
    bound_rows = static_cast<Index>(writhe_bounds.size());
    for (const KinematicRows<Scalar>& k : kinematic_tasks) {
      (k.mode == KinematicMode::Hard ? hard_rows : soft_rows) += k.m;
    }
    Index point_rows = 0, pair_columns = 0;
    for (const Chain<Scalar>& c : chains) point_rows = std::max(point_rows, c.dP_dq.rows());
    for (const Pair<Scalar>& p : pairs) pair_columns = std::max(pair_columns, p.dT_dq.cols());
    scratch.dw_dP_a.resize(point_rows);
    scratch.dw_dP_b.resize(point_rows);
    scratch.compact_dw_dq.resize(pair_columns);
    for (Chain<Scalar>& c : chains) {
      c.dP_dq_rows.setZero(c.dP_dq.rows(), c.dP_dq.cols());
      c.dP_dq_row_sums.setZero(c.dP_dq.rows());
      c.dq_columns.setZero(c.dP_dq.cols());
      c.point_motion.setZero(3 * c.num_points);
      c.point_speed.setZero(c.num_points);
      c.trial_points.setZero(3, c.num_points);
      c.motion_by_point.setZero(c.num_points, 3);
    }
  }
  Index max_chain_points() const {
    Index n = 0;
    for (const Chain<Scalar>& c : chains) n = std::max(n, c.num_points);
    return n;
  }
};

// ----- evaluation: writhe matrices, compact Jacobians, sums -----

/// Each chain's dP_dq copied row-major (chain_rule_rows reads it so) and its rows' absolute
/// sums (the reach bounds of jacobian_read); once a frame, after the chains are set.
template <class Scalar>
inline void prepare_chain_rows(StepModel<Scalar>& model) {
  for (Chain<Scalar>& c : model.chains) {
    c.dP_dq_rows = c.dP_dq;
    c.dP_dq_row_sums = c.dP_dq.cwiseAbs().rowwise().sum();
  }
}

/// T, the gradient blocks dT_dP and w of pair p (and dw_dq when a writhe task or bound uses w);
/// the largest deviation of T from last frame's prediction goes into prediction_error when that
/// prediction is valid. dT_dq is left for form_pair_jacobian (p.dT_dq_current = false). A self
/// pair: T = self_writhe_matrix (n x n), w and dw_dq over the non-neighbouring pairs i < j - 1.
template <class Scalar>
inline void evaluate_pair(StepModel<Scalar>& model, Pair<Scalar>& p, bool have_prediction,
                          WritheWorkspace<Scalar>& writhe_workspace, Scalar& prediction_error) {
  const Chain<Scalar>& A = model.chains[static_cast<std::size_t>(p.a)];
  const Chain<Scalar>& B = model.chains[static_cast<std::size_t>(p.b)];
  typename StepModel<Scalar>::EvaluationScratch& scratch = model.scratch;
  WritheGradients<Scalar>& gradients = p.dT_dP;
  p.dT_dq_current = false;
  if (p.self) {
    if (!p.uses_writhe()) return;  // only the distance guard: T stays 0
    self_writhe_matrix_into(A.points, p.T, writhe_workspace);
    if (have_prediction && p.predicted_valid) {
      prediction_error = std::max(prediction_error, (p.T - p.predicted).cwiseAbs().maxCoeff());
    }
    self_writhe_matrix_gradients_into(A.points, gradients, writhe_workspace);
    p.w = triangle_sum(p.T);
    if (p.needs_sum) {
      writhe_sum_gradient(gradients, A.dP_dq, A.dP_dq, true, true, p.columns, p.dw_dq, scratch.dw_dP_a,
                          scratch.dw_dP_b, scratch.compact_dw_dq);
    }
    return;
  }
  writhe_matrix_into(A.points, B.points, p.T, writhe_workspace);
  if (have_prediction && p.predicted_valid) {
    prediction_error = std::max(prediction_error, (p.T - p.predicted).cwiseAbs().maxCoeff());
  }
  writhe_matrix_gradients_into(A.points, B.points, gradients, writhe_workspace);
  p.w = p.T.sum();
  if (p.needs_sum) {
    writhe_sum_gradient(gradients, A.dP_dq, B.dP_dq, false, false, p.columns, p.dw_dq, scratch.dw_dP_a,
                        scratch.dw_dP_b, scratch.compact_dw_dq);
  }
}

/// dT_dq of an evaluated pair into out (eq. (9)'s J_T on the pair's own coordinates: a's
/// columns, then b's; a self pair's both segments move with the chain's J) by the chain rule on
/// the gradient blocks and the chains' row-major dP_dq (prepare_chain_rows).
template <class Scalar>
inline void pair_jacobian_into(const StepModel<Scalar>& model, const Pair<Scalar>& p,
                               RowMajorMatrix<Scalar>& out) {
  const Chain<Scalar>& A = model.chains[static_cast<std::size_t>(p.a)];
  const Chain<Scalar>& B = model.chains[static_cast<std::size_t>(p.b)];
  detail::chain_rule_rows(p.dT_dP, A.dP_dq_rows, p.self ? A.dP_dq_rows : B.dP_dq_rows, p.self, out);
}
template <class Scalar>
inline void form_pair_jacobian(const StepModel<Scalar>& model, Pair<Scalar>& p) {
  pair_jacobian_into(model, p, p.dT_dq);
  p.dT_dq_current = true;
}

/// Whether the QP assembled next (StepQpAssembly::assemble with `relaxed`) reads pair p's dT_dq:
/// its tracking rows, or a penetration row the drop rule (row_inactive) keeps. The row's 1-norm
/// ||row of dT_dq||_1 is bounded here without the row, by the triangle inequality over its
/// twelve terms: sum_e |g_e| ||row e of dP_dq||_1 (inflated by the rounding of both sums), so
/// a pair this calls unread has every row dropped by the rule as well.
template <class Scalar>
inline bool jacobian_read(const StepModel<Scalar>& model, const Pair<Scalar>& p,
                          const StepSettings<Scalar>& settings, bool relaxed) {
  if (p.kind == PairKind::Tracking) return true;
  if (!p.bounded) return false;
  const Scalar step = settings.max_step;
  if (!settings.drop_inactive_rows || !(step < std::numeric_limits<Scalar>::infinity())) return true;
  if (!relaxed && (p.penetration_tightening.array() != Scalar(0)).any()) return true;
  const Chain<Scalar>& A = model.chains[static_cast<std::size_t>(p.a)];
  const Chain<Scalar>& B = model.chains[static_cast<std::size_t>(p.b)];
  const Scalar backed_off =
      backed_off_bound<Scalar>(settings.penetration_bound, settings.penetration_bound_margin);
  const Index terms = p.dT_dq.cols() + 16;
  const Scalar inflate = Scalar(1) + Scalar(4 * terms) * std::numeric_limits<Scalar>::epsilon();
  const Index ld = p.dT_dP.g.rows();
  const Scalar* g = p.dT_dP.g.data();
  const Scalar* na = A.dP_dq_row_sums.data();
  const Scalar* nb = B.dP_dq_row_sums.data();
  for (Index j = 0; j < p.n2; ++j) {
    for (Index i = 0; i < p.n1; ++i) {
      const Index r = i + p.n1 * j;
      Scalar sum(0);
      for (int x = 0; x < 6; ++x) {  // points i, i + 1 of a: rows 3i .. 3i + 5
        sum += std::abs(g[r + x * ld]) * na[3 * i + x];
      }
      for (int x = 0; x < 6; ++x) {  // points j, j + 1 of b
        sum += std::abs(g[r + (6 + x) * ld]) * nb[3 * j + x];
      }
      const Scalar reach = row_reach_of_norm<Scalar>(sum * inflate, step);
      if (!row_inactive<Scalar>(p.T(i, j), reach, backed_off)) {
        return true;  // NaN: read
      }
    }
  }
  return false;
}

/// Forms dT_dq of every evaluated pair whose next QP reads it (jacobian_read) and that does not
/// have this frame's yet; the others stay unformed (their rows are all dropped). Returns the
/// number it formed.
template <class Scalar>
inline Index form_needed_jacobians(StepModel<Scalar>& model, const StepSettings<Scalar>& settings,
                                   bool relaxed) {
  Index formed = 0;
  for (Pair<Scalar>& p : model.pairs) {
    if (p.skipped || p.dT_dq_current || (p.self && !p.uses_writhe())) continue;
    if (jacobian_read(model, p, settings, relaxed)) {
      form_pair_jacobian(model, p);
      ++formed;
    }
  }
  return formed;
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

/// c.point_motion = dP_dq dq (3N) for a full dq (nq entries), gathered on the chain's columns
/// into c.dq_columns first; false (point_motion untouched) for a chain without columns.
template <class Scalar, class DQ>
inline bool chain_point_motion(Chain<Scalar>& c, const Eigen::MatrixBase<DQ>& dq) {
  if (c.dP_dq.cols() == 0) return false;
  gather_columns(dq, c.columns, c.dq_columns);
  c.point_motion.noalias() = c.dP_dq * c.dq_columns;
  return true;
}

/// The first-order motion of every chain under dq (the QP's candidate, nq entries): dP_dq dq,
/// each point's displacement |.| and the chain's largest.
template <class Scalar, class DQ>
inline void update_point_motion(StepModel<Scalar>& model, const Eigen::MatrixBase<DQ>& dq) {
  for (Chain<Scalar>& c : model.chains) {
    c.displacement = Scalar(0);
    c.point_speed.setZero();
    if (!chain_point_motion(c, dq)) continue;
    for (Index k = 0; k < c.num_points; ++k) {
      c.point_speed(k) = c.point_motion.template segment<3>(3 * k).norm();
      c.displacement = std::max(c.displacement, c.point_speed(k));
    }
  }
}

/// After a solve with skipped pairs (update_point_motion first): a skipped pair whose chains
/// could come within far_distance (box distance minus both displacements) is put back
/// (restored). Returns whether any was.
template <class Scalar>
inline bool restore_approached_pairs(StepModel<Scalar>& model, Scalar far_distance,
                                     StepReport<Scalar>& report) {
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

/// The guard's distances for a pair: contact r_a + r_b, d_safe, activation, damping, recover.
template <class Scalar>
inline step_guard::GuardLimits<Scalar> guard_limits(const StepModel<Scalar>& model,
                                                    const Pair<Scalar>& p,
                                                    const StepSettings<Scalar>& settings) {
  step_guard::GuardLimits<Scalar> lim;
  lim.contact = model.chains[static_cast<std::size_t>(p.a)].radius +
                model.chains[static_cast<std::size_t>(p.b)].radius;
  lim.safe = lim.contact + settings.guard.margin;
  lim.activation = std::max(settings.guard.activation, settings.guard.margin);
  lim.damping = settings.guard.damping;
  lim.recover = settings.guard.recover;
  return lim;
}

/// After a solve (update_point_motion first): every guarded segment pair without a row whose
/// distance (or its lower bound) minus the first-order displacement of its four endpoints could
/// fall below d_safe gets a row. Returns whether any did.
template <class Scalar>
inline bool activate_approached_segments(StepModel<Scalar>& model,
                                         const StepSettings<Scalar>& settings) {
  bool any = false;
  for (Pair<Scalar>& p : model.pairs) {
    if (!p.distance_guard || p.skipped) continue;
    const Chain<Scalar>& A = model.chains[static_cast<std::size_t>(p.a)];
    const Chain<Scalar>& B = model.chains[static_cast<std::size_t>(p.b)];
    if (A.displacement + B.displacement == Scalar(0)) continue;
    const step_guard::GuardLimits<Scalar> lim = guard_limits(model, p, settings);
    for (Index j = 0; j < p.n2; ++j) {
      const Scalar vb = std::max(B.point_speed(j), B.point_speed(j + 1));
      for (Index i = 0; i < p.n1; ++i) {
        const Index k = i + p.n1 * j;
        if (p.guard.state[static_cast<std::size_t>(k)] != step_guard::SegmentPairState::Far) continue;
        const Scalar va = std::max(A.point_speed(i), A.point_speed(i + 1));
        if (p.guard.distance(k) - va - vb < lim.safe) {
          step_guard::activate(A.points, B.points, lim, k, p.guard);
          any = true;
        }
      }
    }
  }
  return any;
}

// ----- eq. (9) as a QP -----

/// Row ranges of C, in order: penetration rows, writhe bounds, guard rows, inequality rows.
struct RowLayout {
  Index penetration = 0, bounds = 0, guard = 0, inequality = 0, end = 0;
  int block_of(Index row) const {  // 0 penetration, 1 writhe bound, 2 guard, 3 inequality
    return row < bounds ? 0 : row < guard ? 1 : row < inequality ? 2 : 3;
  }
};

/// Writes the QP of one frame over x = [dq (nq); sigma (slacks of the soft inequality rows)]:
/// H = diag(W, w_sigma) + G'G (DiagonalPlusGram, J = G; W the metric, default the identity; a
/// dense metric W gives a Dense H = blockdiag(W, w_sigma) + G'G), g = G'e, the hard kinematic
/// rows as A x = b, the penetration rows, writhe bounds, guard rows and inequality rows as
/// l <= C x <= u, joint limits and the trust region as bounds on dq. relaxed: hard kinematic and
/// hard inequality rows become soft (weight fallback_kinematic_weight) and guard rows never ask
/// for more than "not closer". Pairs in contact add their push-out to g. Owns the residual e and the "C filled" flags, so that repeated
/// calls with one shape allocate nothing.
template <class Scalar>
class StepQpAssembly {
 public:
  /// Penetration and writhe-bound rows with finite bounds and those dropped (infinite bounds),
  /// and guard rows, in the last assemble().
  Index live_rows() const noexcept { return live_rows_; }
  Index dropped_rows() const noexcept { return dropped_rows_; }
  Index guard_rows() const noexcept { return guard_rows_; }
  const RowLayout& layout() const noexcept { return layout_; }
  /// A new shape: C is zero-filled again on the next assemble of each problem.
  void reset() noexcept { c_filled_[0] = c_filled_[1] = false; }

  void assemble(const StepModel<Scalar>& model, const StepSettings<Scalar>& settings,
                const Eigen::Ref<const Vector<Scalar>>& q, QpProblem<Scalar>& p, bool relaxed) {
    const int which = relaxed ? 1 : 0;
    const Index nq = model.nq;
    const Index slacks = model.soft_inequality_rows + (relaxed ? model.hard_inequality_rows : 0);
    const Index n = nq + slacks;
    const Index hard = relaxed ? 0 : model.hard_rows;
    const Index gram = model.tracking_rows + model.soft_rows + (relaxed ? model.hard_rows : 0);
    layout_.penetration = 0;
    layout_.bounds = model.penetration_rows;
    layout_.guard = layout_.bounds + model.bound_rows;
    layout_.inequality = layout_.guard + model.guard_rows;
    layout_.end = layout_.inequality + model.hard_inequality_rows + model.soft_inequality_rows;
    const Index crows = layout_.end;
    const bool dense_metric = model.metric_dense.rows() == nq && nq > 0;
    p.hessian_form = dense_metric ? QpHessianForm::Dense : QpHessianForm::DiagonalPlusGram;
    p.d.resize(n);
    if (model.metric_diagonal.size() == nq) {
      p.d.head(nq) = model.metric_diagonal;
    } else {
      p.d.head(nq).setOnes();
    }
    p.J.resize(gram, n);
    residual_.resize(gram);
    p.g.resize(n);
    p.A.resize(hard, n);
    p.b.resize(hard);
    if (p.C.rows() != crows || p.C.cols() != n || !c_filled_[which]) {
      // once per shape: free rows keep finite values from here on. A fresh large C is advised
      // huge pages before its first touch: a row of the column-major C is crows entries apart
      // (64 KB for octopus288's 8,092 rows), a page per entry with 4 KB pages.
      const Scalar* before = p.C.data();
      p.C.resize(crows, n);
      if (p.C.data() != before) {
        advise_fresh_allocation(p.C.data(), sizeof(Scalar) * static_cast<std::size_t>(p.C.size()));
      }
      p.C.setZero();
      c_filled_[which] = true;
    }
    p.l.resize(crows);
    p.u.resize(crows);
    p.lb.resize(n);
    p.ub.resize(n);
    dropped_rows_ = 0;
    guard_rows_ = 0;
    push_gradient_.setZero(n);
    Index gram_row = 0, c_row = 0;
    for (const Pair<Scalar>& pair : model.pairs) {
      if (pair.kind == PairKind::Tracking) add_tracking_rows(pair, p, gram_row);
      if (pair.bounded) add_penetration_rows(pair, settings, relaxed, p, c_row);
    }
    for (const WritheBound<Scalar>& bound : model.writhe_bounds) {
      const Pair<Scalar>& pair = model.pairs[static_cast<std::size_t>(bound.pair)];
      add_writhe_bound_row(pair, bound.limit, relaxed ? Scalar(0) : pair.bound_tightening,
                           settings, p, c_row);
    }
    for (const Pair<Scalar>& pair : model.pairs) {
      if (pair.distance_guard) add_guard_rows(model, pair, relaxed, p, c_row);
    }
    Index slack = nq;
    for (const InequalityRows<Scalar>& k : model.inequality_tasks) {
      const bool soft = k.mode == KinematicMode::Soft || relaxed;
      for (Index i = 0; i < k.m; ++i, ++c_row) {
        p.C.row(c_row).head(nq) = k.K.row(i);
        if (soft) {
          p.C(c_row, slack) = Scalar(1);
          p.d(slack) = k.mode == KinematicMode::Soft ? k.weight : settings.fallback_kinematic_weight;
          ++slack;
        }
        p.l(c_row) = k.lower(i);
        p.u(c_row) = k.upper(i);
      }
    }
    // Writhe tracking rows: sqrt(weight) (sum_k c_k dw_dq_k) dq ~ -sqrt(weight) (value - target).
    for (const WritheTask<Scalar>& t : model.writhe_tasks) {
      const Scalar sw = std::sqrt(t.weight);
      p.J.row(gram_row).setZero();
      for (const auto& term : t.terms) {
        p.J.row(gram_row).head(nq) +=
            (sw * term.second) * model.pairs[static_cast<std::size_t>(term.first)].dw_dq;
      }
      residual_(gram_row) = sw * (t.value - t.target);
      ++gram_row;
    }
    Index a_row = 0;
    for (const KinematicRows<Scalar>& k : model.kinematic_tasks) {
      if (k.mode == KinematicMode::Hard && !relaxed) {
        p.A.middleRows(a_row, k.m).leftCols(nq) = k.K;
        p.A.middleRows(a_row, k.m).rightCols(slacks).setZero();
        p.b.segment(a_row, k.m) = k.r;
        a_row += k.m;
      } else {
        const Scalar w =
            k.mode == KinematicMode::Hard ? settings.fallback_kinematic_weight : k.weight;
        const Scalar sw = std::sqrt(w);
        p.J.middleRows(gram_row, k.m).leftCols(nq) = sw * k.K;
        p.J.middleRows(gram_row, k.m).rightCols(slacks).setZero();
        residual_.segment(gram_row, k.m) = -sw * k.r;
        gram_row += k.m;
      }
    }
    // g = G' e (H = W + G'G, the 1/2-scaled objective of eq. (9) with delta eliminated).
    p.g.noalias() = p.J.transpose() * residual_;
    p.g += push_gradient_;
    if (dense_metric) {
      // H = blockdiag(W, diag(slack weights)) + G'G, formed densely (a dense W has no
      // diagonal-plus-Gram form)
      p.H.resize(n, n);
      p.H.setZero();
      p.H.template selfadjointView<Eigen::Lower>().rankUpdate(p.J.transpose());
      p.H.template triangularView<Eigen::StrictlyUpper>() = p.H.transpose();
      p.H.topLeftCorner(nq, nq) += model.metric_dense;
      for (Index i = nq; i < n; ++i) p.H(i, i) += p.d(i);
    }
    add_bounds(model, settings, q, p);
    live_rows_ = model.penetration_rows + model.bound_rows - dropped_rows_;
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
                            bool relaxed, QpProblem<Scalar>& p, Index& c_row) {
    const Scalar inf = std::numeric_limits<Scalar>::infinity();
    const Scalar s = settings.penetration_bound;
    const Scalar backed_off = backed_off_bound<Scalar>(s, settings.penetration_bound_margin);
    const Scalar step = settings.max_step;
    const Index r = pair.n1 * pair.n2;
    if (pair.skipped || !pair.dT_dq_current) {
      // far-pair rule, or every row dropped by the rule (form_needed_jacobians left dT_dq
      // unformed): free rows, not read by the solver; C keeps finite stale values there
      p.l.segment(c_row, r).setConstant(-inf);
      p.u.segment(c_row, r).setConstant(inf);
      dropped_rows_ += r;
      c_row += r;
      return;
    }
    const bool may_drop = settings.drop_inactive_rows && step < inf;
    if (may_drop) row_reach(pair.dT_dq, step, row_reach_);
    for (Index j = 0; j < pair.n2; ++j) {
      for (Index i = 0; i < pair.n1; ++i) {
        const Index k = i + pair.n1 * j, row = c_row + k;
        const Scalar t = pair.T(i, j);
        const Scalar tightening = relaxed ? Scalar(0) : pair.penetration_tightening(i, j);
        // the bound on the backed-off s (the margin absorbs the second-order error); a
        // certification re-solve tightens it, never below min(|T|, s - margin)
        Scalar bound = std::max(backed_off, std::abs(t));
        if (tightening > Scalar(0)) bound = std::max(bound - tightening, std::min(std::abs(t), backed_off));
        if (may_drop && tightening == Scalar(0) && row_inactive<Scalar>(t, row_reach_(k), backed_off)) {
          p.l(row) = -inf;  // a free row: C keeps finite stale values, never read
          p.u(row) = inf;
          ++dropped_rows_;
        } else {
          scatter_row(pair.dT_dq, k, pair.columns, p.C, row, full_row_);
          p.l(row) = -bound - t;
          p.u(row) = bound - t;
        }
      }
    }
    c_row += r;
  }

  /// Tangle avoidance: |w + dw_dq dq| <= max(limit - margin, |w|) (the relaxation rule on the
  /// backed-off limit: the margin absorbs the second-order error, so that the actual |w| stays
  /// <= limit), the same drop rule. A certification re-solve tightens the bound, never below
  /// min(|w|, limit - margin): dq = 0 stays feasible unless |w| is already inside the margin.
  void add_writhe_bound_row(const Pair<Scalar>& pair, Scalar limit, Scalar tightening,
                            const StepSettings<Scalar>& settings, QpProblem<Scalar>& p,
                            Index& c_row) {
    const Scalar inf = std::numeric_limits<Scalar>::infinity();
    const Index nq = pair.dw_dq.size();
    const Scalar backed_off = backed_off_bound<Scalar>(limit, settings.writhe_bound_margin);
    const Scalar w = std::abs(pair.w);
    bool drop = pair.skipped;
    if (!pair.skipped && settings.drop_inactive_rows && settings.max_step < inf) {
      drop = tightening == Scalar(0) &&
             row_inactive<Scalar>(w, reach(pair.dw_dq, settings.max_step), backed_off);
    }
    if (drop) {
      // a free row (skipped or proven inactive): C keeps finite stale values, never read; not
      // written, as a row of the column-major C is nq cache lines apart
      p.l(c_row) = -inf;
      p.u(c_row) = inf;
      ++dropped_rows_;
    } else {
      p.C.row(c_row).head(nq) = pair.dw_dq;
      Scalar bound = std::max(backed_off, w);
      if (tightening > Scalar(0)) bound = std::max(bound - tightening, std::min(w, backed_off));
      p.l(c_row) = -bound - pair.w;
      p.u(c_row) = bound - pair.w;
    }
    ++c_row;
  }

  /// The guard rows of a pair (step_guard.hpp): grad d . J dq >= lower (+ tightening); segment
  /// pairs without a row are free rows.
  void add_guard_rows(const StepModel<Scalar>& model, const Pair<Scalar>& pair, bool relaxed,
                      QpProblem<Scalar>& p, Index& c_row) {
    const Scalar inf = std::numeric_limits<Scalar>::infinity();
    const Index r = pair.n1 * pair.n2;
    const step_guard::PairGuard<Scalar>& g = pair.guard;
    if (pair.skipped) {
      p.l.segment(c_row, r).setConstant(-inf);
      p.u.segment(c_row, r).setConstant(inf);
      c_row += r;
      return;
    }
    const Chain<Scalar>& A = model.chains[static_cast<std::size_t>(pair.a)];
    const Chain<Scalar>& B = model.chains[static_cast<std::size_t>(pair.b)];
    compact_guard_row_.resize(static_cast<Index>(pair.columns.size()));
    for (Index k = 0; k < r; ++k) {
      const Index row = c_row + k;
      if (g.state[static_cast<std::size_t>(k)] != step_guard::SegmentPairState::Row) {
        p.l(row) = -inf;
        p.u(row) = inf;
        continue;
      }
      step_guard::compact_row(A.dP_dq, B.dP_dq, pair.n1, pair.self, g, k, compact_guard_row_);
      scatter_row(compact_guard_row_.transpose(), 0, pair.columns, p.C, row, full_row_);
      Scalar lower = g.lower(k) + g.tightening(k);
      if (relaxed) lower = std::min(lower, Scalar(0));  // dq = 0 feasible
      p.l(row) = lower;
      p.u(row) = inf;
      ++guard_rows_;
      if (g.push(k) > Scalar(0)) {
        // in contact: -(push / |row|^2) row' in g, the step along the row that separates the
        // pair by `push` when nothing else acts
        const Scalar norm2 = full_row_.head(model.nq).squaredNorm();  // = |C.row(row)|^2 on dq
        if (norm2 > Scalar(0)) push_gradient_.head(model.nq) -= (g.push(k) / norm2) * full_row_.head(model.nq).transpose();
      }
    }
    c_row += r;
  }

  /// row_reach_of_norm of the row: the largest |row dq| the trust region admits (>= the merged
  /// row's when chains share coordinates: conservative).
  template <class Row>
  static Scalar reach(const Row& row, Scalar max_step) {
    return row_reach_of_norm<Scalar>(Scalar(row.cwiseAbs().sum()), max_step);
  }
  /// reach() of every row of M into out (M.rows() entries; a matrix without columns, a pair of
  /// constant chains, gives 0): each row's |entries| summed along the row (M is row-major).
  static void row_reach(const RowMajorMatrix<Scalar>& M, Scalar max_step, Vector<Scalar>& out) {
    const Index rows = M.rows();
    if (out.size() < rows) out.resize(rows);
    auto sums = out.head(rows);
    if (M.cols() == 0) {
      sums.setZero();
      return;
    }
    for (Index r = 0; r < rows; ++r) {
      sums(r) = row_reach_of_norm<Scalar>(Scalar(M.row(r).cwiseAbs().sum()), max_step);
    }
  }

  /// Joint limits, the trust region and the step limits on dq (the tightest of the three); a
  /// coordinate outside its limits may not move further out. Slacks are free.
  static void add_bounds(const StepModel<Scalar>& model, const StepSettings<Scalar>& settings,
                         const Eigen::Ref<const Vector<Scalar>>& q, QpProblem<Scalar>& p) {
    const Scalar inf = std::numeric_limits<Scalar>::infinity();
    const Index nq = model.nq;
    const bool limits = model.lower_limits.size() == nq && model.upper_limits.size() == nq;
    const bool step_limits = model.step_lower.size() == nq && model.step_upper.size() == nq;
    for (Index i = 0; i < nq; ++i) {
      Scalar lo = -settings.max_step, hi = settings.max_step;
      if (step_limits) {  // lo_i <= 0 <= hi_i (set_step_limits): the tighter box wins
        lo = std::max(lo, model.step_lower(i));
        hi = std::min(hi, model.step_upper(i));
      }
      if (limits) {
        lo = std::max(lo, model.lower_limits(i) - q(i));
        hi = std::min(hi, model.upper_limits(i) - q(i));
      }
      p.lb(i) = std::min(lo, Scalar(0));
      p.ub(i) = std::max(hi, Scalar(0));
    }
    p.lb.tail(p.lb.size() - nq).setConstant(-inf);
    p.ub.tail(p.ub.size() - nq).setConstant(inf);
  }

  Vector<Scalar> residual_;  // e of g = G'e
  Vector<Scalar> compact_guard_row_;
  RowVector<Scalar> full_row_;    // a row of C formed contiguously (scatter_row)
  Vector<Scalar> row_reach_;      // reach() of each row of a pair's dT_dq
  Vector<Scalar> push_gradient_;  // the guard's push-out term of g (pairs in contact)
  bool c_filled_[2] = {false, false};
  Index live_rows_ = 0, dropped_rows_ = 0, guard_rows_ = 0;
  RowLayout layout_;
};

// ----- after the solve: predictions and the report -----

/// predicted = T + J_T dq of every evaluated pair (valid for the next frame's prediction_error
/// when `solved`), as T + the sum over each entry's four points of its gradient block times the
/// point's motion dP_dq dq: 12 multiply-adds an entry (J_T dq to rounding) instead of a pass over
/// the entry's row of dT_dq.
template <class Scalar>
inline void predict_pairs(StepModel<Scalar>& model, const Vector<Scalar>& dq, bool solved) {
  for (Chain<Scalar>& c : model.chains) {
    if (!chain_point_motion(c, dq)) {
      c.motion_by_point.setZero();
      continue;
    }
    c.motion_by_point = Eigen::Map<const Matrix3X<Scalar>>(c.point_motion.data(), 3, c.num_points).transpose();
  }
  for (Pair<Scalar>& p : model.pairs) {
    if (p.skipped || !p.uses_writhe()) continue;
    const auto& ma = model.chains[static_cast<std::size_t>(p.a)].motion_by_point;
    const auto& mb = model.chains[static_cast<std::size_t>(p.b)].motion_by_point;
    const Index n1 = p.n1, ld = p.dT_dP.g.rows();
    const Scalar* g = p.dT_dP.g.data();
    for (Index j = 0; j < p.n2; ++j) {
      const Scalar* t = p.T.data() + n1 * j;
      Scalar* out = p.predicted.data() + n1 * j;
      const Scalar* gj = g + n1 * j;
      const Scalar mc[3] = {mb(j, 0), mb(j, 1), mb(j, 2)}, md[3] = {mb(j + 1, 0), mb(j + 1, 1), mb(j + 1, 2)};
      for (Index i = 0; i < n1; ++i) {
        Scalar sum = t[i];
        for (int x = 0; x < 3; ++x) {
          sum += gj[x * ld + i] * ma(i, x) + gj[(3 + x) * ld + i] * ma(i + 1, x);  // points i, i+1
          sum += gj[(6 + x) * ld + i] * mc[x] + gj[(9 + x) * ld + i] * md[x];       // points j, j+1
        }
        out[i] = sum;
      }
    }
    p.predicted_valid = solved;
  }
}

/// The errors, excesses and counts of StepReport for dq (after predict_pairs).
template <class Scalar>
inline void write_report(const StepModel<Scalar>& model, const StepSettings<Scalar>& settings,
                         const Vector<Scalar>& dq, const QpResult<Scalar>& result,
                         const RowLayout& layout, bool solved, StepReport<Scalar>& report) {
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
  Scalar inequality = 0;
  for (const InequalityRows<Scalar>& k : model.inequality_tasks) {
    if (k.mode != KinematicMode::Hard) continue;
    for (Index i = 0; i < k.m; ++i) {
      const Scalar v = k.K.row(i).dot(dq);
      inequality = std::max(inequality, std::max(k.lower(i) - v, v - k.upper(i)));
    }
  }
  report.inequality_residual = inequality;
  if (solved) {
    for (const QpActiveConstraint& a : result.active_set) {
      if (a.kind == QpConstraintKind::Bound) {
        if (a.index < model.nq) ++report.active_bounds;
        continue;
      }
      if (a.kind != QpConstraintKind::Inequality) continue;
      switch (layout.block_of(a.index)) {
        case 0:
          ++report.active_penetration;
          break;
        case 2:
          ++report.active_guard;
          break;
        case 3:
          ++report.active_inequality;
          break;
        default:
          break;
      }
    }
  }
}

}  // namespace step_qp
}  // namespace detail
}  // namespace topocoords
