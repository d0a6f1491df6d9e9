// topocoords/step_settings.hpp — the value types of the topology-space step (step.hpp): how a
// step ended (StepStatus), the kind of kinematic rows, the settings of eq. (9) and the report of
// one frame. docs/step.md describes every field.
#pragma once

#include <Eigen/Core>

#include <limits>

#include "topocoords/qp.hpp"

namespace topocoords {

/// How a step ended. dq is always finite and satisfies the bounds of the problem it solved.
///   Solved             the QP of eq. (9) was solved; dq is optimal.
///   KinematicsRelaxed  the QP with the hard kinematic rows was not solved (report().qp_status_hard
///                      says why; Infeasible for an over-constrained frame): dq is optimal for
///                      the QP with those rows as soft rows (every bound and penetration row
///                      holds).
///   StartsInContact    a guarded pair of chains was in contact (capsules overlapping: distance
///                      below r_a + r_b) at the start of the frame: dq is the step that pushes
///                      them apart as far as the other rows allow, or, where even that is
///                      infeasible, one that does not bring them closer (report().contacts_at_start).
///   NoSafeStep         no scaled-down dq passed the certification (docs/step.md): dq = 0.
///   QpFailed           the solver failed on both problems (qp_status says how): dq = 0.
///   InvalidInput       bad chains, radii, Jacobians, targets, kinematic or inequality rows, or
///                      q: dq = 0, nothing solved.
enum class StepStatus { Solved, KinematicsRelaxed, StartsInContact, NoSafeStep, QpFailed, InvalidInput };

inline const char* to_string(StepStatus status) noexcept {
  switch (status) {
    case StepStatus::Solved:
      return "Solved";
    case StepStatus::KinematicsRelaxed:
      return "KinematicsRelaxed";
    case StepStatus::StartsInContact:
      return "StartsInContact";
    case StepStatus::NoSafeStep:
      return "NoSafeStep";
    case StepStatus::QpFailed:
      return "QpFailed";
    case StepStatus::InvalidInput:
      return "InvalidInput";
  }
  return "unknown";
}

/// Hard: K dq = r as equality rows. Soft: weight ||K dq - r||^2 in the objective.
enum class KinematicMode { Hard, Soft };

/// The distance guard (docs/step.md, "The distance guard"): rows grad d . J dq >= -damping
/// (d - d_safe) for the segment pairs of every guarded pair of chains whose gap d - (r_a + r_b)
/// is below `activation`; d_safe = r_a + r_b + margin. Lengths in the chains' units; the
/// defaults suit characters in metres (the library's humanoid and octopus models).
template <class Scalar>
struct GuardSettings {
  /// Guard every pair of chains that a task names (pair tracking, guard pairs, writhe tracking,
  /// bundles, writhe bounds). false opts out for all; set_distance_guard opts out per pair.
  bool enabled = true;
  Scalar activation = Scalar(0.1);  ///< gap below which a segment pair gets a row
  Scalar margin = Scalar(0.01);     ///< d_safe - (r_a + r_b)
  Scalar damping = Scalar(0.5);     ///< xi in (0, 1]: the share of the gap to d_safe a step may close
  /// rho in [0, 1]: inside the margin (d < d_safe) a row asks grad d . J dq >= rho (d_safe - d),
  /// a step back out by that share of the deficit; 0 (the default) is "not closer". For partners
  /// that move on their own (a captured character, a ring the caller moves): each frame they
  /// move in, "not closer" keeps the smaller gap, and the margin erodes frame by frame
  /// (docs/step.md, "Partners that move on their own"). Where the rows cannot all hold, the
  /// relaxed problem drops the recovery (lower bound 0: dq = 0 stays feasible there).
  Scalar recover = Scalar(0);
  /// QP solves repeated when the step would bring a segment pair without a row within d_safe
  /// (to first order: its distance minus its endpoints' displacements |J dq|).
  int max_resolves = 3;
};

/// Certification of each step on the real motion (docs/step.md, "Certified frames"): the points
/// at q + dq (the caller's forward kinematics through solve(q, points_at), or the linear
/// prediction P + J dq) are checked against every hard bound — the swept distance of guarded
/// pairs, the writhe bounds and the penetration bound on actual writhe values — and dq is
/// re-solved with the violated rows tightened, then halved, until it passes (dq = 0 always does).
template <class Scalar>
struct CertifySettings {
  bool enabled = true;
  /// The swept motion of every guarded segment pair must keep distance >= r_a + r_b +
  /// clearance * margin (or, where it was closer at the start, not get closer).
  Scalar clearance = Scalar(0.5);
  int max_resolves = 2;    ///< re-solves with tightened rows before halving
  int max_backtracks = 12; ///< halvings of dq before giving up (dq = 0, NoSafeStep)
};

template <class Scalar>
struct StepSettings {
  /// s of eq. (9): the bound on |T_ij + (J_T dq)_ij| of every bounded pair (|T_ij| < 1/2 always).
  Scalar penetration_bound = Scalar(0.2);
  /// Trust region |dq_k| <= max_step (radians, or metres for linear coordinates); +inf: none.
  Scalar max_step = Scalar(0.1);
  /// Drop penetration rows that the trust region proves inactive (docs/step.md, "Dropped rows").
  bool drop_inactive_rows = true;
  /// Weight of the hard kinematic rows when an over-constrained frame makes them soft.
  Scalar fallback_kinematic_weight = Scalar(1e4);
  /// Far-pair rule (section 3.3, tangle avoidance): a guard pair, or a pair used only by writhe
  /// bounds, is skipped for the frame when the bounding boxes of its chains (chain_box_distance,
  /// D) are farther apart than far_distance: its writhe matrix is not computed and its rows are
  /// left out, which is exact while the pair stays far (|T_ij| <= l_i l_j / (4 pi D^2),
  /// gli_far_bound). A skipped pair that the step would bring within far_distance (to first
  /// order) is put back and the QP solved again (report().far_resolves, at most twice). Choose
  /// a few segment lengths; +inf (the default) never skips. docs/step.md, "The far-pair rule".
  Scalar far_distance = std::numeric_limits<Scalar>::infinity();
  /// The penetration bound and the writhe bounds are imposed on the linear prediction at
  /// s - penetration_bound_margin and limit - writhe_bound_margin, so that the second-order
  /// error keeps the actual values <= s and <= limit (certified: CertifySettings).
  Scalar penetration_bound_margin = Scalar(0.002);
  Scalar writhe_bound_margin = Scalar(0.002);
  /// Warm-start the QP from the previous frame's active set.
  bool warm_start = true;
  GuardSettings<Scalar> guard;
  CertifySettings<Scalar> certify;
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
  /// Largest violation of the hard inequality rows by the linear K dq (<= the QP's tolerance
  /// when Solved), and the number of inequality rows at a bound at the solution.
  Scalar inequality_residual = Scalar(0);
  Eigen::Index active_inequality = 0;
  /// The distance guard: rows in the QP, rows at their bound, QP solves repeated to add rows,
  /// segment pairs in contact at the start, and the smallest gap d - (r_a + r_b) over the
  /// guarded pairs at the start (+inf when nothing is guarded or everything is far).
  Eigen::Index guard_rows = 0;
  Eigen::Index active_guard = 0;
  int guard_resolves = 0;
  Eigen::Index contacts_at_start = 0;
  Scalar min_gap = std::numeric_limits<Scalar>::infinity();
  /// Certification: whether the returned dq passed it (false when it is off), the re-solves with
  /// tightened rows, the halvings, the scale finally applied to the QP's dq, and the largest
  /// excess of the actual |w| over its bound at the returned dq (<= 0 when certified).
  bool certified = false;
  int certify_resolves = 0;
  int backtracks = 0;
  Scalar step_scale = Scalar(1);
  Scalar writhe_bound_actual_excess = Scalar(0);
  /// Checks that failed over all certification rounds of the frame: segment pairs whose swept
  /// distance fell short, entries of bounded pairs above their penetration bound, writhe bounds
  /// exceeded (actual values).
  int certify_failed_swept = 0, certify_failed_penetration = 0, certify_failed_writhe_bound = 0;
  Eigen::Index penetration_rows = 0;    ///< penetration rows in the QP (finite bounds)
  Eigen::Index dropped_rows = 0;        ///< penetration rows proven inactive and dropped
  /// Pairs whose compact d vec(T)/dq the step formed by the chain rule this frame; the others
  /// (evaluated pairs without tracking rows whose every penetration row a bound on its reach
  /// drops, and pairs that only a writhe task or bound uses) did not need it.
  Eigen::Index jacobians_formed = 0;
  Eigen::Index active_penetration = 0;  ///< penetration rows at a bound at the solution
  Eigen::Index active_bounds = 0;       ///< joint limits / trust-region bounds at the solution
  double time_writhe = 0;               ///< writhe matrices, their gradients (the chain rule of
                                        ///< dT/dq counts in time_assemble)
  double time_assemble = 0;             ///< the QP's matrices
  double time_qp = 0;                   ///< the solver
  double time_total = 0;
};

}  // namespace topocoords
