// topocoords/step.hpp — one step of eq. (9) of Ho & Komura 2009: control in topology space.
//
// Given the current chains (points P_c, 3 x N_c, and point Jacobians dP_c/dq) and a list of
// tasks, TopologyStep builds and solves, through the pluggable QP interface (topocoords/qp.hpp),
//
//   min_dq  ||dq||^2 + sum_k w_k ||T_k + J_T,k dq - T_d,k||^2 + sum_s w_s ||K_s dq - r_s||^2
//   s.t.    |T_ij + (J_T dq)_ij| <= max(s, |T_ij|)    every entry of every bounded pair
//           K_h dq = r_h                              hard kinematic rows (feet, end effectors)
//           max(lo - q, -max_step) <= dq <= min(hi - q, max_step)   (each side relaxed to 0)
//
// plus, for the tasks of section 3.3, soft rows on sums of writhes and rows |w + dw| <= limit;
// i.e. eq. (9) with delta eliminated (delta = -(T + J_T dq - T_d) weighted by w_k), written as
// the QP  1/2 dq' H dq + g' dq  with  H = I + sum_k w_k J_k'J_k,  g = sum_k w_k J_k'e_k,  e_k the
// current residual, passed in the structured form H = diag(d) + G'G (d = 1, G the stacked rows
// sqrt(w_k) J_k), so the solver never forms H when G has few rows.
//
// Relaxation rule: an entry whose |T_ij| already exceeds s is bounded by |T_ij| (it may not grow,
// it may shrink); a joint already outside its limits may not move further out. So dq = 0 is
// always feasible for the penetration rows, the limits and the trust region; only the hard
// kinematic rows (K_h 0 = r_h fails for r_h != 0) can make a frame infeasible. Then the step
// retries with those rows as soft rows of weight `fallback_kinematic_weight` and reports
// StepStatus::KinematicsRelaxed; if that fails as well it returns dq = 0.
//
// Dropped penetration rows: with a finite trust region |dq_k| <= max_step, row (i, j) satisfies
// |(J_T dq)_ij| <= |J_T,row|_1 max_step; when |T_ij| + 1.01 x that bound < s the row cannot be
// violated by any dq the bounds admit and it is given infinite bounds (no work for the solver).
// This is exact, not a heuristic: the bounds that imply it are part of the same QP.
//
// Tasks (all refer to chains by the index add_chain returned; pairs are between two different
// chains, T is writhe_matrix(P_a, P_b), n_a x n_b, column-major vec):
//   add_pair_tracking(a, b, weight, bounded)   rows sqrt(w) J_T in G, target T_d (set_target);
//                                              bounded: also the penetration rows of the pair
//   add_guard_pair(a, b)                        penetration rows only (nothing passes through)
//   add_writhe_tracking(pairs, coefs, weight)  one soft row on sum_k c_k w(a_k, b_k), w = sum T:
//                                              eq. (10) (a chain through a loop: target raised
//                                              towards 1), set_writhe_target per frame
//   add_bundle_tracking(c, bundle, w, w_spread) eq. (11): the mean writhe of c with the bundle
//                                              tracks a target, rows w_m - mean -> 0 keep the
//                                              spread small
//   add_writhe_bound(a, b, limit)              tangle avoidance: |w + dw| <= max(limit, |w|)
//   settings.far_distance                      the far-pair rule: guard pairs and writhe bounds
//                                              of chains farther apart are skipped (exactly:
//                                              see StepSettings::far_distance)
//   add_kinematic_rows(m, mode, weight)        K dq = r (Hard) or weight ||K dq - r||^2 (Soft);
//                                              K (m x nq), r (m) given per frame
//   set_joint_limits(lo, hi), settings.max_step  bounds on dq
//
// Chains: add_chain(N, columns) registers a chain of N points whose Jacobian is given compactly
// as 3N x columns.size(), column j being coordinate columns[j] of q (chain_jacobian_compact of
// kinematics/jacobians.hpp); add_chain(N) uses all nq columns (chain_jacobian);
// add_constant_chain(N) is an external partner that does not depend on q (no Jacobian).
//
// Frame loop (the step returns dq, it does not apply it):
//   FK(q) -> set_chain(...) for every chain -> set_target / set_kinematic_rows -> solve(q) ->
//   q += dq.  The next solve() compares the writhe matrices it computes with the linear
//   prediction T + J_T dq of the previous one: report().prediction_error (valid when the caller
//   applied the previous dq as returned).
//
// Bad input is a status, never an ensure (the caller's state is never touched; dq = 0):
// points or Jacobians of the wrong size or with a non-finite entry, a missing target, a q of the
// wrong size. Only invalid task / chain indices (a programming error) go through
// TOPOCOORDS_ENSURE, and after such a failure the call does nothing.
//
// Allocation: the object owns every buffer (writhe matrices, gradients, Jacobians, the QP and
// its result, the solver's workspace). After the first solve() with given chain sizes and tasks,
// solve() allocates nothing (tested with a counting operator new), provided the solver's
// solve_into does not (DualActiveSetSolver's does not); the first KinematicsRelaxed frame sizes
// the fallback problem once. set_target(task, TopologyCoordinates) calls desired_writhe_matrix
// and allocates; set_target(task, matrix) does not.
//
// Scalar: float, double or long double (the QP solver needs a floating-point type).
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <type_traits>
#include <utility>
#include <vector>

#include "topocoords/coordinates.hpp"
#include "topocoords/desired.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/jacobian.hpp"
#include "topocoords/qp.hpp"
#include "topocoords/qp/dual_active_set.hpp"
#include "topocoords/writhe.hpp"

namespace topocoords {

/// How a step ended. dq is always finite and satisfies the bounds of the problem it solved.
///   Solved             the QP of eq. (9) was solved; dq is optimal.
///   KinematicsRelaxed  the QP with the hard kinematic rows was not solved (report().qp_status_hard
///                      says why; Infeasible for an over-constrained frame): dq is optimal for
///                      the QP with those rows as soft rows (every bound and penetration row
///                      holds).
///   QpFailed           the solver failed on both problems (qp_status says how): dq = 0.
///   InvalidInput       bad chains, Jacobians, targets, kinematic rows or q: dq = 0, nothing
///   solved.
enum class StepStatus { Solved, KinematicsRelaxed, QpFailed, InvalidInput };

inline const char* to_string(StepStatus status) noexcept {
  switch (status) {
    case StepStatus::Solved:
      return "Solved";
    case StepStatus::KinematicsRelaxed:
      return "KinematicsRelaxed";
    case StepStatus::QpFailed:
      return "QpFailed";
    case StepStatus::InvalidInput:
      return "InvalidInput";
  }
  return "unknown";
}

/// Hard: K dq = r as equality rows. Soft: weight ||K dq - r||^2 in the objective.
enum class KinematicMode { Hard, Soft };

template <class Scalar>
struct StepSettings {
  /// s of eq. (9): the bound on |T_ij + (J_T dq)_ij| of every bounded pair (|T_ij| < 1/2 always).
  Scalar penetration_bound = Scalar(0.2);
  /// Trust region |dq_k| <= max_step (radians, or metres for linear coordinates); +inf: none.
  Scalar max_step = Scalar(0.1);
  /// Drop penetration rows that the trust region proves inactive (see the header comment).
  bool drop_inactive_rows = true;
  /// Weight of the hard kinematic rows when an over-constrained frame makes them soft.
  Scalar fallback_kinematic_weight = Scalar(1e4);
  /// Far-pair rule (section 3.3, tangle avoidance): a guard pair, or a pair used only by writhe
  /// bounds, is skipped for the frame when the bounding boxes of its chains (chain_box_distance,
  /// D) are farther apart than far_distance: its writhe matrix is not computed and its rows are
  /// left out, which is exact while the pair stays far: every |T_ij| <= l_i l_j / (4 pi D^2) and
  /// |w| <= L_a L_b / (4 pi D^2) (gli_far_bound; report().far_writhe_bound is the largest such
  /// bound of the frame), far below s and the writhe limit for D of a few segment lengths. After
  /// the QP, each chain's largest point displacement |J dq| is computed; a skipped pair that the
  /// step would bring within far_distance (D - disp_a - disp_b <= far_distance) is put back and
  /// the QP solved again (report().far_resolves; at most twice), so a skipped pair never gets
  /// closer than far_distance (to first order in dq) before it is evaluated again. Choose
  /// far_distance of a few segment lengths. +inf (the default) never skips.
  Scalar far_distance = std::numeric_limits<Scalar>::infinity();
  /// Warm-start the QP from the previous frame's active set.
  bool warm_start = true;
  QpSettings<Scalar> qp;
};

/// What a step did. Errors are infinity norms; times in seconds (std::chrono::steady_clock).
template <class Scalar>
struct StepReport {
  StepStatus status = StepStatus::InvalidInput;
  QpStatus qp_status = QpStatus::InvalidInput;       ///< of the QP that gave dq (or the last tried)
  QpStatus qp_status_hard = QpStatus::InvalidInput;  ///< of the first QP, with the hard rows
  int qp_iterations = 0;                             ///< both QPs together
  /// max over tracking tasks of |T - T_d| before the step, and |T + J_T dq - T_d| after (linear).
  Scalar tracking_error = Scalar(0);
  Scalar predicted_tracking_error = Scalar(0);
  /// Largest excess of the linear prediction |T + J_T dq| over its bound max(s, |T|) (<= 0 up to
  /// the QP's feasibility tolerance when Solved).
  Scalar penetration_excess = Scalar(0);
  /// |K_h dq - r_h| of the hard kinematic rows.
  Scalar kinematic_residual = Scalar(0);
  /// max over writhe tracking tasks of |value - target| before the step, and after (linear).
  Scalar writhe_tracking_error = Scalar(0);
  Scalar predicted_writhe_tracking_error = Scalar(0);
  /// Largest excess of the linear prediction |w + dw| over its bound max(limit, |w|) of the
  /// writhe bounds (<= 0 up to the QP's tolerance when Solved; 0 when there are none).
  Scalar writhe_bound_excess = Scalar(0);
  /// Pairs skipped by the far-pair rule this frame, and the largest gli_far_bound of their
  /// total writhe (0 if none skipped).
  Eigen::Index skipped_pairs = 0;
  Scalar far_writhe_bound = Scalar(0);
  /// QP solves repeated because the step would have brought a skipped pair within far_distance.
  int far_resolves = 0;
  /// max |T_now - (T_prev + J_T,prev dq_prev)| over all bounded and tracked pairs: how well the
  /// previous step's linearisation predicted this frame (NaN on the first frame or after a change
  /// of sizes / a failed step).
  Scalar prediction_error = std::numeric_limits<Scalar>::quiet_NaN();
  Eigen::Index penetration_rows = 0;    ///< penetration rows in the QP (finite bounds)
  Eigen::Index dropped_rows = 0;        ///< penetration rows proven inactive and dropped
  Eigen::Index active_penetration = 0;  ///< penetration rows at a bound at the solution
  Eigen::Index active_bounds = 0;       ///< joint limits / trust-region bounds at the solution
  double time_writhe = 0;               ///< writhe matrices, their gradients and the chain rule
  double time_assemble = 0;             ///< the QP's matrices
  double time_qp = 0;                   ///< the solver
  double time_total = 0;
};

template <class Scalar, class Solver = DualActiveSetSolver<Scalar>>
class TopologyStep {
  static_assert(std::is_floating_point<Scalar>::value,
                "TopologyStep needs float, double or long double (the QP is solved numerically)");
  static_assert(is_qp_solver_v<Solver, Scalar>,
                "Solver does not model the QP solver concept (topocoords/qp.hpp)");

 public:
  using Index = Eigen::Index;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Matrix3X = Eigen::Matrix<Scalar, 3, Eigen::Dynamic>;
  using RowVector = Eigen::Matrix<Scalar, 1, Eigen::Dynamic>;
  using Clock = std::chrono::steady_clock;

  /// A step over nq generalised coordinates.
  explicit TopologyStep(Index nq, Solver solver = Solver()) : nq_(nq), solver_(std::move(solver)) {
    TOPOCOORDS_ENSURE(nq >= 0, "TopologyStep: nq must be >= 0");
    if (nq_ < 0) nq_ = 0;
  }

  Index num_coordinates() const noexcept { return nq_; }
  StepSettings<Scalar>& settings() noexcept { return settings_; }
  const StepSettings<Scalar>& settings() const noexcept { return settings_; }
  Solver& solver() noexcept { return solver_; }

  // ------------------------------------------------------------------------------------------
  // Chains.

  /// A chain of N points whose Jacobian covers all nq coordinates: set_chain(c, P, J) with
  /// P 3 x N and J 3N x nq (chain_jacobian). Returns its index.
  int add_chain(Index num_points) {
    std::vector<int> all(static_cast<std::size_t>(nq_));
    for (Index i = 0; i < nq_; ++i) all[static_cast<std::size_t>(i)] = static_cast<int>(i);
    return add_chain(num_points, all);
  }
  /// A chain whose Jacobian is compact: J is 3N x columns.size(), column j = coordinate
  /// columns[j] (chain_jacobian_compact with columns = PointChain::coordinates()).
  int add_chain(Index num_points, const std::vector<int>& columns) {
    bool ok = num_points >= 2;
    for (int c : columns) ok = ok && c >= 0 && c < nq_;
    TOPOCOORDS_ENSURE(ok, "add_chain: needs >= 2 points and columns in [0, nq)");
    if (!ok) return -1;
    Chain ch;
    ch.N = num_points;
    ch.columns = columns;
    ch.P = Matrix3X::Zero(3, num_points);
    ch.J = Matrix::Zero(3 * num_points, static_cast<Index>(columns.size()));
    chains_.push_back(std::move(ch));
    invalidate();
    return static_cast<int>(chains_.size()) - 1;
  }
  /// An external partner of N points that does not depend on q: set_chain_points(c, P).
  int add_constant_chain(Index num_points) { return add_chain(num_points, std::vector<int>()); }

  /// This frame's points (3 x N) and Jacobian (3N x columns) of chain c. Wrong sizes or
  /// non-finite entries are recorded and make the next solve() return InvalidInput.
  template <class DP, class DJ>
  void set_chain(int c, const Eigen::MatrixBase<DP>& P, const Eigen::MatrixBase<DJ>& J) {
    if (!check_chain_index(c)) return;
    Chain& ch = chains_[static_cast<std::size_t>(c)];
    ch.valid = P.rows() == 3 && P.cols() == ch.N && J.rows() == 3 * ch.N && J.cols() == ch.J.cols();
    if (!ch.valid) return;
    ch.P = P.template cast<Scalar>();
    ch.J = J.template cast<Scalar>();
    ch.valid = ch.P.allFinite() && ch.J.allFinite();
  }
  /// Points only (a constant chain, or a chain whose Jacobian is unchanged).
  template <class DP>
  void set_chain_points(int c, const Eigen::MatrixBase<DP>& P) {
    if (!check_chain_index(c)) return;
    Chain& ch = chains_[static_cast<std::size_t>(c)];
    ch.valid = P.rows() == 3 && P.cols() == ch.N;
    if (!ch.valid) return;
    ch.P = P.template cast<Scalar>();
    ch.valid = ch.P.allFinite() && ch.J.allFinite();
  }

  // ------------------------------------------------------------------------------------------
  // Tasks.

  /// Track a target writhe matrix between chains a and b (weight w_k of eq. (9)'s delta term;
  /// the paper's weight is 1). bounded: also bound |T + J_T dq| <= s on this pair.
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
    Pair& p = pairs_[static_cast<std::size_t>(tasks_[static_cast<std::size_t>(task)].index)];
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
    const Pair& p = pairs_[static_cast<std::size_t>(tasks_[static_cast<std::size_t>(task)].index)];
    set_target(task, desired_writhe_matrix<Scalar>(p.n1, p.n2, target));
  }
  /// Total-writhe tracking (eq. (10) for one loop, eq. (11) for a bundle's mean): one soft row
  ///   weight (sum_k c_k w(a_k, b_k) + sum_k c_k dw_k/dq dq - target)^2,
  /// w(a, b) = sum_ij T_ij of writhe_matrix(P_a, P_b) (symmetric in a, b). Set the target with
  /// set_writhe_target before the first solve; set_weight(task, 0) switches the row off.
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
    WritheTask w;
    w.terms.reserve(pairs.size());
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      const int pr = writhe_pair(pairs[k].first, pairs[k].second);
      pairs_[static_cast<std::size_t>(pr)].tracked_sum = true;
      pairs_[static_cast<std::size_t>(pr)].needs_sum = true;
      w.terms.emplace_back(pr, coefficients[k]);
    }
    w.weight = weight;
    writhe_tasks_.push_back(std::move(w));
    tasks_.push_back(Task{TaskKind::Writhe, static_cast<int>(writhe_tasks_.size()) - 1});
    invalidate();
    return static_cast<int>(tasks_.size()) - 1;
  }
  /// The target of a writhe tracking task (finite; a NaN target makes solve() InvalidInput).
  void set_writhe_target(int task, Scalar target) {
    if (!check_kind(task, TaskKind::Writhe)) return;
    WritheTask& w = writhe_tasks_[static_cast<std::size_t>(tasks_[static_cast<std::size_t>(task)].index)];
    w.target = target;
    w.has_target = std::isfinite(target);
  }
  /// Tangle avoidance (section 3.3): the two-sided QP row |w(a, b) + dw| <= max(limit, |w(a, b)|)
  /// (relaxed like the penetration bound, so dq = 0 stays feasible when |w| already exceeds
  /// limit: it may shrink, not grow). The pair is subject to the far-pair rule.
  int add_writhe_bound(int a, int b, Scalar limit = Scalar(0.5)) {
    const bool ok = valid_chain(a) && valid_chain(b) && a != b && limit >= Scalar(0);
    TOPOCOORDS_ENSURE(ok, "add_writhe_bound: two different chains and a limit >= 0");
    if (!ok) return -1;
    WritheBound wb;
    wb.pair = writhe_pair(a, b);
    pairs_[static_cast<std::size_t>(wb.pair)].needs_sum = true;
    wb.limit = limit;
    bounds_.push_back(wb);
    tasks_.push_back(Task{TaskKind::Bound, static_cast<int>(bounds_.size()) - 1});
    invalidate();
    return static_cast<int>(tasks_.size()) - 1;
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
  /// tracking task's sum_k c_k w_k, a writhe bound's w(a, b), a pair task's sum of T. NaN before
  /// the first solve and for kinematic tasks; 0 for a pair skipped by the far-pair rule.
  Scalar writhe_value(int task) const {
    const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
    if (!check_task(task)) return nan;
    const Task& t = tasks_[static_cast<std::size_t>(task)];
    if (!shaped_ || !solved_once_) return nan;
    switch (t.kind) {
      case TaskKind::Writhe:
        return writhe_tasks_[static_cast<std::size_t>(t.index)].value;
      case TaskKind::Bound:
        return pairs_[static_cast<std::size_t>(bounds_[static_cast<std::size_t>(t.index)].pair)].w;
      case TaskKind::Pair:
        return pairs_[static_cast<std::size_t>(t.index)].w;
      case TaskKind::Kinematic:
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
    Task& t = tasks_[static_cast<std::size_t>(task)];
    const bool weighted = t.kind != TaskKind::Bound && !t.guard;
    TOPOCOORDS_ENSURE(weighted, "set_weight: a writhe bound or a guard pair has no weight");
    if (!weighted) return;
    if (t.kind == TaskKind::Pair) {
      pairs_[static_cast<std::size_t>(t.index)].weight = weight;
    } else if (t.kind == TaskKind::Writhe) {
      writhe_tasks_[static_cast<std::size_t>(t.index)].weight = weight;
    } else {
      kin_[static_cast<std::size_t>(t.index)].weight = weight;
    }
  }

  /// m kinematic rows K dq = r (K m x nq, r m; set_kinematic_rows each frame): an end effector
  /// (point_jacobian, r = its desired displacement), a fixed point (r = 0), the centre of mass.
  int add_kinematic_rows(Index m, KinematicMode mode = KinematicMode::Hard,
                         Scalar weight = Scalar(1)) {
    const bool ok = m >= 1 && weight >= Scalar(0);
    TOPOCOORDS_ENSURE(ok, "add_kinematic_rows: m must be >= 1 and the weight >= 0");
    if (!ok) return -1;
    Kinematic k;
    k.m = m;
    k.mode = mode;
    k.weight = weight;
    k.K = Matrix::Zero(m, nq_);
    k.r = Vector::Zero(m);
    kin_.push_back(std::move(k));
    tasks_.push_back(Task{TaskKind::Kinematic, static_cast<int>(kin_.size()) - 1});
    invalidate();
    return static_cast<int>(tasks_.size()) - 1;
  }
  template <class DK, class Dr>
  void set_kinematic_rows(int task, const Eigen::MatrixBase<DK>& K,
                          const Eigen::MatrixBase<Dr>& r) {
    if (!check_task(task)) return;
    const Task& t = tasks_[static_cast<std::size_t>(task)];
    const bool kind_ok = t.kind == TaskKind::Kinematic;
    TOPOCOORDS_ENSURE(kind_ok, "set_kinematic_rows: not a kinematic task");
    if (!kind_ok) return;
    Kinematic& k = kin_[static_cast<std::size_t>(t.index)];
    k.valid = K.rows() == k.m && K.cols() == nq_ && r.size() == k.m;
    if (!k.valid) return;
    k.K = K.template cast<Scalar>();
    for (Index i = 0; i < k.m; ++i) k.r(i) = static_cast<Scalar>(r(i));
    k.valid = k.K.allFinite() && k.r.allFinite();
  }

  /// Joint limits lo <= q <= hi (nq each, entries may be +-inf; KinematicTree::lower_limits()).
  template <class DL, class DU>
  void set_joint_limits(const Eigen::MatrixBase<DL>& lo, const Eigen::MatrixBase<DU>& hi) {
    const bool ok = lo.size() == nq_ && hi.size() == nq_;
    TOPOCOORDS_ENSURE(ok, "set_joint_limits: lo and hi must have nq entries");
    if (!ok) return;
    lo_.resize(nq_);
    hi_.resize(nq_);
    for (Index i = 0; i < nq_; ++i) {
      lo_(i) = static_cast<Scalar>(lo(i));
      hi_(i) = static_cast<Scalar>(hi(i));
    }
  }

  // ------------------------------------------------------------------------------------------
  // The step.

  /// Builds and solves eq. (9) at configuration q (nq; used for the joint limits only) with the
  /// chains, targets and rows set for this frame. Returns dq (nq); see report().
  const Vector& solve(const Eigen::Ref<const Vector>& q) {
    const auto t0 = Clock::now();
    report_ = StepReport<Scalar>();
    dq_.setZero(nq_);
    if (!inputs_valid(q)) {
      report_.status = StepStatus::InvalidInput;
      have_prediction_ = false;
      report_.time_total = seconds(t0, Clock::now());
      return dq_;
    }
    shape();
    // 1. Writhe matrices, their gradients, d vec(T)/dq (chain rule, scattered to full q); the
    //    far-pair rule first.
    Scalar pred_err = Scalar(0);
    const bool far_rule = settings_.far_distance < std::numeric_limits<Scalar>::infinity();
    if (far_rule) {
      for (Chain& c : chains_) c.length = chain_length(c.P);
    }
    for (Pair& p : pairs_) {
      const Chain& A = chains_[static_cast<std::size_t>(p.a)];
      const Chain& B = chains_[static_cast<std::size_t>(p.b)];
      p.skipped = false;
      if (far_rule && p.kind != PairKind::Tracking && !p.tracked_sum) {
        p.box_distance = chain_box_distance(A.P, B.P);
        p.skipped = p.box_distance > settings_.far_distance;
      }
      if (p.skipped) {
        skip_pair(p);
        continue;
      }
      evaluate_pair(p, pred_err);
    }
    evaluate_writhe_tasks();
    report_.prediction_error =
        have_prediction_ ? pred_err : std::numeric_limits<Scalar>::quiet_NaN();
    solved_once_ = true;
    const auto t1 = Clock::now();
    // 2. The QP; with the far-pair rule, solved again with the pairs the step would bring within
    //    far_distance put back (to first order: |J dq| per point against the box distance).
    double t_assemble = 0, t_qp = 0;
    bool solved = false;
    const QpResult<Scalar>* used = &result_;
    for (int round = 0;; ++round) {
      const auto ta = Clock::now();
      assemble(q, problem_, false);
      const auto tb = Clock::now();
      QpStatus st = qp_solve_into(solver_, problem_, settings_.qp, result_,
                                  settings_.warm_start && warm_ok_ ? QpStart::Warm : QpStart::Cold);
      report_.qp_status = st;
      report_.qp_status_hard = st;
      report_.qp_iterations += result_.iterations;
      warm_ok_ = st == QpStatus::Solved;
      solved = st == QpStatus::Solved && result_.x.allFinite();
      used = &result_;
      report_.status = StepStatus::Solved;
      if (!solved && has_hard_rows_) {
        assemble(q, fallback_, true);
        const QpStatus st2 = qp_solve_into(solver_, fallback_, settings_.qp, fallback_result_);
        report_.qp_status = st2;
        report_.qp_iterations += fallback_result_.iterations;
        solved = st2 == QpStatus::Solved && fallback_result_.x.allFinite();
        used = &fallback_result_;
        report_.status = StepStatus::KinematicsRelaxed;
      }
      const auto tc = Clock::now();
      t_assemble += seconds(ta, tb);
      t_qp += seconds(tb, tc);
      if (!solved || report_.skipped_pairs == 0 || round >= 2) break;
      if (!restore_approached_pairs(used->x)) break;
      ++report_.far_resolves;
      Scalar ignored = Scalar(0);
      for (Pair& p : pairs_) {
        if (p.restored) {
          evaluate_pair(p, ignored);
          p.restored = false;
        }
      }
      evaluate_writhe_tasks();
    }
    if (solved) {
      dq_ = used->x;
    } else {
      report_.status = StepStatus::QpFailed;
      dq_.setZero();
    }
    finish_report(*used, solved);
    report_.time_writhe = seconds(t0, t1);
    report_.time_assemble = t_assemble;
    report_.time_qp = t_qp;
    report_.time_total = seconds(t0, Clock::now());
    return dq_;
  }

  const Vector& dq() const noexcept { return dq_; }
  const StepReport<Scalar>& report() const noexcept { return report_; }
  /// The writhe matrix of a pair task at the last solve() (n_a x n_b), and d vec(T)/dq
  /// ((n_a n_b) x nq).
  const Matrix& writhe(int task) const { return pair_of(task).T; }
  /// Built on demand from the compact Jacobian (allocates on the first call per pair).
  const Matrix& writhe_jacobian(int task) const {
    const Pair& p = pair_of(task);
    p.JT.setZero(p.n1 * p.n2, nq_);
    for (std::size_t j = 0; j < p.cols.size(); ++j) p.JT.col(p.cols[j]) += p.Jc.col(static_cast<Index>(j));
    return p.JT;
  }
  /// The QP of the last solve() (for inspection or for another solver).
  const QpProblem<Scalar>& problem() const noexcept { return problem_; }

 private:
  enum class PairKind { Tracking, Guard, Writhe };  // Writhe: only its sum is used
  enum class TaskKind { Pair, Kinematic, Writhe, Bound };
  struct Task {
    TaskKind kind;
    int index;
    bool guard = false;  // a guard pair's task: no target, no weight (the pair may be shared)
  };
  struct Chain {
    Index N = 0;
    std::vector<int> columns;
    Matrix3X P;
    Matrix J;  // 3N x columns.size()
    bool valid = false;
    Scalar length = Scalar(0);        // chain_length(P) (far-pair rule)
    Scalar displacement = Scalar(0);  // max over points of |J dq| (far-pair rule)
    Vector dqc, jdq;                  // dq on the chain's columns, J dq
  };
  struct Pair {
    int a = 0, b = 0;
    PairKind kind = PairKind::Tracking;
    Scalar weight = Scalar(1);
    bool bounded = true;
    Index n1 = 0, n2 = 0;
    Matrix T, target, predicted;
    Matrix Jc;  // (n1 n2) x (cols_a + cols_b)
    std::vector<int> cols;  // column j of Jc is coordinate cols[j] (a's columns, then b's)
    Vector dqc;             // dq on cols
    mutable Matrix JT;      // (n1 n2) x nq, only for writhe_jacobian()
    bool has_target = false;
    bool tracked_sum = false;        // a writhe tracking task uses w (never skipped)
    bool needs_sum = false;          // a writhe task or bound uses w and wrow
    bool skipped = false;            // by the far-pair rule, this frame
    bool predicted_valid = false;    // `predicted` holds last frame's T + J_T dq
    Scalar w = Scalar(0);            // sum of T
    RowVector wrow;                  // dw/dq = 1' J_T (1 x nq)
    Scalar far_bound = Scalar(0);    // gli_far_bound of w when skipped
    bool restored = false;                 // put back by the far-pair check this frame
    Scalar box_distance = Scalar(0);
  };
  struct WritheTask {
    std::vector<std::pair<int, Scalar>> terms;  // (pair index, coefficient)
    Scalar weight = Scalar(1);
    Scalar target = Scalar(0);
    bool has_target = false;
    Scalar value = Scalar(0);
  };
  struct WritheBound {
    int pair = 0;
    Scalar limit = Scalar(0.5);
  };
  struct Kinematic {
    Index m = 0;
    KinematicMode mode = KinematicMode::Hard;
    Scalar weight = Scalar(1);
    Matrix K;
    Vector r;
    bool valid = false;
  };

  static double seconds(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
  }
  void invalidate() {
    shaped_ = false;
    warm_ok_ = false;
    have_prediction_ = false;
  }
  bool valid_chain(int c) const { return c >= 0 && static_cast<std::size_t>(c) < chains_.size(); }
  bool check_kind(int t, TaskKind kind) const {
    if (!check_task(t)) return false;
    const bool ok = tasks_[static_cast<std::size_t>(t)].kind == kind;
    TOPOCOORDS_ENSURE(ok, "TopologyStep: the task is not of the kind this call needs");
    return ok;
  }
  /// The pair (a, b) or (b, a) whose sum a writhe task or bound uses: an existing pair of those
  /// chains, else a new Writhe pair (no rows of its own).
  int writhe_pair(int a, int b) {
    for (std::size_t k = 0; k < pairs_.size(); ++k) {
      const Pair& p = pairs_[k];
      if ((p.a == a && p.b == b) || (p.a == b && p.b == a)) return static_cast<int>(k);
    }
    Pair p;
    p.a = a;
    p.b = b;
    p.kind = PairKind::Writhe;
    p.weight = Scalar(0);
    p.bounded = false;
    p.n1 = chains_[static_cast<std::size_t>(a)].N - 1;
    p.n2 = chains_[static_cast<std::size_t>(b)].N - 1;
    pairs_.push_back(std::move(p));
    return static_cast<int>(pairs_.size()) - 1;
  }
  bool check_chain_index(int c) const {
    const bool ok = c >= 0 && static_cast<std::size_t>(c) < chains_.size();
    TOPOCOORDS_ENSURE(ok, "TopologyStep: no such chain");
    return ok;
  }
  bool check_task(int t) const {
    const bool ok = t >= 0 && static_cast<std::size_t>(t) < tasks_.size();
    TOPOCOORDS_ENSURE(ok, "TopologyStep: no such task");
    return ok;
  }
  bool check_pair_task(int t) const {
    if (!check_task(t)) return false;
    const bool ok = tasks_[static_cast<std::size_t>(t)].kind == TaskKind::Pair;
    TOPOCOORDS_ENSURE(ok, "TopologyStep: not a pair task");
    return ok;
  }
  bool check_tracking_task(int t) const {
    if (!check_pair_task(t)) return false;
    const bool ok = !tasks_[static_cast<std::size_t>(t)].guard;
    TOPOCOORDS_ENSURE(ok, "TopologyStep: a guard pair has no target");
    return ok;
  }
  const Pair& pair_of(int task) const {
    static const Pair empty;
    if (!check_pair_task(task)) return empty;
    return pairs_[static_cast<std::size_t>(tasks_[static_cast<std::size_t>(task)].index)];
  }

  int add_pair(int a, int b, PairKind kind, Scalar weight, bool bounded) {
    const bool ok = check_chain_index(a) && check_chain_index(b) && a != b && weight >= Scalar(0);
    TOPOCOORDS_ENSURE(ok, "add_pair: two different chains and a weight >= 0");
    if (!ok) return -1;
    // One writhe matrix per pair of chains: a guard on chains that already form a pair (either
    // order) bounds that pair; a tracking task upgrades an untracked pair of the same order.
    for (std::size_t k = 0; k < pairs_.size(); ++k) {
      Pair& q = pairs_[k];
      const bool same = q.a == a && q.b == b, swapped = q.a == b && q.b == a;
      const bool reuse = kind == PairKind::Guard ? (same || swapped)
                                                 : (same && q.kind != PairKind::Tracking);
      if (!reuse) continue;
      if (kind == PairKind::Tracking) {
        q.kind = PairKind::Tracking;
        q.weight = weight;
      }
      q.bounded = q.bounded || bounded;
      tasks_.push_back(Task{TaskKind::Pair, static_cast<int>(k), kind == PairKind::Guard});
      invalidate();
      return static_cast<int>(tasks_.size()) - 1;
    }
    Pair p;
    p.a = a;
    p.b = b;
    p.kind = kind;
    p.weight = weight;
    p.bounded = bounded;
    p.n1 = chains_[static_cast<std::size_t>(a)].N - 1;
    p.n2 = chains_[static_cast<std::size_t>(b)].N - 1;
    pairs_.push_back(std::move(p));
    tasks_.push_back(Task{TaskKind::Pair, static_cast<int>(pairs_.size()) - 1, kind == PairKind::Guard});
    invalidate();
    return static_cast<int>(tasks_.size()) - 1;
  }

  bool inputs_valid(const Eigen::Ref<const Vector>& q) const {
    if (q.size() != nq_ || !q.allFinite()) return false;
    for (const Chain& c : chains_) {
      if (!c.valid) return false;
    }
    for (const Pair& p : pairs_) {
      if (p.kind == PairKind::Tracking && !p.has_target) return false;
    }
    for (const Kinematic& k : kin_) {
      if (!k.valid) return false;
    }
    for (const WritheTask& t : writhe_tasks_) {
      if (!t.has_target) return false;
    }
    const Scalar s = settings_.penetration_bound;
    return s >= Scalar(0) && settings_.max_step > Scalar(0);  // false for NaN as well
  }

  /// Sizes every buffer for the current tasks (once; no allocation afterwards).
  void shape() {
    if (shaped_) return;
    tracking_rows_ = 0;
    penetration_rows_ = 0;
    hard_rows_ = 0;
    soft_rows_ = 0;
    for (Pair& p : pairs_) {
      const Index r = p.n1 * p.n2;
      // zero-filled: a pair skipped by the far-pair rule keeps these (finite) values
      p.T.setZero(p.n1, p.n2);
      p.predicted.setZero(p.n1, p.n2);
      p.Jc.setZero(r, chains_[static_cast<std::size_t>(p.a)].J.cols() +
                          chains_[static_cast<std::size_t>(p.b)].J.cols());
      const Chain& ca = chains_[static_cast<std::size_t>(p.a)];
      const Chain& cb = chains_[static_cast<std::size_t>(p.b)];
      p.cols = ca.columns;
      p.cols.insert(p.cols.end(), cb.columns.begin(), cb.columns.end());
      p.dqc.setZero(static_cast<Index>(p.cols.size()));
      p.wrow.setZero(nq_);
      p.predicted_valid = false;
      if (p.kind == PairKind::Tracking) tracking_rows_ += r;
      if (p.bounded) penetration_rows_ += r;
    }
    tracking_rows_ += static_cast<Index>(writhe_tasks_.size());
    bound_rows_ = static_cast<Index>(bounds_.size());
    for (const Kinematic& k : kin_) {
      if (k.mode == KinematicMode::Hard) {
        hard_rows_ += k.m;
      } else {
        soft_rows_ += k.m;
      }
    }
    has_hard_rows_ = hard_rows_ > 0;
    for (Chain& c : chains_) {
      c.dqc.setZero(c.J.cols());
      c.jdq.setZero(3 * c.N);
    }
    Index maxN = 0;
    for (const Chain& c : chains_) maxN = std::max(maxN, c.N);
    wws_.reserve(maxN, maxN);
    grad_.g.resize(0, 12);
    dq_.setZero(nq_);
    c_filled_[0] = c_filled_[1] = false;
    shaped_ = true;
  }

  /// A pair skipped by the far-pair rule: no writhe computed, its rows ignored this frame.
  void skip_pair(Pair& p) {
    const Chain& A = chains_[static_cast<std::size_t>(p.a)];
    const Chain& B = chains_[static_cast<std::size_t>(p.b)];
    p.skipped = true;
    p.far_bound = gli_far_bound(A.length, B.length, p.box_distance);
    ++report_.skipped_pairs;
    report_.far_writhe_bound = std::max(report_.far_writhe_bound, p.far_bound);
    p.T.setZero();
    p.w = Scalar(0);
    p.predicted_valid = false;  // Jc and wrow keep finite stale values; no row reads them
  }
  void evaluate_pair(Pair& p, Scalar& pred_err) {
    const Chain& A = chains_[static_cast<std::size_t>(p.a)];
    const Chain& B = chains_[static_cast<std::size_t>(p.b)];
    writhe_matrix_into(A.P, B.P, p.T, wws_);
    if (have_prediction_ && p.predicted_valid) {
      pred_err = std::max(pred_err, (p.T - p.predicted).cwiseAbs().maxCoeff());
    }
    writhe_matrix_gradients_into(A.P, B.P, grad_, wws_);
    p.Jc.setZero();
    detail::accumulate_chain(grad_, 0, A.J, p.Jc, 0);
    detail::accumulate_chain(grad_, 1, B.J, p.Jc, A.J.cols());
    p.w = p.T.sum();
    if (p.needs_sum) {  // dw/dq = 1' J_T: column sums of Jc, scattered
      p.wrow.setZero();
      for (std::size_t j = 0; j < p.cols.size(); ++j) p.wrow(p.cols[j]) += p.Jc.col(static_cast<Index>(j)).sum();
    }
  }
  void evaluate_writhe_tasks() {
    for (WritheTask& t : writhe_tasks_) {
      t.value = Scalar(0);
      for (const auto& term : t.terms) t.value += term.second * pairs_[static_cast<std::size_t>(term.first)].w;
    }
  }
  /// After a solve with skipped pairs: each chain's largest point displacement |J dq| (first
  /// order); a skipped pair whose chains could come within far_distance (box distance minus both
  /// displacements) is put back. Returns whether any was.
  bool restore_approached_pairs(const Vector& x) {
    for (Chain& c : chains_) {
      c.displacement = Scalar(0);
      if (c.J.cols() == 0) continue;
      for (std::size_t j = 0; j < c.columns.size(); ++j) c.dqc(static_cast<Index>(j)) = x(c.columns[j]);
      c.jdq.noalias() = c.J * c.dqc;
      for (Index k = 0; k < c.N; ++k) c.displacement = std::max(c.displacement, c.jdq.template segment<3>(3 * k).norm());
    }
    bool any = false;
    for (Pair& p : pairs_) {
      if (!p.skipped) continue;
      const Scalar d = chains_[static_cast<std::size_t>(p.a)].displacement +
                       chains_[static_cast<std::size_t>(p.b)].displacement;
      if (!(p.box_distance - d > settings_.far_distance)) {
        p.skipped = false;
        p.restored = true;
        --report_.skipped_pairs;
        any = true;
      }
    }
    if (any) {  // the bound over what is still skipped
      report_.far_writhe_bound = Scalar(0);
      for (const Pair& p : pairs_) {
        if (p.skipped) report_.far_writhe_bound = std::max(report_.far_writhe_bound, p.far_bound);
      }
    }
    return any;
  }

  /// rows [r0, r0 + Jc.rows()) of M (nq columns) = scale * Jc scattered by `cols` (J_T).
  static void scatter_rows(const Matrix& Jc, const std::vector<int>& cols, Scalar scale, Matrix& M,
                           Index r0) {
    auto block = M.middleRows(r0, Jc.rows());
    block.setZero();
    for (std::size_t j = 0; j < cols.size(); ++j) block.col(cols[j]) += scale * Jc.col(static_cast<Index>(j));
  }

  /// Fills `p` for this frame. relaxed: hard kinematic rows become soft rows of weight
  /// fallback_kinematic_weight.
  void assemble(const Eigen::Ref<const Vector>& q, QpProblem<Scalar>& p, bool relaxed) {
    const int which = relaxed ? 1 : 0;
    const Scalar inf = std::numeric_limits<Scalar>::infinity();
    const Index hard = relaxed ? 0 : hard_rows_;
    const Index gram = tracking_rows_ + soft_rows_ + (relaxed ? hard_rows_ : 0);
    p.hessian_form = QpHessianForm::DiagonalPlusGram;
    p.d.setOnes(nq_);
    p.J.resize(gram, nq_);
    e_.resize(gram);
    p.g.resize(nq_);
    p.A.resize(hard, nq_);
    p.b.resize(hard);
    const Index crows = penetration_rows_ + bound_rows_;
    if (p.C.rows() != crows || p.C.cols() != nq_ || !c_filled_[which]) {
      p.C.setZero(crows, nq_);  // once per shape: free rows keep finite values from here on
      c_filled_[which] = true;
    }
    p.l.resize(crows);
    p.u.resize(crows);
    p.lb.resize(nq_);
    p.ub.resize(nq_);
    Index gr = 0, ar = 0, cr = 0;
    const Scalar s = settings_.penetration_bound;
    const Scalar step = settings_.max_step;
    Index dropped = 0;
    for (Pair& pr : pairs_) {
      const Index r = pr.n1 * pr.n2;
      if (pr.kind == PairKind::Tracking) {
        const Scalar sw = std::sqrt(pr.weight);
        scatter_rows(pr.Jc, pr.cols, sw, p.J, gr);
        for (Index j = 0; j < pr.n2; ++j) {
          for (Index i = 0; i < pr.n1; ++i) {
            e_(gr + i + pr.n1 * j) = sw * (pr.T(i, j) - pr.target(i, j));
          }
        }
        gr += r;
      }
      if (pr.bounded && pr.skipped) {
        // far-pair rule: free rows (infinite bounds), not read by the solver; C keeps finite
        // stale values there
        p.l.segment(cr, r).setConstant(-inf);
        p.u.segment(cr, r).setConstant(inf);
        dropped += r;
        cr += r;
      } else if (pr.bounded) {
        for (Index j = 0; j < pr.n2; ++j) {
          for (Index i = 0; i < pr.n1; ++i) {
            const Index k = i + pr.n1 * j, row = cr + k;
            const Scalar t = pr.T(i, j);
            const Scalar bound = std::max(s, std::abs(t));  // the relaxation rule
            bool drop = false;
            if (settings_.drop_inactive_rows && step < inf) {
              // |(J_T dq)_k| <= |Jc row k|_1 max_step (>= the merged row's 1-norm when chains
              // share coordinates: conservative); 1.01: margin for the solver's feasibility
              // tolerance on the trust region.
              const Scalar reach = pr.Jc.row(k).cwiseAbs().sum() * step * Scalar(1.01);
              drop = std::abs(t) + reach < s;
            }
            if (drop) {  // a free row: C keeps finite stale values, never read
              p.l(row) = -inf;
              p.u(row) = inf;
              ++dropped;
            } else {
              p.C.row(row).setZero();
              for (std::size_t c = 0; c < pr.cols.size(); ++c) p.C(row, pr.cols[c]) += pr.Jc(k, static_cast<Index>(c));
              p.l(row) = -bound - t;
              p.u(row) = bound - t;
            }
          }
        }
        cr += r;
      }
    }
    // Writhe bounds (tangle avoidance): |w + wrow dq| <= max(limit, |w|), same drop rule.
    for (const WritheBound& wb : bounds_) {
      const Pair& pr = pairs_[static_cast<std::size_t>(wb.pair)];
      bool drop = pr.skipped;
      if (!pr.skipped) {
        p.C.row(cr) = pr.wrow;
        if (settings_.drop_inactive_rows && step < inf) {
          const Scalar reach = pr.wrow.cwiseAbs().sum() * step * Scalar(1.01);
          drop = std::abs(pr.w) + reach < wb.limit;
        }
      } else {
        p.C.row(cr).setZero();
      }
      if (drop) {
        p.l(cr) = -inf;
        p.u(cr) = inf;
        ++dropped;
      } else {
        const Scalar bound = std::max(wb.limit, std::abs(pr.w));
        p.l(cr) = -bound - pr.w;
        p.u(cr) = bound - pr.w;
      }
      ++cr;
    }
    // Writhe tracking rows: sqrt(weight) (sum_k c_k wrow_k) dq ~ -sqrt(weight) (value - target).
    for (const WritheTask& t : writhe_tasks_) {
      const Scalar sw = std::sqrt(t.weight);
      p.J.row(gr).setZero();
      for (const auto& term : t.terms) {
        p.J.row(gr) += (sw * term.second) * pairs_[static_cast<std::size_t>(term.first)].wrow;
      }
      e_(gr) = sw * (t.value - t.target);
      ++gr;
    }
    for (const Kinematic& k : kin_) {
      const bool as_hard = k.mode == KinematicMode::Hard && !relaxed;
      if (as_hard) {
        p.A.middleRows(ar, k.m) = k.K;
        p.b.segment(ar, k.m) = k.r;
        ar += k.m;
      } else {
        const Scalar w =
            k.mode == KinematicMode::Hard ? settings_.fallback_kinematic_weight : k.weight;
        const Scalar sw = std::sqrt(w);
        p.J.middleRows(gr, k.m) = sw * k.K;
        e_.segment(gr, k.m) = -sw * k.r;
        gr += k.m;
      }
    }
    // g = G' e (H = I + G'G, the 1/2-scaled objective of eq. (9) with delta eliminated).
    p.g.noalias() = p.J.transpose() * e_;
    const bool limits = lo_.size() == nq_ && hi_.size() == nq_;
    for (Index i = 0; i < nq_; ++i) {
      Scalar lo = -step, hi = step;
      if (limits) {
        lo = std::max(lo, lo_(i) - q(i));
        hi = std::min(hi, hi_(i) - q(i));
      }
      p.lb(i) = std::min(lo, Scalar(0));  // a joint outside its limits may not go further out
      p.ub(i) = std::max(hi, Scalar(0));
    }
    report_.penetration_rows = crows - dropped;
    report_.dropped_rows = dropped;
  }

  void finish_report(const QpResult<Scalar>& r, bool solved) {
    const Scalar inf = std::numeric_limits<Scalar>::infinity();
    Scalar track = 0, pred_track = 0, excess = -inf;
    const Scalar s = settings_.penetration_bound;
    for (Pair& p : pairs_) {
      if (p.skipped) continue;
      // predicted = T + J_T dq, reshaped column-major.
      Eigen::Map<Vector> pred(p.predicted.data(), p.n1 * p.n2);
      for (std::size_t j = 0; j < p.cols.size(); ++j) p.dqc(static_cast<Index>(j)) = dq_(p.cols[j]);
      pred.noalias() = p.Jc * p.dqc;
      p.predicted += p.T;
      p.predicted_valid = solved;
      for (Index j = 0; j < p.n2; ++j) {
        for (Index i = 0; i < p.n1; ++i) {
          const Scalar lin = p.predicted(i, j);
          if (p.kind == PairKind::Tracking) {
            track = std::max(track, std::abs(p.T(i, j) - p.target(i, j)));
            pred_track = std::max(pred_track, std::abs(lin - p.target(i, j)));
          }
          if (p.bounded) {
            excess = std::max(excess, std::abs(lin) - std::max(s, std::abs(p.T(i, j))));
          }
        }
      }
    }
    report_.tracking_error = track;
    report_.predicted_tracking_error = pred_track;
    report_.penetration_excess = excess == -inf ? Scalar(0) : excess;
    Scalar kres = 0;
    for (const Kinematic& k : kin_) {
      if (k.mode == KinematicMode::Hard) {
        for (Index i = 0; i < k.m; ++i)
          kres = std::max(kres, std::abs(k.K.row(i).dot(dq_) - k.r(i)));
      }
    }
    report_.kinematic_residual = kres;
    Scalar wtrack = 0, wpred = 0, wexcess = -inf;
    for (const WritheTask& t : writhe_tasks_) {
      if (t.weight == Scalar(0)) continue;
      Scalar lin = t.value;
      for (const auto& term : t.terms) {
        lin += term.second * pairs_[static_cast<std::size_t>(term.first)].wrow.dot(dq_);
      }
      wtrack = std::max(wtrack, std::abs(t.value - t.target));
      wpred = std::max(wpred, std::abs(lin - t.target));
    }
    for (const WritheBound& wb : bounds_) {
      const Pair& pr = pairs_[static_cast<std::size_t>(wb.pair)];
      if (pr.skipped) continue;
      const Scalar lin = pr.w + pr.wrow.dot(dq_);
      wexcess = std::max(wexcess, std::abs(lin) - std::max(wb.limit, std::abs(pr.w)));
    }
    report_.writhe_tracking_error = wtrack;
    report_.predicted_writhe_tracking_error = wpred;
    report_.writhe_bound_excess = wexcess == -inf ? Scalar(0) : wexcess;
    if (solved) {
      for (const QpActiveConstraint& a : r.active_set) {
        if (a.kind == QpConstraintKind::Inequality) ++report_.active_penetration;
        if (a.kind == QpConstraintKind::Bound) ++report_.active_bounds;
      }
    }
    have_prediction_ = solved;
  }

  Index nq_ = 0;
  Solver solver_;
  StepSettings<Scalar> settings_;
  std::vector<Chain> chains_;
  std::vector<Pair> pairs_;
  std::vector<Kinematic> kin_;
  std::vector<Task> tasks_;
  Vector lo_, hi_;

  bool shaped_ = false, warm_ok_ = false, have_prediction_ = false, has_hard_rows_ = false;
  Index tracking_rows_ = 0, penetration_rows_ = 0, hard_rows_ = 0, soft_rows_ = 0, bound_rows_ = 0;
  bool solved_once_ = false;
  bool c_filled_[2] = {false, false};
  std::vector<WritheTask> writhe_tasks_;
  std::vector<WritheBound> bounds_;
  WritheWorkspace<Scalar> wws_;
  WritheGradients<Scalar> grad_;
  QpProblem<Scalar> problem_, fallback_;
  QpResult<Scalar> result_, fallback_result_;
  Vector e_, dq_;
  StepReport<Scalar> report_;
};

}  // namespace topocoords
