// topocoords/interpolate.hpp — keyframes to motions in topology space (section 4 of Ho & Komura
// 2009): intermediate targets linear in topology coordinates, tracked by steps of eq. (9).
//
//   interpolate_coordinates(a, b, t)  (w, d, c) at t in [0, 1]: writhe and centre linear, the
//                                     density along the shorter way round (densities are axis
//                                     angles, defined modulo pi: density_difference).
//   interpolate_joints(q0, q1, t)     the joint-space linear interpolation, for comparison.
//   track_keyframe_segment(...)       one keyframe-to-keyframe segment: `frames` steps whose
//                                     pair targets are the interpolated coordinates, with a
//                                     soft pull towards the final keyframe's joint vector that
//                                     grows over the segment; the last frame reaches that pose.
//   track_keyframes(...)              a whole keyframe sequence: track_keyframe_segment for
//                                     each consecutive pair, with optional settling steps at the
//                                     end of each segment (so the final snap jumps no gap),
//                                     optional keyframe writhe matrices (targets that are the
//                                     keyframes' own T at both ends of a segment), a per-frame
//                                     callback; one SegmentResult per segment. With a last
//                                     argument points_at (the caller's forward kinematics) every
//                                     step is solve(q, points_at): certified on the real motion.
//
// The keyframes' coordinates come from the caller's kinematics: topology_coordinates(T) of the
// writhe matrix of each controlled pair at the keyframe's q (the step's writhe(task) after a
// load gives T).
//
// Configurations on a manifold (quaternion / ball joints): the overloads with a last argument
// `space` (configuration_space.hpp) keep the ambient q (nx) and step on the tangent (nq, the
// step's size): q ⊕ dq after a step, r = q_end ⊖ q for the pose pull, |q_end ⊖ q|_inf for
// settling. Default: VectorSpace (q + dq, q_end - q), bit for bit the flat helpers.
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <cstddef>
#include <type_traits>
#include <vector>

#include "topocoords/configuration_space.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/desired.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/step.hpp"

namespace topocoords {

/// (1 - t) a + t b for writhe and centre; the density moves from a by t * density_difference(b, a)
/// and is wrapped into (-pi/2, pi/2]. t outside [0, 1] extrapolates.
template <class Scalar>
TopologyCoordinates<Scalar> interpolate_coordinates(const TopologyCoordinates<Scalar>& a,
                                                    const TopologyCoordinates<Scalar>& b,
                                                    Scalar t) {
  TopologyCoordinates<Scalar> c;
  c.writhe = a.writhe + t * (b.writhe - a.writhe);
  c.center = a.center + t * (b.center - a.center);
  const Scalar d = a.density + t * density_difference(b.density, a.density);
  c.density = density_difference(d, Scalar(0));  // wrap into (-pi/2, pi/2]
  return c;
}

/// (1 - t) q0 + t q1: the joint-space interpolation the paper compares against.
template <class D0, class D1>
Eigen::Matrix<typename D0::Scalar, Eigen::Dynamic, 1> interpolate_joints(
    const Eigen::MatrixBase<D0>& q0, const Eigen::MatrixBase<D1>& q1, typename D0::Scalar t) {
  using S = typename D0::Scalar;
  const bool ok = q0.size() == q1.size();
  TOPOCOORDS_ENSURE(ok, "interpolate_joints: q0 and q1 must have the same size");
  if (!ok) return Eigen::Matrix<S, Eigen::Dynamic, 1>();
  return ((S(1) - t) * q0 + t * q1).eval();
}

/// retract(q0, t difference(q1, q0)): the joint-space interpolation on a configuration space
/// (configuration_space.hpp; q0, q1 ambient, nx each; for unit quaternions each joint's slerp).
/// Sizes the space does not accept fail TOPOCOORDS_ENSURE and return an empty vector.
template <class Scalar, class Space>
Eigen::Matrix<Scalar, Eigen::Dynamic, 1> interpolate_joints(
    const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& q0,
    const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& q1, Scalar t, const Space& space) {
  static_assert(is_configuration_space_v<Space, Scalar>,
                "Space does not model the configuration space concept (configuration_space.hpp)");
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  const Eigen::Index nq = space.tangent_size(q0);
  bool ok = q0.size() == q1.size() && nq >= 0 && space.tangent_size(q1) == nq;
  TOPOCOORDS_ENSURE(ok, "interpolate_joints: q0 and q1 must be configurations of equal shape");
  if (!ok) return Vector();
  const Vector v = space.difference(q1, q0);
  ok = v.size() == nq;
  TOPOCOORDS_ENSURE(ok, "interpolate_joints: difference must return tangent_size(q) entries");
  if (!ok) return Vector();
  Vector q = space.retract(q0, (t * v).eval());
  ok = q.size() == q0.size();
  TOPOCOORDS_ENSURE(ok, "interpolate_joints: retract must return q.size() entries");
  if (!ok) return Vector();
  return q;
}

/// What track_keyframe_segment (or one segment of track_keyframes) did.
template <class Scalar>
struct SegmentResult {
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> q;  ///< the final configuration (= q_end on success; nx)
  int frames = 0;                              ///< steps taken (interpolation + settling)
  int failed_steps = 0;                        ///< steps whose status was not Solved
  Scalar max_pose_gap = Scalar(0);             ///< |q_end ⊖ q|_inf before the final snap
  bool ok = false;                             ///< every step ran (no InvalidInput)
  int settle_frames = 0;                       ///< of `frames`, the settling steps at t = 1
};

/// Options of track_keyframes (and, with keyframe_matrices unused, of track_keyframe_segment).
template <class Scalar>
struct KeyframeTrackingOptions {
  int frames = 50;                    ///< interpolation steps per segment (>= 1)
  int pose_task = -1;                 ///< soft kinematic task of nq rows pulling to the keyframe, or -1
  Scalar pose_weight = Scalar(100);   ///< its weight at t = 1 (pose_weight t^2 along the segment)
  /// Extra steps at t = 1 (targets and pose pull of the keyframe) after each segment's `frames`,
  /// taken while |q_end ⊖ q|_inf > settle_tolerance: the steps, which respect every bound, close
  /// the gap that the final snap would otherwise jump (0: none, as track_keyframe_segment).
  int settle_frames = 0;
  Scalar settle_tolerance = Scalar(1e-3);
  /// Optional: keyframe_matrices[k][j], the writhe matrix of pair task tasks[j] at keyframe k
  /// (n_a x n_b; empty: not used). When given, the target of frame t of segment k is
  ///   desired(c(t)) + (1 - t) (T_k - desired(c_k)) + t (T_{k+1} - desired(c_{k+1})),
  /// desired = desired_writhe_matrix (eq. (4)), c(t) = interpolate_coordinates: the
  /// coordinates' interpolation plus the keyframes' own residuals, so that the target is the
  /// keyframe's actual T at both ends and q_end is a fixed point of the settling steps (the
  /// plain eq. (4) target of c_{k+1} generally differs from T(q_end), and the pose pull and the
  /// tracking then settle at a compromise). Allocates per frame (desired_writhe_matrix).
  std::vector<std::vector<Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>>> keyframe_matrices;
};

namespace detail {

/// The two ends of one keyframe-to-keyframe segment: coordinates of every tracked pair, joint
/// vectors, and optionally the keyframes' own writhe matrices (null: not used).
template <class Scalar>
struct SegmentEnds {
  const std::vector<TopologyCoordinates<Scalar>>& from;
  const std::vector<TopologyCoordinates<Scalar>>& to;
  const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& q_start;
  const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& q_end;
  const std::vector<Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>>* from_T = nullptr;
  const std::vector<Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>>* to_T = nullptr;
};

/// The points_at callback as the pointer track_segment takes (nullptr: none).
template <class F>
F* callback_pointer(F& f) {
  return &f;
}
inline std::nullptr_t* callback_pointer(std::nullptr_t&) { return nullptr; }

/// |v|_inf, 0 for an empty v.
template <class Derived>
typename Derived::Scalar max_abs(const Eigen::MatrixBase<Derived>& v) {
  using S = typename Derived::Scalar;
  return v.size() == 0 ? S(0) : v.cwiseAbs().maxCoeff();
}

/// The segment loop shared by track_keyframe_segment and track_keyframes: options.frames steps
/// at t = f / frames, then up to options.settle_frames steps at t = 1 until |q_end ⊖ q|_inf <=
/// options.settle_tolerance; on_step(frame, q) after each step (frame 1-based, q after the step).
/// points_at: null (solve(q): certified on the linear prediction) or the caller's forward
/// kinematics for solve(q, points_at) (certified on the real motion). On VectorSpace the step is
/// solved at q (its joint limits apply to q); on any other space at the chart origin (nq zeros:
/// the step sees the tangent only, its joint limits bound dq) and points_at gets q ⊕ dq_trial.
template <class Scalar, class Solver, class Load, class OnStep, class Space,
          class PointsAt = std::nullptr_t>
SegmentResult<Scalar> track_segment(TopologyStep<Scalar, Solver>& step,
                                    const std::vector<int>& tasks, const SegmentEnds<Scalar>& ends,
                                    const KeyframeTrackingOptions<Scalar>& options, Load& load,
                                    OnStep& on_step, const Space& space,
                                    PointsAt* points_at = nullptr) {
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Index = Eigen::Index;
  constexpr bool flat = std::is_same<Space, VectorSpace>::value;
  const auto& from = ends.from;
  const auto& to = ends.to;
  const auto& q_end = ends.q_end;
  const int frames = options.frames;
  SegmentResult<Scalar> res;
  res.q = ends.q_start;
  const Index nq = step.num_coordinates();
  bool ok = tasks.size() == from.size() && tasks.size() == to.size() &&
            ends.q_start.size() == q_end.size() && space.tangent_size(ends.q_start) == nq &&
            space.tangent_size(q_end) == nq && frames >= 1 && options.settle_frames >= 0;
  if constexpr (!flat) {
    // The space's own outputs, checked once before anything changes.
    ok = ok && space.difference(q_end, ends.q_start).size() == nq &&
         space.retract(ends.q_start, Vector::Zero(nq)).size() == q_end.size();
  }
  TOPOCOORDS_ENSURE(ok, "track_keyframe_segment: sizes of tasks, from, to must agree; q_start "
                        "and q_end of one shape with tangent_size(q) == nq, difference nq and "
                        "retract q.size() entries");
  if (!ok) return res;
  const Matrix I = Matrix::Identity(nq, nq);
  // The keyframes' residuals against eq. (4)'s matrices of their own coordinates.
  const bool use_matrices = ends.from_T != nullptr && ends.to_T != nullptr;
  std::vector<Matrix> residual_from, residual_to;
  if (use_matrices) {
    for (std::size_t k = 0; k < tasks.size(); ++k) {
      const Index n1 = (*ends.from_T)[k].rows(), n2 = (*ends.from_T)[k].cols();
      residual_from.push_back((*ends.from_T)[k] - desired_writhe_matrix<Scalar>(n1, n2, from[k]));
      residual_to.push_back((*ends.to_T)[k] - desired_writhe_matrix<Scalar>(n1, n2, to[k]));
    }
  }
  const Vector chart_origin = flat ? Vector() : Vector::Zero(nq);
  Vector gap;  // q_end ⊖ q off VectorSpace
  res.ok = true;
  for (int f = 1; f <= frames + options.settle_frames; ++f) {
    const bool settling = f > frames;
    if constexpr (flat) {
      if (settling && max_abs(res.q - q_end) <= options.settle_tolerance) break;
    } else {
      if (settling || options.pose_task >= 0) gap = space.difference(q_end, res.q);
      if (settling && max_abs(gap) <= options.settle_tolerance) break;
    }
    const Scalar t = settling ? Scalar(1) : static_cast<Scalar>(f) / static_cast<Scalar>(frames);
    load(res.q);
    for (std::size_t k = 0; k < tasks.size(); ++k) {
      const TopologyCoordinates<Scalar> c = interpolate_coordinates(from[k], to[k], t);
      if (use_matrices) {
        // Eq. (4)'s matrix of the interpolated coordinates, corrected by the keyframes' own
        // residuals: exactly T(q_start) at t = 0 and T(q_end) at t = 1.
        Matrix target = desired_writhe_matrix<Scalar>(residual_from[k].rows(),
                                                      residual_from[k].cols(), c);
        target += (Scalar(1) - t) * residual_from[k] + t * residual_to[k];
        step.set_target(tasks[k], target);
      } else {
        step.set_target(tasks[k], c);
      }
    }
    if (options.pose_task >= 0) {
      step.set_weight(options.pose_task, options.pose_weight * t * t);
      if constexpr (flat) {
        step.set_kinematic_rows(options.pose_task, I, q_end - res.q);
      } else {
        step.set_kinematic_rows(options.pose_task, I, gap);  // a wrong size: InvalidInput
      }
    }
    const Vector* dq = nullptr;
    if constexpr (std::is_same<PointsAt, std::nullptr_t>::value) {
      static_cast<void>(points_at);
      dq = flat ? &step.solve(res.q) : &step.solve(chart_origin);
    } else if constexpr (flat) {
      dq = &step.solve(res.q, *points_at);
    } else {
      const Vector& q_now = res.q;
      auto points_on_space = [&space, &q_now, points_at](const Vector& dq_trial, auto& points) {
        (*points_at)(static_cast<const Vector&>(space.retract(q_now, dq_trial)), points);
      };
      dq = &step.solve(chart_origin, points_on_space);
    }
    ++res.frames;
    if (settling) ++res.settle_frames;
    const StepStatus st = step.report().status;
    if (st == StepStatus::InvalidInput) {
      res.ok = false;
      return res;
    }
    if (st != StepStatus::Solved) ++res.failed_steps;
    if constexpr (flat) {
      res.q += *dq;
    } else {
      Vector next = space.retract(res.q, *dq);
      const bool shaped = next.size() == res.q.size();
      TOPOCOORDS_ENSURE(shaped, "track_keyframe_segment: retract must return q.size() entries");
      if (!shaped) {
        res.ok = false;
        return res;
      }
      res.q = std::move(next);
    }
    on_step(res.frames, res.q);
  }
  if constexpr (flat) {
    res.max_pose_gap = max_abs(res.q - q_end);
  } else {
    res.max_pose_gap = max_abs(space.difference(q_end, res.q));
  }
  res.q = q_end;
  return res;
}
}  // namespace detail

/// One segment from configuration q (at keyframe coordinates `from[k]` for pair task
/// `tasks[k]`) to the keyframe (coordinates `to[k]`, joint vector q_end), in `frames` steps.
/// Frame f (1 .. frames) of the segment: t = f / frames; load(q) must set the step's chains
/// (and kinematic rows) for configuration q; every task k gets the target
/// desired_writhe_matrix of interpolate_coordinates(from[k], to[k], t); `pose_task` (a soft
/// kinematic task of nq rows, or -1 for none) gets K = I, r = q_end - q with weight
/// pose_weight * t^2; the step's dq is applied. After the last step q is set to q_end exactly
/// (the final keyframe's pose is reached; max_pose_gap reports how far the steps were from it:
/// the steps cannot end on a keyframe whose |T_ij| exceeds both s and the |T_ij| of the frame
/// before, since the relaxed penetration bound lets such entries shrink only).
template <class Scalar, class Solver, class Load>
SegmentResult<Scalar> track_keyframe_segment(
    TopologyStep<Scalar, Solver>& step, const std::vector<int>& tasks,
    const std::vector<TopologyCoordinates<Scalar>>& from,
    const std::vector<TopologyCoordinates<Scalar>>& to,
    const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& q_start,
    const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& q_end, int frames, Load&& load,
    int pose_task = -1, Scalar pose_weight = Scalar(100)) {
  return track_keyframe_segment(step, tasks, from, to, q_start, q_end, frames, load, pose_task,
                                pose_weight, VectorSpace());
}

/// track_keyframe_segment on a configuration space (configuration_space.hpp): q_start, q_end
/// and the q that load receives are ambient (nx, space.tangent_size(q) == the step's nq); the
/// pose pull is K = I (nq x nq), r = q_end ⊖ q; each step's dq moves q to q ⊕ dq. Sizes that do
/// not agree fail TOPOCOORDS_ENSURE and return ok = false, q = q_start, no step taken.
template <class Scalar, class Solver, class Load, class Space>
SegmentResult<Scalar> track_keyframe_segment(
    TopologyStep<Scalar, Solver>& step, const std::vector<int>& tasks,
    const std::vector<TopologyCoordinates<Scalar>>& from,
    const std::vector<TopologyCoordinates<Scalar>>& to,
    const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& q_start,
    const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& q_end, int frames, Load&& load, int pose_task,
    Scalar pose_weight, const Space& space) {
  static_assert(is_configuration_space_v<Space, Scalar>,
                "Space does not model the configuration space concept (configuration_space.hpp)");
  auto no_op = [](int, const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>&) {};
  KeyframeTrackingOptions<Scalar> options;
  options.frames = frames;
  options.pose_task = pose_task;
  options.pose_weight = pose_weight;
  options.settle_tolerance = Scalar(0);
  const detail::SegmentEnds<Scalar> ends{from, to, q_start, q_end};
  return detail::track_segment(step, tasks, ends, options, load, no_op, space);
}

/// A keyframe sequence: K >= 2 joint vectors `keyframes` (nq each) and their coordinates,
/// `coordinates[k][j]` the topology coordinates of pair task tasks[j] at keyframes[k] (the
/// caller computes them from its kinematics, e.g. topology_coordinates(writhe_matrix(...))).
/// Segment k (0 .. K-2) runs track_keyframe_segment from keyframe k to keyframe k + 1 with
/// options.frames steps (plus settling steps, see KeyframeTrackingOptions), starting at
/// keyframes[0] and, for every later segment, at keyframes[k] exactly (the previous segment's
/// snap). on_frame(k, f, q) is called after every step: segment k, frame f (1-based within the
/// segment), q after the step (before the snap of the segment's last frame). Returns one
/// SegmentResult per segment run; it stops after a segment whose ok is false (InvalidInput),
/// so fewer than K - 1 results mean the sequence was cut short. Sizes that do not agree fail
/// TOPOCOORDS_ENSURE and return no result.
template <class Scalar, class Solver, class Load, class OnFrame>
std::vector<SegmentResult<Scalar>> track_keyframes(
    TopologyStep<Scalar, Solver>& step, const std::vector<int>& tasks,
    const std::vector<Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>& keyframes,
    const std::vector<std::vector<TopologyCoordinates<Scalar>>>& coordinates, Load&& load,
    const KeyframeTrackingOptions<Scalar>& options, OnFrame&& on_frame) {
  return track_keyframes(step, tasks, keyframes, coordinates, load, options, on_frame, nullptr);
}

/// track_keyframes whose steps are certified on the caller's motion: every step is
/// step.solve(q, points_at) (docs/step.md, "Certified frames"), points_at(q_trial, points) the
/// caller's forward kinematics (the callback of TopologyStep::solve). nullptr: solve(q).
template <class Scalar, class Solver, class Load, class OnFrame, class PointsAt>
std::vector<SegmentResult<Scalar>> track_keyframes(
    TopologyStep<Scalar, Solver>& step, const std::vector<int>& tasks,
    const std::vector<Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>& keyframes,
    const std::vector<std::vector<TopologyCoordinates<Scalar>>>& coordinates, Load&& load,
    const KeyframeTrackingOptions<Scalar>& options, OnFrame&& on_frame, PointsAt&& points_at) {
  return track_keyframes(step, tasks, keyframes, coordinates, load, options, on_frame, points_at,
                         VectorSpace());
}

/// track_keyframes on a configuration space (configuration_space.hpp): the keyframes, the q of
/// load, on_frame and points_at, and SegmentResult::q are ambient (nx entries, with
/// space.tangent_size(q) == the step's nq); the steps' dq is a tangent vector (nq) applied as
/// q ⊕ dq, the pose pull is r = q_end ⊖ q, settling ends at |q_end ⊖ q|_inf <= settle_tolerance
/// and each segment ends at q = q_end exactly. points_at may be nullptr (solve at the linear
/// prediction). Keyframes of different sizes, a tangent_size other than nq, or a space whose
/// difference / retract return other sizes fail TOPOCOORDS_ENSURE and return no result, before
/// any call of load or the step.
template <class Scalar, class Solver, class Load, class OnFrame, class PointsAt, class Space>
std::vector<SegmentResult<Scalar>> track_keyframes(
    TopologyStep<Scalar, Solver>& step, const std::vector<int>& tasks,
    const std::vector<Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>& keyframes,
    const std::vector<std::vector<TopologyCoordinates<Scalar>>>& coordinates, Load&& load,
    const KeyframeTrackingOptions<Scalar>& options, OnFrame&& on_frame, PointsAt&& points_at,
    const Space& space) {
  static_assert(is_configuration_space_v<Space, Scalar>,
                "Space does not model the configuration space concept (configuration_space.hpp)");
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  std::vector<SegmentResult<Scalar>> results;
  const Eigen::Index nq = step.num_coordinates();
  bool ok = keyframes.size() >= 2 && coordinates.size() == keyframes.size() &&
            options.frames >= 1 && options.settle_frames >= 0;
  for (const auto& c : coordinates) ok = ok && c.size() == tasks.size();
  for (const auto& q : keyframes) {
    ok = ok && q.size() == keyframes.front().size() && space.tangent_size(q) == nq;
  }
  if constexpr (!std::is_same<Space, VectorSpace>::value) {
    // The space's own outputs, checked before anything changes.
    ok = ok && space.retract(keyframes.front(), Vector::Zero(nq)).size() == keyframes.front().size();
    for (std::size_t k = 0; ok && k + 1 < keyframes.size(); ++k) {
      ok = space.difference(keyframes[k + 1], keyframes[k]).size() == nq;
    }
  }
  const auto& KM = options.keyframe_matrices;
  const bool use_matrices = !KM.empty();
  if (use_matrices) {
    ok = ok && KM.size() == keyframes.size();
    for (std::size_t k = 0; ok && k < KM.size(); ++k) {
      ok = KM[k].size() == tasks.size();
      for (std::size_t j = 0; ok && j < tasks.size(); ++j) {
        ok = KM[k][j].rows() == KM[0][j].rows() && KM[k][j].cols() == KM[0][j].cols() &&
             KM[k][j].size() > 0;
      }
    }
  }
  TOPOCOORDS_ENSURE(ok, "track_keyframes: >= 2 keyframes of one size with tangent_size(q) == nq "
                        "(VectorSpace: nq entries), one coordinate (and, if given, one writhe "
                        "matrix of equal shape) per task and keyframe, frames >= 1, "
                        "settle_frames >= 0");
  if (!ok) return results;
  results.reserve(keyframes.size() - 1);
  for (std::size_t k = 0; k + 1 < keyframes.size(); ++k) {
    const int segment = static_cast<int>(k);
    auto on_step = [&on_frame, segment](int f, const Vector& q) { on_frame(segment, f, q); };
    const detail::SegmentEnds<Scalar> ends{coordinates[k], coordinates[k + 1], keyframes[k],
                                           keyframes[k + 1], use_matrices ? &KM[k] : nullptr,
                                           use_matrices ? &KM[k + 1] : nullptr};
    results.push_back(detail::track_segment(step, tasks, ends, options, load, on_step, space,
                                            detail::callback_pointer(points_at)));
    if (!results.back().ok) break;
  }
  return results;
}

/// track_keyframes without a per-frame callback.
template <class Scalar, class Solver, class Load>
std::vector<SegmentResult<Scalar>> track_keyframes(
    TopologyStep<Scalar, Solver>& step, const std::vector<int>& tasks,
    const std::vector<Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>& keyframes,
    const std::vector<std::vector<TopologyCoordinates<Scalar>>>& coordinates, Load&& load,
    const KeyframeTrackingOptions<Scalar>& options = KeyframeTrackingOptions<Scalar>()) {
  return track_keyframes(step, tasks, keyframes, coordinates, load, options,
                         [](int, int, const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>&) {});
}

}  // namespace topocoords
