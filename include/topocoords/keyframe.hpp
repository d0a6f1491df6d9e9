// topocoords/keyframe.hpp — keyframe authoring (section 4.1 of Ho & Komura 2009, the paper's
// "scrollbars"): from a rest pose and target topology coordinates for some of the step's tasks,
// steps of eq. (9) until every target is within its bar; the keyframe pose and what it reached.
//
//   make_keyframe(step, targets, q_rest, load[, options[, on_frame[, points_at]]])
//
// A target names a task of the caller's TopologyStep: a pair tracking task (add_pair_tracking:
// the full (w, d, c) of eq. (2), (3) and section 2.2, each frame's target the desired matrix of
// eq. (4)) or a writhe task (add_writhe_tracking, add_self_writhe_tracking, a bundle's mean:
// w only, eq. (10), (11)). The targets move from the rest pose's coordinates to the requested
// ones over ramp_frames frames (interpolate_coordinates), then stay until the pose settles
// well inside every bar, stalls or runs out of frames; the closest pose is returned, with what
// it reached. Every frame is a step of the caller's step, with its guard, bounds and kinematic
// rows: authoring never passes chains through each other to reach a target, and a target it
// cannot reach is reported, not forced.
// docs/step.md ("Keyframe authoring") has the loop, the statuses and the bars.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <type_traits>
#include <vector>

#include "topocoords/coordinates.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/interpolate.hpp"
#include "topocoords/step.hpp"

namespace topocoords {

/// What a keyframe target constrains: a pair tracking task's (w, d, c), or a writhe task's w.
enum class KeyframeTargetKind { Pair, Writhe };

/// One target of make_keyframe: task `task` of the step to `coordinates`, within the bars
///   |w - w*| <= writhe_tolerance, |density_difference(d, d*)| <= density_tolerance (radians),
///   |c - c*|_inf <= center_tolerance (segment units, eq. (3)),
/// the last two for Pair targets only. A bar of +inf drops that condition (e.g. the density of
/// a target with w* = 0, which has no axis).
template <class Scalar>
struct KeyframeTarget {
  int task = -1;
  KeyframeTargetKind kind = KeyframeTargetKind::Pair;
  TopologyCoordinates<Scalar> coordinates{Scalar(0), Scalar(0), Eigen::Matrix<Scalar, 2, 1>::Zero()};
  Scalar writhe_tolerance = Scalar(0.05);
  Scalar density_tolerance = Scalar(0.2);
  Scalar center_tolerance = Scalar(1);

  /// A pair tracking task to (w, d, c).
  static KeyframeTarget pair(int task, const TopologyCoordinates<Scalar>& target) {
    KeyframeTarget t;
    t.task = task;
    t.coordinates = target;
    return t;
  }
  /// A writhe task (total, self or bundle mean) to w.
  static KeyframeTarget writhe(int task, Scalar target) {
    KeyframeTarget t;
    t.task = task;
    t.kind = KeyframeTargetKind::Writhe;
    t.coordinates.writhe = target;
    return t;
  }
};

/// The frames of make_keyframe.
template <class Scalar>
struct KeyframeAuthoringOptions {
  int ramp_frames = 50;   ///< frames over which the targets move from the rest pose's coordinates (>= 1)
  int max_frames = 400;   ///< steps at most (>= 1)
  /// After the ramp: Unreachable when the largest error (in bars) has not fallen by the fraction
  /// stall_improvement for stall_frames frames (>= 1; stall_improvement in [0, 1)).
  int stall_frames = 50;
  Scalar stall_improvement = Scalar(0.01);
  /// After the ramp, a pose within the bars ends authoring once its largest error is within
  /// settle_bars of them (in (0, 1]; 1: the first pose within the bars); until then the steps
  /// go on and the closest pose is kept, so a target is not left at the edge of its bar.
  Scalar settle_bars = Scalar(0.25);
};

enum class KeyframeStatus {
  Reached,      ///< every target within its bars at q
  Unreachable,  ///< stalled or out of frames: q is the closest pose found, worst_target the farthest target
  InvalidInput  ///< bad sizes, options or targets, or a step that returned InvalidInput: q = q_rest
};

inline const char* to_string(KeyframeStatus status) noexcept {
  switch (status) {
    case KeyframeStatus::Reached: return "Reached";
    case KeyframeStatus::Unreachable: return "Unreachable";
    case KeyframeStatus::InvalidInput: return "InvalidInput";
  }
  return "unknown";
}

/// What make_keyframe made.
template <class Scalar>
struct KeyframeResult {
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> q;  ///< the keyframe pose (nq): Reached, or the closest pose
  KeyframeStatus status = KeyframeStatus::InvalidInput;
  int frames = 0;        ///< steps applied to reach q's frame (0: q_rest already met every target)
  int steps = 0;         ///< steps solved in all (including the evaluation of q_rest)
  int failed_steps = 0;  ///< steps whose status was not Solved (relaxed, no safe step, QP failed)
  /// Per target, at q: the coordinates (Writhe targets: writhe only, density and centre 0) and
  /// the errors |w - w*|, |density_difference(d, d*)|, |c - c*|_inf (0 for a Writhe target).
  std::vector<TopologyCoordinates<Scalar>> reached;
  std::vector<Scalar> writhe_error, density_error, center_error;
  /// The largest error in bars (error / tolerance over targets and conditions; <= 1: Reached)
  /// and the target that has it.
  Scalar max_error = std::numeric_limits<Scalar>::infinity();
  int worst_target = -1;
};

namespace detail {
namespace keyframe {

template <class Scalar>
Scalar in_bars(Scalar error, Scalar tolerance) {
  return tolerance == std::numeric_limits<Scalar>::infinity() ? Scalar(0) : error / tolerance;
}

template <class Scalar>
bool valid_bar(Scalar tolerance) {
  return tolerance > Scalar(0);  // +inf allowed; NaN, 0 and negative are not
}

/// The targets' coordinates and errors at the q of the step's last solve (the step's writhe
/// values are those of the frame's points, before dq).
template <class Scalar, class Solver>
void measure(const TopologyStep<Scalar, Solver>& step, const std::vector<KeyframeTarget<Scalar>>& targets,
             KeyframeResult<Scalar>& out) {
  out.max_error = Scalar(0);
  out.worst_target = 0;
  for (std::size_t k = 0; k < targets.size(); ++k) {
    const KeyframeTarget<Scalar>& t = targets[k];
    TopologyCoordinates<Scalar>& c = out.reached[k];
    Scalar worst = Scalar(0);
    if (t.kind == KeyframeTargetKind::Pair) {
      c = topology_coordinates(step.writhe(t.task));
      out.writhe_error[k] = std::abs(c.writhe - t.coordinates.writhe);
      out.density_error[k] = std::abs(density_difference(c.density, t.coordinates.density));
      out.center_error[k] = (c.center - t.coordinates.center).cwiseAbs().maxCoeff();
      worst = std::max({in_bars(out.writhe_error[k], t.writhe_tolerance),
                        in_bars(out.density_error[k], t.density_tolerance),
                        in_bars(out.center_error[k], t.center_tolerance)});
    } else {
      c = TopologyCoordinates<Scalar>{step.writhe_value(t.task), Scalar(0),
                                      Eigen::Matrix<Scalar, 2, 1>::Zero()};
      out.writhe_error[k] = std::abs(c.writhe - t.coordinates.writhe);
      out.density_error[k] = Scalar(0);
      out.center_error[k] = Scalar(0);
      worst = in_bars(out.writhe_error[k], t.writhe_tolerance);
    }
    if (!(worst <= out.max_error)) {  // NaN counts as the worst
      out.max_error = worst;
      out.worst_target = static_cast<int>(k);
    }
  }
}

/// This frame's targets: the rest pose's coordinates moved by t towards the requested ones.
template <class Scalar, class Solver>
void set_targets(TopologyStep<Scalar, Solver>& step, const std::vector<KeyframeTarget<Scalar>>& targets,
                 const std::vector<TopologyCoordinates<Scalar>>& rest, Scalar t) {
  for (std::size_t k = 0; k < targets.size(); ++k) {
    const KeyframeTarget<Scalar>& target = targets[k];
    if (target.kind == KeyframeTargetKind::Pair) {
      step.set_target(target.task, interpolate_coordinates(rest[k], target.coordinates, t));
    } else {
      step.set_writhe_target(target.task,
                             (Scalar(1) - t) * rest[k].writhe + t * target.coordinates.writhe);
    }
  }
}

template <class Scalar, class Solver, class Load, class OnFrame, class PointsAt>
KeyframeResult<Scalar> make(TopologyStep<Scalar, Solver>& step,
                            const std::vector<KeyframeTarget<Scalar>>& targets,
                            const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& q_rest, Load& load,
                            const KeyframeAuthoringOptions<Scalar>& options, OnFrame& on_frame,
                            PointsAt* points_at) {
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  KeyframeResult<Scalar> res;
  res.q = q_rest;
  bool ok = !targets.empty() && q_rest.size() == step.num_coordinates() && options.ramp_frames >= 1 &&
            options.max_frames >= 1 && options.stall_frames >= 1 &&
            options.stall_improvement >= Scalar(0) && options.stall_improvement < Scalar(1) &&
            options.settle_bars > Scalar(0) && options.settle_bars <= Scalar(1);
  for (const KeyframeTarget<Scalar>& t : targets) {
    ok = ok && t.task >= 0 && std::isfinite(t.coordinates.writhe) && valid_bar(t.writhe_tolerance);
    if (t.kind == KeyframeTargetKind::Pair) {
      ok = ok && std::isfinite(t.coordinates.density) && t.coordinates.center.allFinite() &&
           valid_bar(t.density_tolerance) && valid_bar(t.center_tolerance);
    }
  }
  TOPOCOORDS_ENSURE(ok, "make_keyframe: >= 1 target, each a task index with finite coordinates "
                        "and bars > 0 (+inf allowed); q_rest of nq entries; ramp_frames, "
                        "max_frames, stall_frames >= 1, stall_improvement in [0, 1), "
                        "settle_bars in (0, 1]");
  if (!ok) return res;
  const std::size_t n = targets.size();
  res.reached.resize(n);
  res.writhe_error.resize(n);
  res.density_error.resize(n);
  res.center_error.resize(n);

  auto solve = [&](const Vector& q) -> const Vector& {
    ++res.steps;
    if constexpr (std::is_same<PointsAt, std::nullptr_t>::value) {
      static_cast<void>(points_at);
      return step.solve(q);
    } else {
      return step.solve(q, *points_at);
    }
  };
  std::vector<TopologyCoordinates<Scalar>> requested(n), rest(n);
  for (std::size_t k = 0; k < n; ++k) requested[k] = targets[k].coordinates;
  KeyframeResult<Scalar> best;  // the closest pose so far
  Scalar mark = std::numeric_limits<Scalar>::infinity();  // the error the stall rule compares with
  int mark_frame = 0, failed = 0;
  Vector q = q_rest;
  for (int f = 0;; ++f) {  // q is the pose after f steps
    // The step at q with the targets of step f + 1 (t = (f + 1) / ramp_frames). At f = 0 the
    // rest pose's coordinates are not known yet: a first solve with the requested targets
    // measures them (its dq is not used), then the ramp's first targets are solved for.
    const Scalar t = std::min(Scalar(1), static_cast<Scalar>(f + 1) / static_cast<Scalar>(options.ramp_frames));
    load(q);
    set_targets(step, targets, f == 0 ? requested : rest, f == 0 ? Scalar(1) : t);
    const Vector* dq = &solve(q);
    if (step.report().status == StepStatus::InvalidInput) return res;  // q = q_rest
    KeyframeResult<Scalar> now = res;
    measure(step, targets, now);
    now.q = q;
    now.frames = f;
    if (f == 0) {
      rest = now.reached;
      best = now;
    } else if (now.max_error < best.max_error) {
      best = now;
    }
    best.steps = res.steps;
    best.failed_steps = failed;
    // the rest pose within the bars is the keyframe; after the ramp, a pose within settle_bars
    if ((f == 0 && now.max_error <= Scalar(1)) ||
        (f >= options.ramp_frames && now.max_error <= options.settle_bars)) {
      best.status = KeyframeStatus::Reached;
      return best;
    }
    if (f > options.ramp_frames) {  // after the ramp: is the largest error still falling?
      if (now.max_error < mark * (Scalar(1) - options.stall_improvement)) {
        mark = now.max_error;
        mark_frame = f;
      } else if (f - mark_frame >= options.stall_frames) {
        break;
      }
    }
    if (f == options.max_frames) break;
    if (f == 0) {
      set_targets(step, targets, rest, t);
      dq = &solve(q);
      if (step.report().status == StepStatus::InvalidInput) return res;
    }
    if (step.report().status != StepStatus::Solved) ++failed;
    q += *dq;
    on_frame(f + 1, static_cast<const Vector&>(q));
  }
  best.steps = res.steps;
  best.failed_steps = failed;
  best.status = best.max_error <= Scalar(1) ? KeyframeStatus::Reached : KeyframeStatus::Unreachable;
  return best;
}

}  // namespace keyframe
}  // namespace detail

/// Authoring a keyframe: from q_rest (nq), steps of `step` until every target is within its
/// bars. load(q) must set the step's chains (and any kinematic or inequality rows) for
/// configuration q, as for track_keyframes; the targets are set by make_keyframe (pair targets
/// as set_target(task, coordinates), writhe targets as set_writhe_target). Frame f applies the
/// step solved with the targets at t = min(1, f / ramp_frames) between the rest pose's
/// coordinates and the requested ones; the errors of a pose are measured on the step's own
/// writhe values at that pose. Authoring ends at q_rest if it is within every bar, else after
/// the ramp at the first pose within settle_bars of every bar, or at a stall or max_frames; it
/// returns the pose with the smallest largest error seen, Reached if that is within every bar,
/// else Unreachable. The step keeps the last frame's targets. on_frame(f, q) is called after
/// each applied step (f 1-based).
/// Bad sizes, options or targets fail TOPOCOORDS_ENSURE and return InvalidInput without a
/// call of load or the step; a step that returns InvalidInput (a wrong task, NaN in q_rest or
/// in what load sets) returns InvalidInput with q = q_rest.
template <class Scalar, class Solver, class Load>
KeyframeResult<Scalar> make_keyframe(
    TopologyStep<Scalar, Solver>& step, const std::vector<KeyframeTarget<Scalar>>& targets,
    const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& q_rest, Load&& load,
    const KeyframeAuthoringOptions<Scalar>& options = KeyframeAuthoringOptions<Scalar>()) {
  auto no_op = [](int, const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>&) {};
  return detail::keyframe::make(step, targets, q_rest, load, options, no_op,
                                static_cast<std::nullptr_t*>(nullptr));
}

/// make_keyframe with a per-frame callback and, optionally, the caller's forward kinematics:
/// every step is step.solve(q, points_at), certified on the real motion (nullptr: solve(q)).
template <class Scalar, class Solver, class Load, class OnFrame, class PointsAt = std::nullptr_t>
KeyframeResult<Scalar> make_keyframe(TopologyStep<Scalar, Solver>& step,
                                     const std::vector<KeyframeTarget<Scalar>>& targets,
                                     const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& q_rest,
                                     Load&& load, const KeyframeAuthoringOptions<Scalar>& options,
                                     OnFrame&& on_frame, PointsAt&& points_at = nullptr) {
  return detail::keyframe::make(step, targets, q_rest, load, options, on_frame,
                                detail::callback_pointer(points_at));
}

}  // namespace topocoords
