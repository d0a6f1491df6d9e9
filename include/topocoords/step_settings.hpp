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

}  // namespace topocoords
