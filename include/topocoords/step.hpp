// topocoords/step.hpp — one step of eq. (9) of Ho & Komura 2009: control in topology space.
//
// TopologyStep takes this frame's chains (points P, 3 x N, and point Jacobians dP/dq) and a list
// of tasks — pair tracking (eq. 9), guard pairs, total-writhe tracking (eq. 10), bundles
// (eq. 11), writhe bounds, self pairs (a chain against itself), kinematic rows, joint limits —
// builds one QP and solves it with any solver of the concept in qp.hpp. It returns dq; the caller
// applies it (q += dq) and sets the next frame's chains. solve() reads as: evaluate (writhe
// matrices, Jacobians, far-pair rule) -> assemble (detail/step_qp.hpp) -> solve -> fallbacks
// (hard rows relaxed, skipped pairs put back) -> report. docs/step.md has the formulation, the
// rows, the statuses and the frame loop.
//
// Bad input is a status (InvalidInput, dq = 0, the caller's state untouched); invalid chain or
// task indices are programming errors (TOPOCOORDS_ENSURE; the call then does nothing). After the
// first solve() with given sizes and tasks, solve() allocates nothing. Scalar: float, double or
// long double.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <chrono>
#include <cstddef>
#include <cmath>
#include <limits>
#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

#include "topocoords/coordinates.hpp"
#include "topocoords/desired.hpp"
#include "topocoords/detail/step_qp.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/qp.hpp"
#include "topocoords/qp/dual_active_set.hpp"
#include "topocoords/step_settings.hpp"
#include "topocoords/writhe.hpp"

namespace topocoords {

/// Everything of TopologyStep<Scalar, Solver> that does not depend on the solver: chains, tasks,
/// settings, evaluation, assembly, fallbacks, certification and the report. It is not used on
/// its own (its constructor is protected); TopologyStep adds the solver. Compiled once per Scalar
/// with topocoords/instantiate.hpp, so a step with another solver compiles only that solver.
template <class Scalar>
class TopologyStepBase {
  static_assert(std::is_floating_point<Scalar>::value,
                "TopologyStep needs float, double or long double (the QP is solved numerically)");

 public:
  using Index = Eigen::Index;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Matrix3X = Eigen::Matrix<Scalar, 3, Eigen::Dynamic>;
  using RowVector = Eigen::Matrix<Scalar, 1, Eigen::Dynamic>;
  using Clock = std::chrono::steady_clock;

  Index num_coordinates() const noexcept { return model_.nq; }
  StepSettings<Scalar>& settings() noexcept { return settings_; }
  const StepSettings<Scalar>& settings() const noexcept { return settings_; }

  // ------------------------------------------------------------------------------------------
  // Chains.

  /// A chain of N points whose Jacobian covers all nq coordinates: set_chain(c, P, J) with
  /// P 3 x N and J 3N x nq (chain_jacobian). Returns its index.
  int add_chain(Index num_points) {
    std::vector<int> all(static_cast<std::size_t>(model_.nq));
    for (Index i = 0; i < model_.nq; ++i) all[static_cast<std::size_t>(i)] = static_cast<int>(i);
    return add_chain(num_points, all);
  }
  /// A chain whose Jacobian is compact: J is 3N x columns.size(), column j = coordinate
  /// columns[j] (chain_jacobian_compact with columns = PointChain::coordinates()).
  int add_chain(Index num_points, const std::vector<int>& columns) {
    bool ok = num_points >= 2;
    for (int c : columns) ok = ok && c >= 0 && c < model_.nq;
    TOPOCOORDS_ENSURE(ok, "add_chain: needs >= 2 points and columns in [0, nq)");
    if (!ok) return -1;
    Chain ch;
    ch.num_points = num_points;
    ch.columns = columns;
    ch.points = Matrix3X::Zero(3, num_points);
    ch.dP_dq = Matrix::Zero(3 * num_points, static_cast<Index>(columns.size()));
    model_.chains.push_back(std::move(ch));
    invalidate();
    return static_cast<int>(model_.chains.size()) - 1;
  }
  /// An external partner of N points that does not depend on q: set_chain_points(c, P).
  int add_constant_chain(Index num_points) { return add_chain(num_points, std::vector<int>()); }

  /// The capsule radius of chain c for the distance guard (>= 0; default 0: a polyline): guarded
  /// pairs keep distance >= r_a + r_b + settings().guard.margin. A NaN or negative radius is
  /// recorded and makes the next solve() return InvalidInput.
  void set_chain_radius(int c, Scalar radius) {
    if (!check_chain(c)) return;
    chain(c).radius = radius;
  }
  Scalar chain_radius(int c) const {
    return valid_chain(c) ? model_.chains[static_cast<std::size_t>(c)].radius
                          : std::numeric_limits<Scalar>::quiet_NaN();
  }
  /// Opt a pair of chains out of (enabled = false) or back into the distance guard. Every pair
  /// that a task names is guarded by default; a pair no task names gets a guard pair (the eq. (7)
  /// penetration rows and the distance rows) when enabled is true. a == b: the chain against
  /// itself, its segment pairs |i - j| >= 2 (a chain of >= 3 segments with coordinates; a self
  /// pair no task names gets the distance rows only, no task index).
  void set_distance_guard(int a, int b, bool enabled) {
    const bool ok = valid_chain(a) && valid_chain(b) && (a != b || self_pair_ok(a));
    TOPOCOORDS_ENSURE(ok, "set_distance_guard: two different chains, or one chain of >= 3 "
                          "segments with coordinates");
    if (!ok) return;
    bool found = false;
    for (Pair& p : model_.pairs) {
      if ((p.a == a && p.b == b) || (p.a == b && p.b == a)) {
        p.distance_guard_requested = enabled;
        found = true;
      }
    }
    if (!found && enabled) {
      if (a == b) {
        new_pair(a, a, PairKind::WritheSumOnly, Scalar(0), false);
      } else {
        add_guard_pair(a, b);
      }
    }
    invalidate();
  }
  /// Whether the distance guard applies to chains a and b at the next solve().
  bool distance_guarded(int a, int b) const {
    if (!settings_.guard.enabled) return false;
    for (const Pair& p : model_.pairs) {
      if (((p.a == a && p.b == b) || (p.a == b && p.b == a)) && p.distance_guard_requested) return true;
    }
    return false;
  }

  /// This frame's points (3 x N) and Jacobian (3N x columns) of chain c. Wrong sizes or
  /// non-finite entries are recorded and make the next solve() return InvalidInput.
  template <class DP, class DJ>
  void set_chain(int c, const Eigen::MatrixBase<DP>& P, const Eigen::MatrixBase<DJ>& J) {
    if (!check_chain(c)) return;
    Chain& ch = chain(c);
    ch.valid = P.rows() == 3 && P.cols() == ch.num_points && J.rows() == 3 * ch.num_points &&
               J.cols() == ch.dP_dq.cols();
    if (!ch.valid) return;
    ch.points = P.template cast<Scalar>();
    ch.dP_dq = J.template cast<Scalar>();
    ch.valid = detail::all_finite(ch.points) && detail::all_finite(ch.dP_dq);
  }
  /// Points only (a constant chain, or a chain whose Jacobian is unchanged).
  template <class DP>
  void set_chain_points(int c, const Eigen::MatrixBase<DP>& P) {
    if (!check_chain(c)) return;
    Chain& ch = chain(c);
    ch.valid = P.rows() == 3 && P.cols() == ch.num_points;
    if (!ch.valid) return;
    ch.points = P.template cast<Scalar>();
    ch.valid = detail::all_finite(ch.points) && detail::all_finite(ch.dP_dq);
  }

  // ------------------------------------------------------------------------------------------
  // Tasks.

  /// Track a target writhe matrix between chains a and b (weight w_k of eq. (9)'s delta term;
  /// the paper's weight is 1). bounded: also bound |T + J_T dq| <= s on this pair. Two different
  /// chains: a chain with itself has no pair tracking (add_self_writhe_tracking tracks its sum).
  int add_pair_tracking(int a, int b, Scalar weight = Scalar(1), bool bounded = true) {
    return add_pair(a, b, PairKind::Tracking, weight, bounded);
  }
  /// Only the penetration rows of the pair (e.g. an arm against the torso). Chains that already
  /// form a pair (a tracked pair, or one a writhe task or bound uses) share its writhe matrix:
  /// the guard then bounds that pair, and writhe(task) is its matrix in that pair's order.
  int add_guard_pair(int a, int b) { return add_pair(a, b, PairKind::Guard, Scalar(0), true); }

  /// The target writhe matrix of a tracking task, n_a x n_b (does not allocate after the first).
  template <class D>
  void set_target(int task, const Eigen::MatrixBase<D>& target) {
    if (!check_tracking_task(task)) return;
    Pair& p = pair(task_of(task).index);
    const bool shape = target.rows() == p.n1 && target.cols() == p.n2;
    p.has_target = shape;
    if (!shape) return;
    p.target = target.template cast<Scalar>();
    p.has_target = p.target.allFinite();
  }
  /// The target as topology coordinates: T_d = desired_writhe_matrix(n_a, n_b, target), eq. (4).
  /// Allocates (desired_writhe_matrix returns a new matrix).
  void set_target(int task, const TopologyCoordinates<Scalar>& target) {
    if (!check_tracking_task(task)) return;
    const Pair& p = pair(task_of(task).index);
    set_target(task, desired_writhe_matrix<Scalar>(p.n1, p.n2, target));
  }
  /// Total-writhe tracking (eq. (10) for one loop, eq. (11) for a bundle's mean): one soft row
  ///   weight (sum_k c_k w(a_k, b_k) + sum_k c_k dw_k/dq dq - target)^2,
  /// w(a, b) = sum_ij T_ij of writhe_matrix(P_a, P_b) (symmetric in a, b). Set the target with
  /// set_writhe_target before the first solve; set_weight(task, 0) switches the row off. Pairs
  /// of two different chains (a chain with itself: add_self_writhe_tracking).
  int add_writhe_tracking(const std::vector<std::pair<int, int>>& pairs,
                          const std::vector<Scalar>& coefficients, Scalar weight = Scalar(1)) {
    bool ok = !pairs.empty() && pairs.size() == coefficients.size() && weight >= Scalar(0);
    for (const auto& ab : pairs) {
      ok = ok && valid_chain(ab.first) && valid_chain(ab.second) && ab.first != ab.second;
    }
    for (Scalar c : coefficients) ok = ok && std::isfinite(c);
    TOPOCOORDS_ENSURE(ok, "add_writhe_tracking: pairs of two different chains, one finite "
                          "coefficient each, weight >= 0");
    if (!ok) return -1;
    return add_writhe_task(pairs, coefficients, weight);
  }
  /// Self-writhe tracking of chain c (a rope, a tail, one long limb tangled with itself): one
  /// soft row weight (w_self + dw_self/dq dq - target)^2 with
  ///   w_self = sum_{i < j - 1} T_ij,   T = self_writhe_matrix(P_c)   (eq. (1), (2)),
  /// each non-neighbouring segment pair once (half of self_writhe(P_c), which counts both
  /// triangles; neighbours share a point and are never a pair). dw_self/dq (1 x nq) is the sum
  /// of the self-writhe gradients through J_c on both segments of each entry. The chain needs
  /// >= 3 segments and coordinates (not a constant chain); the self pair is distance-guarded
  /// unless set_distance_guard(c, c, false) follows. set_writhe_target / writhe_value /
  /// set_weight as for add_writhe_tracking.
  int add_self_writhe_tracking(int c, Scalar weight = Scalar(1)) {
    const bool ok = valid_chain(c) && self_pair_ok(c) && weight >= Scalar(0);
    TOPOCOORDS_ENSURE(ok, "add_self_writhe_tracking: a chain of >= 3 segments with coordinates "
                          "and a weight >= 0");
    if (!ok) return -1;
    return add_writhe_task({{c, c}}, {Scalar(1)}, weight);
  }
  /// The target of a writhe tracking task (finite; a NaN target makes solve() InvalidInput).
  void set_writhe_target(int task, Scalar target) {
    if (!check_kind(task, TaskKind::Writhe)) return;
    WritheTask& w = model_.writhe_tasks[static_cast<std::size_t>(task_of(task).index)];
    w.target = target;
    w.has_target = std::isfinite(target);
  }
  /// Tangle avoidance (section 3.3): the two-sided QP row |w(a, b) + dw| <= max(limit, |w(a, b)|)
  /// (relaxed like the penetration bound, so dq = 0 stays feasible when |w| already exceeds
  /// limit: it may shrink, not grow). The pair is subject to the far-pair rule. a == b bounds
  /// the self-writhe w_self of add_self_writhe_tracking (a chain of >= 3 segments with
  /// coordinates; never skipped by the far-pair rule), certified on actual values alike.
  int add_writhe_bound(int a, int b, Scalar limit = Scalar(0.5)) {
    const bool ok = valid_chain(a) && valid_chain(b) && (a != b || self_pair_ok(a)) &&
                    limit >= Scalar(0);
    TOPOCOORDS_ENSURE(ok, "add_writhe_bound: two different chains, or one chain of >= 3 "
                          "segments with coordinates, and a limit >= 0");
    if (!ok) return -1;
    WritheBound wb;
    wb.pair = sum_pair(a, b);
    wb.limit = limit;
    model_.writhe_bounds.push_back(wb);
    return add_task(TaskKind::Bound, static_cast<int>(model_.writhe_bounds.size()) - 1);
  }
  /// Bundle (eq. (11)): chain c tangles with the bundle chains b_1 .. b_M. The returned task is
  /// the mean writhe (1/M) sum_m w(c, b_m), tracked with `weight` towards set_writhe_target; M
  /// more rows keep the spread small: spread_weight (w(c, b_m) - mean)^2, each with target 0
  /// (set already). Returns the mean's task; the spread rows are tasks mean + 1 .. mean + M.
  int add_bundle_tracking(int c, const std::vector<int>& bundle, Scalar weight = Scalar(1),
                          Scalar spread_weight = Scalar(1)) {
    bool ok = valid_chain(c) && !bundle.empty() && weight >= Scalar(0) && spread_weight >= Scalar(0);
    for (int b : bundle) ok = ok && valid_chain(b) && b != c;
    TOPOCOORDS_ENSURE(ok, "add_bundle_tracking: a chain, a non-empty bundle of other chains, "
                          "weights >= 0");
    if (!ok) return -1;
    const Scalar M = static_cast<Scalar>(bundle.size());
    std::vector<std::pair<int, int>> pairs;
    pairs.reserve(bundle.size());
    for (int b : bundle) pairs.emplace_back(c, b);
    const int mean = add_writhe_tracking(pairs, std::vector<Scalar>(bundle.size(), Scalar(1) / M), weight);
    for (std::size_t m = 0; m < bundle.size(); ++m) {
      std::vector<Scalar> coef(bundle.size(), -Scalar(1) / M);
      coef[m] += Scalar(1);
      const int t = add_writhe_tracking(pairs, coef, spread_weight);
      set_writhe_target(t, Scalar(0));
    }
    return mean;
  }
  /// The value of a task at the last solve(), from that frame's points (before dq): a writhe
  /// tracking task's sum_k c_k w_k, a writhe bound's w(a, b) (w_self for a == b), a pair task's
  /// sum of T. NaN before the first solve and for kinematic tasks; 0 for a pair skipped by the
  /// far-pair rule.
  Scalar writhe_value(int task) const {
    const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
    if (!check_task(task)) return nan;
    const Task& t = task_of(task);
    if (!shaped_ || !solved_once_) return nan;
    switch (t.kind) {
      case TaskKind::Writhe:
        return model_.writhe_tasks[static_cast<std::size_t>(t.index)].value;
      case TaskKind::Bound:
        return pair(model_.writhe_bounds[static_cast<std::size_t>(t.index)].pair).w;
      case TaskKind::Pair:
        return pair(t.index).w;
      case TaskKind::Kinematic:
      case TaskKind::Inequality:
        break;
    }
    return nan;
  }

  /// Weight of a tracking or soft kinematic task (>= 0).
  void set_weight(int task, Scalar weight) {
    if (!check_task(task)) return;
    const bool ok = weight >= Scalar(0);
    TOPOCOORDS_ENSURE(ok, "set_weight: weight must be >= 0");
    if (!ok) return;
    const Task& t = task_of(task);
    const bool weighted = t.kind != TaskKind::Bound && !t.guard &&
                          (t.kind != TaskKind::Inequality ||
                           model_.inequality_tasks[static_cast<std::size_t>(t.index)].mode == KinematicMode::Soft);
    TOPOCOORDS_ENSURE(weighted, "set_weight: a writhe bound, a guard pair or hard inequality rows "
                                "have no weight");
    if (!weighted) return;
    if (t.kind == TaskKind::Inequality) {
      model_.inequality_tasks[static_cast<std::size_t>(t.index)].weight = weight;
    } else if (t.kind == TaskKind::Pair) {
      pair(t.index).weight = weight;
    } else if (t.kind == TaskKind::Writhe) {
      model_.writhe_tasks[static_cast<std::size_t>(t.index)].weight = weight;
    } else {
      model_.kinematic_tasks[static_cast<std::size_t>(t.index)].weight = weight;
    }
  }

  /// m kinematic rows K dq = r (K m x nq, r m; set_kinematic_rows each frame): an end effector
  /// (point_jacobian, r = its desired displacement), a fixed point (r = 0), the centre of mass.
  int add_kinematic_rows(Index m, KinematicMode mode = KinematicMode::Hard,
                         Scalar weight = Scalar(1)) {
    const bool ok = m >= 1 && weight >= Scalar(0);
    TOPOCOORDS_ENSURE(ok, "add_kinematic_rows: m must be >= 1 and the weight >= 0");
    if (!ok) return -1;
    KinematicRows k;
    k.m = m;
    k.mode = mode;
    k.weight = weight;
    k.K = Matrix::Zero(m, model_.nq);
    k.r = Vector::Zero(m);
    model_.kinematic_tasks.push_back(std::move(k));
    return add_task(TaskKind::Kinematic, static_cast<int>(model_.kinematic_tasks.size()) - 1);
  }
  template <class DK, class Dr>
  void set_kinematic_rows(int task, const Eigen::MatrixBase<DK>& K,
                          const Eigen::MatrixBase<Dr>& r) {
    if (!check_kind(task, TaskKind::Kinematic)) return;
    KinematicRows& k = model_.kinematic_tasks[static_cast<std::size_t>(task_of(task).index)];
    k.valid = K.rows() == k.m && K.cols() == model_.nq && r.size() == k.m;
    if (!k.valid) return;
    k.K = K.template cast<Scalar>();
    for (Index i = 0; i < k.m; ++i) k.r(i) = static_cast<Scalar>(r(i));
    k.valid = k.K.allFinite() && k.r.allFinite();
  }

  /// m inequality rows lower <= K dq <= upper (K m x nq; set_inequality_rows each frame): a foot
  /// above the floor (K = the foot's vertical Jacobian row, lower = floor - height), a centre of
  /// mass in its support polygon. Hard: rows of the QP (a frame where they cannot hold becomes
  /// KinematicsRelaxed); Soft: weight/2 |violation|^2 in the objective.
  int add_inequality_rows(Index m, KinematicMode mode = KinematicMode::Hard,
                          Scalar weight = Scalar(1)) {
    const bool ok = m >= 1 && weight >= Scalar(0);
    TOPOCOORDS_ENSURE(ok, "add_inequality_rows: m must be >= 1 and the weight >= 0");
    if (!ok) return -1;
    InequalityRows k;
    k.m = m;
    k.mode = mode;
    k.weight = weight;
    k.K = Matrix::Zero(m, model_.nq);
    k.lower = Vector::Constant(m, -std::numeric_limits<Scalar>::infinity());
    k.upper = Vector::Constant(m, std::numeric_limits<Scalar>::infinity());
    model_.inequality_tasks.push_back(std::move(k));
    return add_task(TaskKind::Inequality, static_cast<int>(model_.inequality_tasks.size()) - 1);
  }
  /// This frame's K (m x nq), lower and upper (m each; entries may be -inf / +inf, lower <= upper).
  /// NaN, wrong sizes or lower > upper are recorded and make the next solve() InvalidInput.
  template <class DK, class DL, class DU>
  void set_inequality_rows(int task, const Eigen::MatrixBase<DK>& K,
                           const Eigen::MatrixBase<DL>& lower, const Eigen::MatrixBase<DU>& upper) {
    if (!check_kind(task, TaskKind::Inequality)) return;
    InequalityRows& k = model_.inequality_tasks[static_cast<std::size_t>(task_of(task).index)];
    k.valid = K.rows() == k.m && K.cols() == model_.nq && lower.size() == k.m && upper.size() == k.m;
    if (!k.valid) return;
    k.K = K.template cast<Scalar>();
    for (Index i = 0; i < k.m; ++i) {
      k.lower(i) = static_cast<Scalar>(lower(i));
      k.upper(i) = static_cast<Scalar>(upper(i));
      k.valid = k.valid && !std::isnan(k.lower(i)) && !std::isnan(k.upper(i)) &&
                k.lower(i) <= k.upper(i) && k.lower(i) < std::numeric_limits<Scalar>::infinity() &&
                k.upper(i) > -std::numeric_limits<Scalar>::infinity();
    }
    k.valid = k.valid && k.K.allFinite();
  }

  /// Joint limits lo <= q <= hi (nq each, entries may be +-inf; KinematicTree::lower_limits()).
  template <class DL, class DU>
  void set_joint_limits(const Eigen::MatrixBase<DL>& lo, const Eigen::MatrixBase<DU>& hi) {
    const Index nq = model_.nq;
    const bool ok = lo.size() == nq && hi.size() == nq;
    TOPOCOORDS_ENSURE(ok, "set_joint_limits: lo and hi must have nq entries");
    if (!ok) return;
    model_.lower_limits.resize(nq);
    model_.upper_limits.resize(nq);
    for (Index i = 0; i < nq; ++i) {
      model_.lower_limits(i) = static_cast<Scalar>(lo(i));
      model_.upper_limits(i) = static_cast<Scalar>(hi(i));
    }
  }

  /// The metric W of the regulariser 1/2 dq' W dq of eq. (9) (default: the identity). W is
  /// either a vector of nq positive finite entries (W = diag(W); the QP keeps its structured
  /// H = diag(W) + G'G) or a dense nq x nq symmetric positive definite matrix (H = W + G'G,
  /// formed densely; symmetric to 16 eps max|W_ij|, stored as (W + W')/2). A larger W_kk makes
  /// coordinate k costlier to move (e.g. metres against radians). Any other W (wrong shape,
  /// non-finite, a non-positive diagonal, not symmetric, not positive definite) is a programming
  /// error: TOPOCOORDS_ENSURE, and the metric is left as it was. Returns whether W was taken.
  /// set_metric(Vector::Ones(nq)) restores the default bit for bit.
  template <class DW>
  bool set_metric(const Eigen::MatrixBase<DW>& W) {
    const Index nq = model_.nq;
    const bool diagonal = W.rows() == nq && (W.cols() == 1 || (nq == 0 && W.cols() == 0));
    const bool dense = !diagonal && W.rows() == nq && W.cols() == nq;  // nq > 0 here
    bool ok = (diagonal || dense) && W.derived().template cast<Scalar>().allFinite();
    TOPOCOORDS_ENSURE(ok, "set_metric: W must be finite, nq entries or nq x nq");
    if (!ok) return false;
    if (diagonal) {
      Vector d(nq);  // entry by entry: W may be nq x 1 or (nq = 0) 0 x 0
      for (Index i = 0; i < nq; ++i) d(i) = static_cast<Scalar>(W(i, 0));
      ok = (d.array() > Scalar(0)).all();
      TOPOCOORDS_ENSURE(ok, "set_metric: a diagonal metric needs every entry > 0");
      if (!ok) return false;
      model_.metric_diagonal = std::move(d);
      model_.metric_dense.resize(0, 0);
    } else {
      Matrix M = W.derived().template cast<Scalar>();
      const Scalar tol = Scalar(16) * std::numeric_limits<Scalar>::epsilon() * M.cwiseAbs().maxCoeff();
      ok = (M - M.transpose()).cwiseAbs().maxCoeff() <= tol;
      TOPOCOORDS_ENSURE(ok, "set_metric: a dense metric must be symmetric");
      if (!ok) return false;
      Matrix S = Scalar(0.5) * (M + M.transpose());
      const Eigen::LLT<Matrix> llt(S);
      ok = llt.info() == Eigen::Success && (S.diagonal().array() > Scalar(0)).all();
      TOPOCOORDS_ENSURE(ok, "set_metric: a dense metric must be positive definite");
      if (!ok) return false;
      model_.metric_dense = std::move(S);
      model_.metric_diagonal.resize(0);
    }
    warm_ok_ = false;
    return true;
  }

  /// Per-coordinate step limits lo <= dq <= hi (nq each; lo_k <= 0 <= hi_k, entries may be
  /// -inf / +inf, lo_k = hi_k = 0 freezes coordinate k): the trust region as a box, intersected
  /// with settings().max_step and the joint limits (the tightest bound wins; dq = 0 stays
  /// feasible). Default: none; set_step_limits(-inf, +inf) restores it bit for bit. Wrong sizes,
  /// NaN or lo_k > 0 / hi_k < 0 are a programming error: TOPOCOORDS_ENSURE, the limits are left
  /// as they were. Returns whether they were taken.
  template <class DL, class DU>
  bool set_step_limits(const Eigen::MatrixBase<DL>& lo, const Eigen::MatrixBase<DU>& hi) {
    const Index nq = model_.nq;
    bool ok = lo.size() == nq && hi.size() == nq;
    TOPOCOORDS_ENSURE(ok, "set_step_limits: lo and hi must have nq entries");
    if (!ok) return false;
    Vector l(nq), u(nq);
    for (Index i = 0; i < nq; ++i) {
      l(i) = static_cast<Scalar>(lo(i));
      u(i) = static_cast<Scalar>(hi(i));
      ok = ok && l(i) <= Scalar(0) && u(i) >= Scalar(0);  // false for NaN as well
    }
    TOPOCOORDS_ENSURE(ok, "set_step_limits: needs lo <= 0 <= hi, no NaN");
    if (!ok) return false;
    model_.step_lower = std::move(l);
    model_.step_upper = std::move(u);
    return true;
  }

  // ------------------------------------------------------------------------------------------
  // The step.

  const Vector& dq() const noexcept { return dq_; }
  const StepReport<Scalar>& report() const noexcept { return report_; }
  /// The writhe matrix of a pair task at the last solve() (n_a x n_b).
  const Matrix& writhe(int task) const { return pair_of(task).T; }
  /// d vec(T)/dq ((n_a n_b) x nq) of a pair task at the last solve(), from the pair's compact
  /// Jacobian (formed here if the step did not need it). Zero for a pair the far-pair rule
  /// skipped and before the first solve().
  Matrix writhe_jacobian(int task) const {
    Matrix out;
    writhe_jacobian_into(task, out);
    return out;
  }
  /// writhe_jacobian into out (resized); no allocation once out has its size, unless the step
  /// left this pair's Jacobian unformed (report().jacobians_formed), which is formed in a
  /// temporary.
  void writhe_jacobian_into(int task, Matrix& out) const {
    const Pair& p = pair_of(task);
    out.setZero(p.n1 * p.n2, model_.nq);
    // skipped: as its T, the step took the pair's writhe as 0 this frame
    if (p.skipped || !solved_once_) return;
    detail::step_qp::RowMajorMatrix<Scalar> formed;
    const bool form = !p.dT_dq_current;
    if (form) {
      formed.resize(p.dT_dq.rows(), p.dT_dq.cols());
      detail::step_qp::pair_jacobian_into(model_, p, formed);
    }
    const detail::step_qp::RowMajorMatrix<Scalar>& compact = form ? formed : p.dT_dq;
    for (std::size_t j = 0; j < p.columns.size(); ++j) {
      out.col(p.columns[j]) += compact.col(static_cast<Index>(j));
    }
  }
  /// The QP of the last solve() (for inspection or for another solver).
  const QpProblem<Scalar>& problem() const noexcept { return problem_; }

 protected:
  /// A step over nq generalised coordinates (TopologyStep's constructor).
  explicit TopologyStepBase(Index nq) {
    TOPOCOORDS_ENSURE(nq >= 0, "TopologyStep: nq must be >= 0");
    model_.nq = nq < 0 ? 0 : nq;
  }

  /// The solver of one solve(): solve(solver, problem, settings, result, start) is
  /// qp_solve_into on the derived class's solver.
  struct QpCall {
    QpStatus (*solve)(void* solver, const QpProblem<Scalar>& problem,
                      const QpSettings<Scalar>& settings, QpResult<Scalar>& result, QpStart start);
    void* solver;
  };
  /// The caller's kinematics of solve(q, points_at): points(ctx, q_trial, points) calls
  /// points_at(q_trial, points).
  struct PointsAtCall {
    void (*points)(void* ctx, const Vector& q_trial, std::vector<Matrix3X>& points);
    void* ctx;
  };
  /// solve(q) of TopologyStep with the QP solved by `qp`; points_at null: certified on the
  /// linear prediction, else on the caller's kinematics.
  const Vector& solve_with(const Eigen::Ref<const Vector>& q, QpCall qp,
                           const PointsAtCall* points_at = nullptr);

 private:
  using Chain = detail::step_qp::Chain<Scalar>;
  using Pair = detail::step_qp::Pair<Scalar>;
  using PairKind = detail::step_qp::PairKind;
  using WritheTask = detail::step_qp::WritheTask<Scalar>;
  using WritheBound = detail::step_qp::WritheBound<Scalar>;
  using KinematicRows = detail::step_qp::KinematicRows<Scalar>;
  using InequalityRows = detail::step_qp::InequalityRows<Scalar>;

  enum class TaskKind { Pair, Kinematic, Writhe, Bound, Inequality };
  struct Task {
    TaskKind kind;
    int index;           // into model_.pairs / kinematic_tasks / writhe_tasks / writhe_bounds
    bool guard = false;  // a guard pair's task: no target, no weight (the pair may be shared)
  };

  static double seconds(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
  }
  void invalidate() {
    shaped_ = false;
    warm_ok_ = false;
    have_prediction_ = false;
  }
  int add_task(TaskKind kind, int index, bool guard = false) {
    tasks_.push_back(Task{kind, index, guard});
    invalidate();
    return static_cast<int>(tasks_.size()) - 1;
  }

  // ----- index checks: valid_* answer, check_* also report through TOPOCOORDS_ENSURE -----
  bool valid_chain(int c) const {
    return c >= 0 && static_cast<std::size_t>(c) < model_.chains.size();
  }
  bool check_chain(int c) const {
    const bool ok = valid_chain(c);
    TOPOCOORDS_ENSURE(ok, "TopologyStep: no such chain");
    return ok;
  }
  /// Whether chain c (valid) can form a self pair: >= 3 segments (a non-neighbouring segment
  /// pair exists) and coordinates (a constant chain cannot change its own shape).
  bool self_pair_ok(int c) const {
    const Chain& ch = model_.chains[static_cast<std::size_t>(c)];
    return ch.num_points >= 4 && !ch.columns.empty();
  }
  bool check_task(int t) const {
    const bool ok = t >= 0 && static_cast<std::size_t>(t) < tasks_.size();
    TOPOCOORDS_ENSURE(ok, "TopologyStep: no such task");
    return ok;
  }
  bool check_kind(int t, TaskKind kind) const {
    if (!check_task(t)) return false;
    const bool ok = task_of(t).kind == kind;
    TOPOCOORDS_ENSURE(ok, "TopologyStep: the task is not of the kind this call needs");
    return ok;
  }
  bool check_tracking_task(int t) const {
    if (!check_kind(t, TaskKind::Pair)) return false;
    const bool ok = !task_of(t).guard;
    TOPOCOORDS_ENSURE(ok, "TopologyStep: a guard pair has no target");
    return ok;
  }

  Chain& chain(int c) { return model_.chains[static_cast<std::size_t>(c)]; }
  Pair& pair(int k) { return model_.pairs[static_cast<std::size_t>(k)]; }
  const Pair& pair(int k) const { return model_.pairs[static_cast<std::size_t>(k)]; }
  const Task& task_of(int t) const { return tasks_[static_cast<std::size_t>(t)]; }
  const Pair& pair_of(int task) const {
    static const Pair empty;
    if (!check_kind(task, TaskKind::Pair)) return empty;
    return pair(task_of(task).index);
  }

  /// A new pair of chains a, b (n_a x n_b writhe matrix; a == b: a self pair).
  int new_pair(int a, int b, PairKind kind, Scalar weight, bool bounded) {
    Pair p;
    p.a = a;
    p.b = b;
    p.self = a == b;
    p.kind = kind;
    p.weight = weight;
    p.bounded = bounded;
    p.n1 = chain(a).num_points - 1;
    p.n2 = chain(b).num_points - 1;
    model_.pairs.push_back(std::move(p));
    return static_cast<int>(model_.pairs.size()) - 1;
  }
  /// The pair whose sum a writhe task or bound uses: the existing pair of a and b (either
  /// order), else a new WritheSumOnly pair (no rows of its own).
  int sum_pair(int a, int b) {
    int k = model_.find_pair(a, b);
    if (k < 0) k = new_pair(a, b, PairKind::WritheSumOnly, Scalar(0), false);
    pair(k).needs_sum = true;
    return k;
  }

  /// The writhe task of terms (a_k, b_k, c_k), checked by the caller.
  int add_writhe_task(const std::vector<std::pair<int, int>>& pairs,
                      const std::vector<Scalar>& coefficients, Scalar weight) {
    WritheTask w;
    w.terms.reserve(pairs.size());
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      const int pr = sum_pair(pairs[k].first, pairs[k].second);
      pair(pr).sum_tracked = true;
      w.terms.emplace_back(pr, coefficients[k]);
    }
    w.weight = weight;
    model_.writhe_tasks.push_back(std::move(w));
    return add_task(TaskKind::Writhe, static_cast<int>(model_.writhe_tasks.size()) - 1);
  }
  /// One writhe matrix per pair of chains: a guard on chains that already form a pair (either
  /// order) bounds that pair; a tracking task upgrades an untracked pair of the same order.
  int add_pair(int a, int b, PairKind kind, Scalar weight, bool bounded) {
    const bool ok = valid_chain(a) && valid_chain(b) && a != b && weight >= Scalar(0);
    TOPOCOORDS_ENSURE(ok, "add_pair: two different chains and a weight >= 0 (a chain with "
                          "itself: add_self_writhe_tracking, add_writhe_bound(c, c), "
                          "set_distance_guard(c, c, true))");
    if (!ok) return -1;
    const bool guard = kind == PairKind::Guard;
    int k = -1;
    for (std::size_t i = 0; i < model_.pairs.size() && k < 0; ++i) {
      const Pair& p = model_.pairs[i];
      const bool same = p.a == a && p.b == b, swapped = p.a == b && p.b == a;
      if (guard ? (same || swapped) : (same && p.kind != PairKind::Tracking)) k = static_cast<int>(i);
    }
    if (k < 0) {
      k = new_pair(a, b, kind, weight, bounded);
    } else {
      Pair& p = pair(k);
      if (kind == PairKind::Tracking) {
        p.kind = PairKind::Tracking;
        p.weight = weight;
      }
      p.bounded = p.bounded || bounded;
    }
    return add_task(TaskKind::Pair, k, guard);
  }

  bool inputs_valid(const Eigen::Ref<const Vector>& q) const {
    if (q.size() != model_.nq || !q.allFinite()) return false;
    for (const Chain& c : model_.chains) {
      if (!c.valid) return false;
    }
    for (const Pair& p : model_.pairs) {
      if (p.kind == PairKind::Tracking && !p.has_target) return false;
    }
    for (const KinematicRows& k : model_.kinematic_tasks) {
      if (!k.valid) return false;
    }
    for (const WritheTask& t : model_.writhe_tasks) {
      if (!t.has_target) return false;
    }
    for (const InequalityRows& k : model_.inequality_tasks) {
      if (!k.valid) return false;
    }
    const GuardSettings<Scalar>& g = settings_.guard;
    for (const Chain& c : model_.chains) {
      if (!(c.radius >= Scalar(0)) || !std::isfinite(c.radius)) return false;
    }
    if (g.enabled && !(g.activation >= Scalar(0) && g.margin >= Scalar(0) &&
                       g.damping > Scalar(0) && g.damping <= Scalar(1) &&
                       g.recover >= Scalar(0) && g.recover <= Scalar(1) &&
                       std::isfinite(g.activation) && std::isfinite(g.margin))) {
      return false;
    }
    if (settings_.certify.enabled && !(settings_.certify.clearance >= Scalar(0) &&
                                       settings_.certify.clearance <= Scalar(1))) {
      return false;
    }
    for (Scalar margin : {settings_.writhe_bound_margin, settings_.penetration_bound_margin}) {
      if (!(margin >= Scalar(0)) || !std::isfinite(margin)) return false;
    }
    const Scalar s = settings_.penetration_bound;
    return s >= Scalar(0) && settings_.max_step > Scalar(0);  // false for NaN as well
  }

  /// Sizes every buffer for the current tasks (once; no allocation afterwards).
  void shape() {
    if (shaped_ && shaped_guard_ == settings_.guard.enabled) return;
    shaped_guard_ = settings_.guard.enabled;
    for (Pair& p : model_.pairs) p.distance_guard = p.distance_guard_requested && shaped_guard_;
    model_.shape();
    callback_points_.resize(model_.chains.size());
    for (std::size_t k = 0; k < model_.chains.size(); ++k) {
      callback_points_[k].setZero(3, model_.chains[k].num_points);
    }
    candidate_.setZero(model_.nq);
    trial_q_.setZero(model_.nq);
    const Index n = model_.max_chain_points();
    writhe_workspace_.reserve(n, n);
    dq_.setZero(model_.nq);
    assembly_.reset();
    shaped_ = true;
  }

  /// Writhe matrices, their gradients and compact Jacobians of every pair, the far-pair rule
  /// first; then the writhe tasks' values.
  void evaluate() {
    Scalar prediction_error = Scalar(0);
    detail::step_qp::prepare_chain_rows(model_);
    const bool far_rule = settings_.far_distance < std::numeric_limits<Scalar>::infinity();
    if (far_rule) {
      for (Chain& c : model_.chains) c.length = chain_length(c.points);
    }
    for (Pair& p : model_.pairs) {
      p.skipped = false;
      p.bound_tightening = Scalar(0);
      if (p.bounded) p.penetration_tightening.setZero();
      if (far_rule && p.kind != PairKind::Tracking && !p.sum_tracked && !p.self) {
        p.box_distance = chain_box_distance(chain(p.a).points, chain(p.b).points);
        p.skipped = p.box_distance > settings_.far_distance;
      }
      if (p.skipped) {
        detail::step_qp::skip_pair(model_, p, report_);
      } else {
        detail::step_qp::evaluate_pair(model_, p, have_prediction_, writhe_workspace_,
                                       prediction_error);
        classify_guard(p);
      }
    }
    detail::step_qp::evaluate_writhe_tasks(model_);
    report_.prediction_error =
        have_prediction_ ? prediction_error : std::numeric_limits<Scalar>::quiet_NaN();
    solved_once_ = true;
  }

  /// The distance guard's rows of pair p for this frame (step_guard::classify).
  void classify_guard(Pair& p) {
    if (!p.distance_guard) return;
    const auto lim = detail::step_qp::guard_limits(model_, p, settings_);
    report_.contacts_at_start +=
        detail::step_guard::classify(chain(p.a).points, chain(p.b).points, lim, p.self, p.guard);
    report_.min_gap = std::min(report_.min_gap, p.guard.min_gap);
  }

  /// The QP with the hard rows; if it fails and there are hard rows, the QP with them soft
  /// (KinematicsRelaxed); with the far-pair rule, solved again (at most twice) with the pairs the
  /// step would bring within far_distance put back. `used` is the result that gave dq.
  bool solve_qp_with_fallbacks(const Eigen::Ref<const Vector>& q, const QpResult<Scalar>*& used);
  /// Whether a relaxed problem differs from the first: hard kinematic or inequality rows, or
  /// guard rows that ask for a push-out or were tightened.
  bool relaxable() const {
    return model_.hard_rows > 0 || model_.hard_inequality_rows > 0 || report_.contacts_at_start > 0 ||
           report_.certify_resolves > 0;
  }
  void note_rows() {
    report_.penetration_rows = assembly_.live_rows();
    report_.dropped_rows = assembly_.dropped_rows();
    report_.guard_rows = assembly_.guard_rows();
  }

  // solve(): prepare (inputs, buffers, evaluate) -> the QP and its fallbacks -> certification
  // (on the caller's kinematics or the linear prediction) -> finish (report).
  /// dq from a QP result, clamped to the QP's bounds on dq: the solver meets them to rounding,
  /// the clamp makes them exact (a coordinate frozen by set_step_limits moves by exactly 0, a
  /// joint limit is never passed by 1e-17).
  void take_dq(const QpResult<Scalar>& r) {
    const Index nq = model_.nq;
    dq_ = r.x.head(nq).cwiseMax(problem_.lb.head(nq)).cwiseMin(problem_.ub.head(nq));
  }
  /// A fresh report and dq = 0; false (InvalidInput) for bad input, else the buffers shaped and
  /// every pair evaluated.
  bool prepare(const Eigen::Ref<const Vector>& q);
  /// The status, the prediction for the next frame and the report of the QP result `used`.
  void finish(bool solved, const QpResult<Scalar>& used);

  /// Certification (CertifySettings): dq_ is checked on the trial points; on failure the
  /// violated rows are tightened and the QP solved again (max_resolves), then dq is halved
  /// (max_backtracks); dq = 0 (NoSafeStep) if nothing passes.
  void certify_or_shrink(const Eigen::Ref<const Vector>& q, const PointsAtCall* points_at,
                         const QpResult<Scalar>*& used);

  /// Checks dq on the trial points (points_at, or P + J dq): the swept distance of every guarded
  /// segment pair, the penetration bound and the writhe bounds on actual values. tighten: record
  /// what the violated rows need (guard rows' tightening, writhe bounds' tightening, new guard
  /// rows) for a re-solve.
  bool certify(const Eigen::Ref<const Vector>& q, const Vector& dq, const PointsAtCall* points_at,
               bool tighten) {
    return trial_points(q, dq, points_at) && certify_trial(tighten);
  }
  /// The checks of certify() on the chains' trial_points.
  bool certify_trial(bool tighten);
  /// Every chain's trial_points for q + dq: the caller's kinematics or the linear prediction.
  bool trial_points(const Eigen::Ref<const Vector>& q, const Vector& dq, const PointsAtCall* points_at);

  /// The swept distance of every guarded segment pair of p between its points and trial points
  /// must stay >= min(r_a + r_b + clearance margin, its distance at the start).
  bool certify_swept(Pair& p, bool tighten) {
    using V3 = Eigen::Matrix<Scalar, 3, 1>;
    namespace sw = detail::swept;
    const Chain& A = chain(p.a);
    const Chain& B = chain(p.b);
    const detail::step_guard::GuardLimits<Scalar> lim = detail::step_qp::guard_limits(model_, p, settings_);
    const Scalar base = lim.contact + settings_.certify.clearance * settings_.guard.margin;
    const Scalar slip = slip_;
    const sw::SweptBox<Scalar> box_a{A.points.rowwise().minCoeff().cwiseMin(A.trial_points.rowwise().minCoeff()),
                                     A.points.rowwise().maxCoeff().cwiseMax(A.trial_points.rowwise().maxCoeff())};
    const sw::SweptBox<Scalar> box_b{B.points.rowwise().minCoeff().cwiseMin(B.trial_points.rowwise().minCoeff()),
                                     B.points.rowwise().maxCoeff().cwiseMax(B.trial_points.rowwise().maxCoeff())};
    if (sw::box_gap(box_a, box_b) >= base) return true;
    const Scalar absolute = Scalar(1e-12) * (box_a.hi - box_a.lo).norm() + std::numeric_limits<Scalar>::min();
    bool ok = true;
    for (Index j = 0; j < p.n2; ++j) {
      const V3 b0 = B.points.col(j), b1 = B.points.col(j + 1);
      const V3 c0 = B.trial_points.col(j), c1 = B.trial_points.col(j + 1);
      const sw::SweptBox<Scalar> bj = sw::swept_box<Scalar>(b0, b1, c0, c1);
      if (sw::box_gap(box_a, bj) >= base) continue;
      for (Index i = 0; i < p.n1; ++i) {
        const Index k = i + p.n1 * j;
        // a pair skipped by the far-pair rule has no guard data: it was farther than
        // far_distance, so base is its threshold
        const auto state = p.skipped ? detail::step_guard::SegmentPairState::Far
                                     : p.guard.state[static_cast<std::size_t>(k)];
        if (state == detail::step_guard::SegmentPairState::Adjacent ||
            state == detail::step_guard::SegmentPairState::Mirror) {
          continue;
        }
        if (p.skipped && (A.points.col(i) == B.points.col(j) || A.points.col(i) == B.points.col(j + 1) ||
                          A.points.col(i + 1) == B.points.col(j) || A.points.col(i + 1) == B.points.col(j + 1))) {
          continue;
        }
        const Scalar start = p.skipped ? std::numeric_limits<Scalar>::infinity() : p.guard.distance(k);
        const Scalar threshold = std::min(base, start - slip);
        const V3 a0 = A.points.col(i), a1 = A.points.col(i + 1);
        const V3 e0 = A.trial_points.col(i), e1 = A.trial_points.col(i + 1);
        if (sw::box_gap(sw::swept_box<Scalar>(a0, a1, e0, e1), bj) >= threshold) continue;
        sw::MovingSegments<Scalar> m{a0, a1, b0, b1, e0 - a0, e1 - a1, c0 - b0, c1 - b1};
        auto at = [&m](Scalar tau) {
          const V3 x0 = m.a0 + tau * m.da0, x1 = m.a1 + tau * m.da1;
          const V3 y0 = m.b0 + tau * m.db0, y1 = m.b1 + tau * m.db1;
          return segment_distance(x0, x1, y0, y1);
        };
        const sw::SweptMinimum<Scalar> r =
            sw::minimise_lipschitz<Scalar>(at, m.speed(), absolute, Scalar(0), threshold, threshold);
        if (r.lower_bound >= threshold) continue;
        ok = false;
        ++report_.certify_failed_swept;
        if (!tighten || p.skipped) return false;
        if (state == detail::step_guard::SegmentPairState::Row) {
          p.guard.tightening(k) += Scalar(1.5) * std::max(threshold - r.value, Scalar(0)) +
                                   Scalar(0.1) * settings_.guard.margin;
        } else {
          detail::step_guard::activate(A.points, B.points, lim, k, p.guard);
        }
      }
    }
    return ok;
  }

  QpCall qp_{nullptr, nullptr};  // set by solve_with for the duration of one solve
  StepSettings<Scalar> settings_;
  detail::step_qp::StepModel<Scalar> model_;
  std::vector<Task> tasks_;
  detail::step_qp::StepQpAssembly<Scalar> assembly_;

  bool shaped_ = false, warm_ok_ = false, have_prediction_ = false, solved_once_ = false;
  WritheWorkspace<Scalar> writhe_workspace_;
  QpProblem<Scalar> problem_, relaxed_problem_;
  QpResult<Scalar> result_, relaxed_result_;
  Vector dq_, candidate_, trial_q_;
  std::vector<Matrix3X> callback_points_;
  bool shaped_guard_ = true;
  Scalar slip_ = Scalar(0);
  StepReport<Scalar> report_;
};

// Out of the class body, so that they are not inline: with TOPOCOORDS_EXTERN_TEMPLATES a
// translation unit that calls solve() compiles none of the step's evaluation, QP and
// certification (topocoords/instantiate.hpp compiles them once).

template <class Scalar>
auto TopologyStepBase<Scalar>::solve_with(const Eigen::Ref<const Vector>& q, QpCall qp,
                                          const PointsAtCall* points_at) -> const Vector& {
  qp_ = qp;
  const auto t0 = Clock::now();
  if (!prepare(q)) {
    report_.time_total = seconds(t0, Clock::now());
    return dq_;
  }
  const auto t1 = Clock::now();
  const QpResult<Scalar>* used = nullptr;
  const bool solved = solve_qp_with_fallbacks(q, used);
  if (solved) {
    take_dq(*used);
    if (settings_.certify.enabled) certify_or_shrink(q, points_at, used);
  }
  finish(solved, *used);
  report_.time_writhe = seconds(t0, t1);
  report_.time_total = seconds(t0, Clock::now());
  return dq_;
}

template <class Scalar>
void TopologyStepBase<Scalar>::certify_or_shrink(const Eigen::Ref<const Vector>& q,
                                                 const PointsAtCall* points_at,
                                                 const QpResult<Scalar>*& used) {
  const CertifySettings<Scalar>& cs = settings_.certify;
  for (int resolve = 0;; ++resolve) {
    const bool tighten = resolve < cs.max_resolves;
    if (certify(q, dq_, points_at, tighten)) {
      report_.certified = true;
      return;
    }
    if (!tighten) break;
    ++report_.certify_resolves;
    const QpResult<Scalar>* again = nullptr;
    if (!solve_qp_with_fallbacks(q, again)) break;  // keep the last dq, shrink it below
    used = again;
    take_dq(*used);
  }
  candidate_ = dq_;
  Scalar scale = Scalar(1);
  for (int b = 0; b < cs.max_backtracks; ++b) {
    scale /= Scalar(2);
    ++report_.backtracks;
    dq_ = scale * candidate_;
    if (certify(q, dq_, points_at, false)) {
      report_.certified = true;
      report_.step_scale = scale;
      return;
    }
  }
  dq_.setZero();
  report_.step_scale = Scalar(0);
  report_.certified = true;  // no motion: every bound holds as it did at the start
  report_.status = StepStatus::NoSafeStep;
}

template <class Scalar>
bool TopologyStepBase<Scalar>::trial_points(const Eigen::Ref<const Vector>& q, const Vector& dq,
                                            const PointsAtCall* points_at) {
  if (points_at == nullptr) {
    for (Chain& c : model_.chains) {
      c.trial_points = c.points;
      if (!detail::step_qp::chain_point_motion(c, dq)) continue;
      c.trial_points += Eigen::Map<const Matrix3X>(c.point_motion.data(), 3, c.num_points);
    }
    return true;
  }
  trial_q_ = q + dq;
  for (std::size_t k = 0; k < model_.chains.size(); ++k) callback_points_[k] = model_.chains[k].points;
  points_at->points(points_at->ctx, static_cast<const Vector&>(trial_q_), callback_points_);
  bool ok = callback_points_.size() == model_.chains.size();
  for (std::size_t k = 0; ok && k < model_.chains.size(); ++k) {
    Chain& c = model_.chains[k];
    ok = callback_points_[k].rows() == 3 && callback_points_[k].cols() == c.num_points &&
         detail::all_finite(callback_points_[k]);
    if (ok) c.trial_points = callback_points_[k];
  }
  return ok;
}

template <class Scalar>
bool TopologyStepBase<Scalar>::prepare(const Eigen::Ref<const Vector>& q) {
  report_ = StepReport<Scalar>();
  dq_.setZero(model_.nq);
  if (!inputs_valid(q)) {
    report_.status = StepStatus::InvalidInput;
    have_prediction_ = false;
    return false;
  }
  shape();
  evaluate();
  return true;
}

template <class Scalar>
void TopologyStepBase<Scalar>::finish(bool solved, const QpResult<Scalar>& used) {
  if (!solved) {
    report_.status = StepStatus::QpFailed;
    dq_.setZero();
  }
  if (solved && report_.contacts_at_start > 0 &&
      (report_.status == StepStatus::Solved || report_.status == StepStatus::KinematicsRelaxed)) {
    report_.status = StepStatus::StartsInContact;
  }
  detail::step_qp::predict_pairs(model_, dq_, solved);
  detail::step_qp::write_report(model_, settings_, dq_, used, assembly_.layout(), solved, report_);
  have_prediction_ = solved;
}

template <class Scalar>
bool TopologyStepBase<Scalar>::solve_qp_with_fallbacks(const Eigen::Ref<const Vector>& q,
                                                         const QpResult<Scalar>*& used) {
  bool solved = false;
  used = &result_;
  const int max_rounds = std::max(2, settings_.guard.max_resolves);
  for (int round = 0;; ++round) {
    const auto ta = Clock::now();
    report_.jacobians_formed += detail::step_qp::form_needed_jacobians(model_, settings_, false);
    assembly_.assemble(model_, settings_, q, problem_, false);
    note_rows();
    const auto tb = Clock::now();
    const QpStart start = settings_.warm_start && warm_ok_ ? QpStart::Warm : QpStart::Cold;
    const QpStatus status = qp_.solve(qp_.solver, problem_, settings_.qp, result_, start);
    report_.qp_status = status;
    report_.qp_status_hard = status;
    report_.qp_iterations += result_.iterations;
    warm_ok_ = status == QpStatus::Solved;
    solved = status == QpStatus::Solved && result_.x.allFinite();
    used = &result_;
    report_.status = StepStatus::Solved;
    if (!solved && relaxable()) {
      report_.jacobians_formed += detail::step_qp::form_needed_jacobians(model_, settings_, true);
      assembly_.assemble(model_, settings_, q, relaxed_problem_, true);
      note_rows();
      const QpStatus relaxed =
          qp_.solve(qp_.solver, relaxed_problem_, settings_.qp, relaxed_result_, QpStart::Cold);
      report_.qp_status = relaxed;
      report_.qp_iterations += relaxed_result_.iterations;
      solved = relaxed == QpStatus::Solved && relaxed_result_.x.allFinite();
      used = &relaxed_result_;
      report_.status = StepStatus::KinematicsRelaxed;
    }
    const auto tc = Clock::now();
    report_.time_assemble += seconds(ta, tb);
    report_.time_qp += seconds(tb, tc);
    if (!solved || round >= max_rounds) break;
    const bool far = report_.skipped_pairs > 0 && round < 2;
    const bool guard = settings_.guard.enabled && model_.guard_rows > 0 &&
                       round < settings_.guard.max_resolves;
    if (!far && !guard) break;
    detail::step_qp::update_point_motion(model_, used->x.head(model_.nq));
    bool again = false;
    if (far && detail::step_qp::restore_approached_pairs(model_, settings_.far_distance, report_)) {
      ++report_.far_resolves;
      again = true;
      Scalar ignored = Scalar(0);
      for (Pair& p : model_.pairs) {
        if (!p.restored) continue;
        detail::step_qp::evaluate_pair(model_, p, false, writhe_workspace_, ignored);
        classify_guard(p);
        p.restored = false;
      }
      detail::step_qp::evaluate_writhe_tasks(model_);
    }
    if (guard && detail::step_qp::activate_approached_segments(model_, settings_)) {
      ++report_.guard_resolves;
      again = true;
    }
    if (!again) break;
  }
  return solved;
}

template <class Scalar>
bool TopologyStepBase<Scalar>::certify_trial(bool tighten) {
  // where a pair was closer than its threshold at the start: "not closer", to 1e-4 of the
  // margin (a Lipschitz bound cannot certify "not closer by anything" at a distance of zero)
  slip_ = Scalar(1e-4) * settings_.guard.margin + std::numeric_limits<Scalar>::min();
  bool ok = true;
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  for (Pair& p : model_.pairs) {
    if (p.distance_guard && !certify_swept(p, tighten)) ok = false;
  }
  Scalar worst_bound = -inf;
  const Scalar s = settings_.penetration_bound;
  for (Pair& p : model_.pairs) {
    if (p.skipped || !(p.bounded || p.needs_sum)) continue;
    const Chain& A = chain(p.a);
    const Chain& B = chain(p.b);
    if (p.self) {
      self_writhe_matrix_into(A.trial_points, p.trial_T, writhe_workspace_);
    } else {
      writhe_matrix_into(A.trial_points, B.trial_points, p.trial_T, writhe_workspace_);
    }
    if (!p.bounded) continue;
    const Scalar contact = chain(p.a).radius + chain(p.b).radius;
    for (Index k = 0; k < p.n1 * p.n2; ++k) {
      // A segment pair in contact at the start has an ill-defined GLI (it jumps by up to 1
      // under any motion); the swept check of the guard covers it.
      if (p.distance_guard && p.guard.state[static_cast<std::size_t>(k)] ==
                                  detail::step_guard::SegmentPairState::Row &&
          p.guard.distance(k) < contact + slip_) {
        continue;
      }
      const Scalar t0 = std::abs(p.T(k)), t1 = std::abs(p.trial_T(k));
      const Scalar allowed = t0 > s ? t0 + Scalar(1e-9) : s;
      if (t1 <= allowed) continue;
      ok = false;
      ++report_.certify_failed_penetration;
      if (tighten) p.penetration_tightening(k) += Scalar(2) * (t1 - allowed) + Scalar(1e-9);
    }
  }
  for (const WritheBound& wb : model_.writhe_bounds) {
    Pair& p = pair(wb.pair);
    if (p.skipped) continue;
    const Scalar w0 = std::abs(p.w), w1 = std::abs(p.writhe_sum(p.trial_T));
    const Scalar allowed = w0 > wb.limit ? w0 + Scalar(1e-9) : wb.limit;
    worst_bound = std::max(worst_bound, w1 - allowed);
    if (!(w1 <= allowed)) {
      ok = false;
      ++report_.certify_failed_writhe_bound;
      if (tighten) p.bound_tightening += Scalar(2) * (w1 - allowed) + Scalar(1e-9);
    }
  }
  report_.writhe_bound_actual_excess = worst_bound == -inf ? Scalar(0) : worst_bound;
  return ok;
}

/// Eq. (9)'s step solved by `Solver` (a model of the QP solver concept of qp.hpp): the chains,
/// tasks, settings and report of TopologyStepBase, and the solver.
template <class Scalar, class Solver = DualActiveSetSolver<Scalar>>
class TopologyStep : public TopologyStepBase<Scalar> {
  static_assert(is_qp_solver_v<Solver, Scalar>,
                "Solver does not model the QP solver concept (topocoords/qp.hpp)");
  using Base = TopologyStepBase<Scalar>;

 public:
  using typename Base::Index;
  using typename Base::Matrix3X;
  using typename Base::Vector;

  /// A step over nq generalised coordinates.
  explicit TopologyStep(Index nq, Solver solver = Solver()) : Base(nq), solver_(std::move(solver)) {}

  Solver& solver() noexcept { return solver_; }

  /// Builds and solves eq. (9) at configuration q (nq; used for the joint limits only) with the
  /// chains, targets and rows set for this frame, and certifies the step on the linear
  /// prediction of the points (P + J dq). Returns dq (nq); see report().
  const Vector& solve(const Eigen::Ref<const Vector>& q) { return Base::solve_with(q, qp_call()); }

  /// As solve(q), certifying the step on the real motion: points_at(q_trial, points) must set
  /// points[c] (3 x N_c, std::vector<Matrix3X> sized and pre-filled with this frame's points) to
  /// chain c's points at configuration q_trial (nq) — the caller's forward kinematics. Called
  /// once or a few times per frame (docs/step.md, "Certified frames"); it must not call back
  /// into the step.
  template <class PointsAt>
  const Vector& solve(const Eigen::Ref<const Vector>& q, PointsAt&& points_at) {
    using F = std::remove_reference_t<PointsAt>;
    const typename Base::PointsAtCall call{
        [](void* ctx, const Vector& q_trial, std::vector<Matrix3X>& points) {
          (*static_cast<F*>(ctx))(q_trial, points);
        },
        const_cast<void*>(static_cast<const void*>(std::addressof(points_at)))};
    return Base::solve_with(q, qp_call(), &call);
  }

 private:
  static QpStatus solve_qp(void* solver, const QpProblem<Scalar>& problem,
                           const QpSettings<Scalar>& settings, QpResult<Scalar>& result,
                           QpStart start) {
    return qp_solve_into(*static_cast<Solver*>(solver), problem, settings, result, start);
  }
  typename Base::QpCall qp_call() { return {&TopologyStep::solve_qp, &solver_}; }

  Solver solver_;
};

#ifdef TOPOCOORDS_EXTERN_TEMPLATES
// The solver-independent part of the step for float, double and long double, and the step with
// the built-in solver, are compiled in the one translation unit that includes
// topocoords/instantiate.hpp.
extern template class TopologyStepBase<float>;
extern template class TopologyStepBase<double>;
extern template class TopologyStepBase<long double>;
extern template class TopologyStep<float>;
extern template class TopologyStep<double>;
extern template class TopologyStep<long double>;
#endif

}  // namespace topocoords
