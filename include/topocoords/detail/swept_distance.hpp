// topocoords/detail/swept_distance.hpp — the minimum distance of two segments whose endpoints
// move linearly over tau in [0, 1] (swept_contact in distance.hpp), by Lipschitz branch and
// bound: D(tau) = segment_distance at tau is V-Lipschitz with V = max(|da0|, |da1|) +
// max(|db0|, |db1|) (every point of a segment moves with speed <= its faster endpoint, and a
// minimum of V-Lipschitz functions is V-Lipschitz), so on [t0, t1] D >= (D(t0) + D(t1) -
// V (t1 - t0)) / 2. Intervals are split until that bound is within the tolerance of the best
// value found: a certified lower bound, never a sampled guess. Not part of the public API.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>

namespace topocoords {
namespace detail {
namespace swept {

template <class Scalar>
using V3 = Eigen::Matrix<Scalar, 3, 1>;

/// Segment a (a0 -> a1) and segment b (b0 -> b1) at tau = 0, and their endpoints' displacements
/// over tau in [0, 1].
template <class Scalar>
struct MovingSegments {
  V3<Scalar> a0, a1, b0, b1;
  V3<Scalar> da0, da1, db0, db1;
  Scalar speed() const {
    using std::max;
    return max(da0.norm(), da1.norm()) + max(db0.norm(), db1.norm());
  }
};

/// The minimum of D over [0, 1]: `value` = D(time) (attained), and the certified bound
/// lower_bound <= min D (value - lower_bound <= absolute + relative * value unless the search
/// stopped at stop_above or ran out of evaluations or intervals).
template <class Scalar>
struct SweptMinimum {
  Scalar value = std::numeric_limits<Scalar>::infinity();
  Scalar lower_bound = std::numeric_limits<Scalar>::infinity();
  Scalar time = Scalar(0);
  int evaluations = 0;
};

/// Branch and bound over [0, 1] (see the file comment). The search stops as soon as the lower
/// bound over every remaining interval is >= stop_above (the caller does not care how far above
/// it the minimum is) or within absolute + relative * value of the best value; at most
/// max_evaluations distances (the bound returned is still certified then). It also stops when a
/// value below stop_below is found (a witness is all the caller needs). The Lipschitz bound
/// is tight at sharp minima (segments passing close by each other, where the distance changes
/// at nearly the full speed) and loose at smooth ones, hence the relative tolerance.
template <class Scalar, class DistanceAt>
SweptMinimum<Scalar> minimise_lipschitz(
    DistanceAt&& distance_at, Scalar speed, Scalar absolute, Scalar relative, Scalar stop_above,
    Scalar stop_below = -std::numeric_limits<Scalar>::infinity(), int max_evaluations = 512) {
  struct Interval {
    Scalar t0, t1, d0, d1, bound;
  };
  constexpr int kMaxIntervals = 256;
  Interval open[kMaxIntervals];
  int count = 0;
  SweptMinimum<Scalar> out;
  const Scalar d0 = distance_at(Scalar(0)), d1 = distance_at(Scalar(1));
  out.evaluations = 2;
  if (!(d0 == d0) || !(d1 == d1) || !(speed == speed)) {  // NaN input
    out.value = out.lower_bound = std::numeric_limits<Scalar>::quiet_NaN();
    return out;
  }
  out.value = d0 <= d1 ? d0 : d1;
  out.time = d0 <= d1 ? Scalar(0) : Scalar(1);
  auto bound_of = [speed](Scalar t0, Scalar t1, Scalar a, Scalar b) {
    const Scalar cone = (a + b - speed * (t1 - t0)) / Scalar(2);
    return std::min(cone, std::min(a, b));
  };
  open[count++] = Interval{Scalar(0), Scalar(1), d0, d1, bound_of(Scalar(0), Scalar(1), d0, d1)};
  Scalar discarded = std::numeric_limits<Scalar>::infinity();  // lowest bound of dropped intervals
  for (;;) {
    int k = 0;
    for (int i = 1; i < count; ++i) {
      if (open[i].bound < open[k].bound) k = i;
    }
    const Scalar lowest = count > 0 ? open[k].bound : out.value;
    out.lower_bound = std::min(std::min(out.value, lowest), discarded);
    const Scalar tolerance = absolute + relative * out.value;
    if (count == 0 || lowest >= out.value - tolerance || lowest >= stop_above ||
        out.value < stop_below ||
        out.evaluations >= max_evaluations || count + 1 > kMaxIntervals) {
      return out;
    }
    const Interval cut = open[k];
    open[k] = open[--count];
    const Scalar tm = (cut.t0 + cut.t1) / Scalar(2);
    const Scalar dm = distance_at(tm);
    ++out.evaluations;
    if (!(dm == dm)) {
      out.value = out.lower_bound = std::numeric_limits<Scalar>::quiet_NaN();
      return out;
    }
    if (dm < out.value) {
      out.value = dm;
      out.time = tm;
    }
    const Interval left{cut.t0, tm, cut.d0, dm, bound_of(cut.t0, tm, cut.d0, dm)};
    const Interval right{tm, cut.t1, dm, cut.d1, bound_of(tm, cut.t1, dm, cut.d1)};
    const Scalar keep_below = out.value - (absolute + relative * out.value);
    if (left.bound < keep_below) {
      open[count++] = left;
    } else {
      discarded = std::min(discarded, left.bound);
    }
    if (right.bound < keep_below) {
      open[count++] = right;
    } else {
      discarded = std::min(discarded, right.bound);
    }
  }
}

/// Axis-aligned box of a segment over the whole motion (its four endpoint positions).
template <class Scalar>
struct SweptBox {
  V3<Scalar> lo, hi;
};
template <class Scalar>
inline SweptBox<Scalar> swept_box(const V3<Scalar>& p0, const V3<Scalar>& p1,
                                  const V3<Scalar>& q0, const V3<Scalar>& q1) {
  SweptBox<Scalar> b;
  b.lo = p0.cwiseMin(p1).cwiseMin(q0).cwiseMin(q1);
  b.hi = p0.cwiseMax(p1).cwiseMax(q0).cwiseMax(q1);
  return b;
}
/// Distance between two boxes (0 when they overlap): a lower bound of the distance of anything
/// inside them.
template <class Scalar>
inline Scalar box_gap(const SweptBox<Scalar>& a, const SweptBox<Scalar>& b) {
  const V3<Scalar> gap = (a.lo - b.hi).cwiseMax(b.lo - a.hi).cwiseMax(V3<Scalar>::Zero());
  return gap.norm();
}

}  // namespace swept
}  // namespace detail
}  // namespace topocoords
