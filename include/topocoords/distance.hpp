// topocoords/distance.hpp — distances between segments and chains, and the far-field bound on
// the GLI that lets the step skip pairs of chains that are far apart (section 3.3, tangle
// avoidance).
//
//   segment_distance(a0, a1, b0, b1)    min |x - y| over x on [a0, a1], y on [b0, b1]
//   chain_distance(P1, P2)              min over segment pairs of two chains (3 x N1, 3 x N2):
//                                       O(N1 N2), exact
//   chain_box_distance(P1, P2)          distance between the chains' axis-aligned bounding boxes:
//                                       O(N1 + N2), a lower bound of chain_distance
//   gli_far_bound(l1, l2, d)            l1 l2 / (4 pi d^2): a bound on |GLI| of two segments of
//                                       lengths l1, l2 at distance >= d (eq. (1) with
//                                       |r . (t1 x t2)| <= |r|, |r| >= d); for chains, sum the
//                                       lengths: |w| <= L1 L2 / (4 pi d^2).
//
// Conventions: points are columns (3 x N); a chain of N points has N - 1 segments; a chain of one
// point is a point (its distance to another chain is the point-to-segment distance). Zero-length
// segments are points. a non-finite coordinate (NaN or inf) gives NaN; chains of zero points are a precondition failure
// (TOPOCOORDS_ENSURE; NaN if the handler returns). segment_distance works in units of the
// largest coordinate difference, so it is valid across the whole floating-point range.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "topocoords/detail/swept_distance.hpp"
#include "topocoords/ensure.hpp"

namespace topocoords {

namespace detail {
/// NaN of Scalar's real type (numeric_limits is not specialised for AutoDiffScalar).
template <class Scalar>
Scalar distance_nan() {
  return Scalar(std::numeric_limits<typename Eigen::NumTraits<Scalar>::Real>::quiet_NaN());
}
template <class Scalar>
bool finite_value(const Scalar& x) {
  return x - x == Scalar(0);  // fails for NaN and +-inf
}
template <class Scalar>
Scalar clamp01(const Scalar& v) {
  // NaN passes through (neither comparison holds).
  if (v < Scalar(0)) return Scalar(0);
  if (v > Scalar(1)) return Scalar(1);
  return v;
}
}  // namespace detail

/// Closest points of two segments: x = a0 + s (a1 - a0) on the first, y = b0 + t (b1 - b0) on
/// the second, distance = |x - y| (see segment_distance for its accuracy).
template <class Scalar>
struct SegmentClosestPoints {
  Scalar s = Scalar(0), t = Scalar(0), distance = Scalar(0);
};

namespace detail {
/// segment_closest_points for finite input; m is returned through `scale` (0 for coincident
/// points).
template <class Scalar>
SegmentClosestPoints<Scalar> closest_points_finite(const Eigen::Matrix<Scalar, 3, 1>& a0,
                                                   const Eigen::Matrix<Scalar, 3, 1>& a1,
                                                   const Eigen::Matrix<Scalar, 3, 1>& b0,
                                                   const Eigen::Matrix<Scalar, 3, 1>& b1) {
  SegmentClosestPoints<Scalar> out;
  // Work in units of the largest coordinate difference m (so squared lengths neither overflow
  // nor underflow anywhere in the floating-point range); the result is m times the unit one.
  Eigen::Matrix<Scalar, 3, 1> da = a1 - a0, db = b1 - b0, r = a0 - b0;
  using std::abs;
  Scalar m(0);
  for (Eigen::Index k = 0; k < 3; ++k) {
    m = std::max(m, Scalar(abs(da(k))));
    m = std::max(m, Scalar(abs(db(k))));
    m = std::max(m, Scalar(abs(r(k))));
  }
  if (m == Scalar(0)) return out;
  da /= m;
  db /= m;
  r /= m;
  const Scalar a = da.squaredNorm(), e = db.squaredNorm();
  const Scalar b = da.dot(db), c = da.dot(r), f = db.dot(r);
  // |r + s da - t db| over [0, 1]^2 is convex: its minimum is the interior stationary point or
  // lies on an edge. Every candidate is a feasible (s, t), so the smallest one is the answer up
  // to rounding: the four edges are point-to-segment projections (well conditioned), and the
  // interior solve is used only when the segments are not parallel. For nearly parallel ones the
  // interior point is ill-conditioned (error ~ eps / sin^2), but then the function is nearly flat
  // along the segments and the edges are within ~ sin^2 |da|^2 of the minimum.
  Scalar best_s(0), best_t(0), best(0);
  bool have = false;
  auto consider = [&](const Scalar& sc, const Scalar& tc) {
    const Scalar v = (r + sc * da - tc * db).norm();
    if (!have || v < best) {
      best = v;
      best_s = sc;
      best_t = tc;
      have = true;
    }
  };
  consider(Scalar(0), e > Scalar(0) ? detail::clamp01(Scalar(f / e)) : Scalar(0));
  if (e > Scalar(0)) consider(Scalar(1), detail::clamp01(Scalar((f + b) / e)));
  if (a > Scalar(0)) {
    consider(detail::clamp01(Scalar(-c / a)), Scalar(0));
    if (e > Scalar(0)) consider(detail::clamp01(Scalar((b - c) / a)), Scalar(1));
  }
  const Scalar denom = a * e - b * b;  // a e sin^2(angle)
  if (a > Scalar(0) && e > Scalar(0) && denom > Scalar(0)) {
    const Scalar si = (b * f - c * e) / denom, ti = (a * f - b * c) / denom;
    if (si > Scalar(0) && si < Scalar(1) && ti > Scalar(0) && ti < Scalar(1)) consider(si, ti);
  }
  // Parallel (to 64 eps in sin^2) and overlapping: the minimisers form an interval; the defined
  // choice is its midpoint (the distance stays the candidates' minimum).
  using Real = typename Eigen::NumTraits<Scalar>::Real;
  const Scalar flat = Scalar(64 * std::numeric_limits<Real>::epsilon()) * a * e;
  if (a > Scalar(0) && e > Scalar(0) && !(denom > flat)) {
    // b0 and b1 projected on the first segment's parameter: s = (-c + t b) / a at t = 0, 1.
    const Scalar p0 = detail::clamp01(Scalar(-c / a)), p1 = detail::clamp01(Scalar((b - c) / a));
    const Scalar lo = std::min(p0, p1), hi = std::max(p0, p1);
    if (hi > lo) {
      best_s = (lo + hi) / Scalar(2);
      best_t = detail::clamp01(Scalar((f + best_s * b) / e));
    }
  }
  out.s = best_s;
  out.t = best_t;
  out.distance = m * best;
  return out;
}
}  // namespace detail

/// The closest points of segments [a0, a1] and [b0, b1] (3-vectors) and their distance (the
/// value of segment_distance). Where the closest points are not unique the choice is defined:
/// parallel overlapping segments give the midpoint of the overlap (on the first segment, and
/// its projection on the second); a zero-length segment gives s = 0 (or t = 0). NaN for
/// non-finite input.
template <class D0, class D1, class D2, class D3>
SegmentClosestPoints<typename D0::Scalar> segment_closest_points(
    const Eigen::MatrixBase<D0>& a0, const Eigen::MatrixBase<D1>& a1,
    const Eigen::MatrixBase<D2>& b0, const Eigen::MatrixBase<D3>& b1) {
  using Scalar = typename D0::Scalar;
  EIGEN_STATIC_ASSERT_VECTOR_SPECIFIC_SIZE(D0, 3);
  bool finite = true;
  for (Eigen::Index k = 0; k < 3; ++k) {
    finite = finite && detail::finite_value(a0(k)) && detail::finite_value(a1(k)) &&
             detail::finite_value(b0(k)) && detail::finite_value(b1(k));
  }
  if (!finite) {
    const Scalar nan = detail::distance_nan<Scalar>();
    SegmentClosestPoints<Scalar> out;
    out.s = out.t = out.distance = nan;
    return out;
  }
  using V3 = Eigen::Matrix<Scalar, 3, 1>;
  return detail::closest_points_finite<Scalar>(V3(a0), V3(a1), V3(b0), V3(b1));
}

/// Distance between segments [a0, a1] and [b0, b1] (3-vectors): min |a0 + s da - b0 - t db| over
/// (s, t) in [0, 1]^2, the smallest of the four edge projections and the interior stationary
/// point. Zero-length segments are points. Symmetric in the segments and in their orientation
/// up to rounding; error within a few ulps of the distance scale (tested against a long double
/// brute force), including parallel and nearly parallel segments.
template <class D0, class D1, class D2, class D3>
typename D0::Scalar segment_distance(const Eigen::MatrixBase<D0>& a0,
                                     const Eigen::MatrixBase<D1>& a1,
                                     const Eigen::MatrixBase<D2>& b0,
                                     const Eigen::MatrixBase<D3>& b1) {
  return segment_closest_points(a0, a1, b0, b1).distance;
}

/// Minimum distance between two chains, P1 3 x N1 and P2 3 x N2 (N >= 1): over all segment
/// pairs, O(N1 N2). A one-point chain counts as a point.
template <class D1, class D2>
typename D1::Scalar chain_distance(const Eigen::MatrixBase<D1>& P1,
                                   const Eigen::MatrixBase<D2>& P2) {
  using Scalar = typename D1::Scalar;
  const bool ok = P1.rows() == 3 && P2.rows() == 3 && P1.cols() >= 1 && P2.cols() >= 1;
  TOPOCOORDS_ENSURE(ok, "chain_distance: chains must be 3 x N with N >= 1");
  if (!ok) return detail::distance_nan<Scalar>();
  const Eigen::Index s1 = std::max<Eigen::Index>(P1.cols() - 1, 1);
  const Eigen::Index s2 = std::max<Eigen::Index>(P2.cols() - 1, 1);
  Scalar best(std::numeric_limits<typename Eigen::NumTraits<Scalar>::Real>::infinity());
  bool nan = false;
  for (Eigen::Index i = 0; i < s1; ++i) {
    const Eigen::Index i1 = std::min<Eigen::Index>(i + 1, P1.cols() - 1);
    for (Eigen::Index j = 0; j < s2; ++j) {
      const Eigen::Index j1 = std::min<Eigen::Index>(j + 1, P2.cols() - 1);
      const Scalar d = segment_distance(P1.col(i), P1.col(i1), P2.col(j), P2.col(j1));
      if (d != d) nan = true;
      if (d < best) best = d;
    }
  }
  return nan ? detail::distance_nan<Scalar>() : best;
}

/// Distance between the axis-aligned bounding boxes of two chains (0 when they overlap): a lower
/// bound of chain_distance in O(N1 + N2).
template <class D1, class D2>
typename D1::Scalar chain_box_distance(const Eigen::MatrixBase<D1>& P1,
                                       const Eigen::MatrixBase<D2>& P2) {
  using Scalar = typename D1::Scalar;
  using std::sqrt;
  const bool ok = P1.rows() == 3 && P2.rows() == 3 && P1.cols() >= 1 && P2.cols() >= 1;
  TOPOCOORDS_ENSURE(ok, "chain_box_distance: chains must be 3 x N with N >= 1");
  if (!ok) return detail::distance_nan<Scalar>();
  for (Eigen::Index k = 0; k < P1.size(); ++k)
    if (!detail::finite_value(P1(k))) return detail::distance_nan<Scalar>();
  for (Eigen::Index k = 0; k < P2.size(); ++k)
    if (!detail::finite_value(P2(k))) return detail::distance_nan<Scalar>();
  Scalar sq(0);
  for (Eigen::Index k = 0; k < 3; ++k) {
    const Scalar lo1 = P1.row(k).minCoeff(), hi1 = P1.row(k).maxCoeff();
    const Scalar lo2 = P2.row(k).minCoeff(), hi2 = P2.row(k).maxCoeff();
    const Scalar gap = std::max(Scalar(0), std::max(Scalar(lo2 - hi1), Scalar(lo1 - hi2)));
    sq += gap * gap;
  }
  return sqrt(sq);
}

/// Total length of a chain (3 x N): sum of its segment lengths.
template <class D>
typename D::Scalar chain_length(const Eigen::MatrixBase<D>& P) {
  using Scalar = typename D::Scalar;
  const bool ok = P.rows() == 3 && P.cols() >= 1;
  TOPOCOORDS_ENSURE(ok, "chain_length: chain must be 3 x N with N >= 1");
  if (!ok) return detail::distance_nan<Scalar>();
  Scalar L(0);
  for (Eigen::Index i = 0; i + 1 < P.cols(); ++i) L += (P.col(i + 1) - P.col(i)).norm();
  return L;
}

/// l1 l2 / (4 pi d^2): |GLI| of two segments of lengths l1, l2 whose distance is >= d > 0 is at
/// most this (for chains: total lengths, |w| <= L1 L2 / (4 pi d^2)). +inf for d = 0.
template <class Scalar>
Scalar gli_far_bound(const Scalar& l1, const Scalar& l2, const Scalar& d) {
  const Scalar pi = Scalar(3.141592653589793238462643383279502884L);
  if (d == Scalar(0)) return Scalar(std::numeric_limits<typename Eigen::NumTraits<Scalar>::Real>::infinity());
  return (l1 / (Scalar(4) * pi * d)) * (l2 / d);
}


/// What swept_contact found: the smallest distance of the two moving chains over the motion,
/// attained between segment_a of chain 1 and segment_b of chain 2 at `time` in [0, 1]
/// (min_distance, an upper bound of the true minimum), a certified lower bound of the true
/// minimum (lower_bound <= min over the motion, min_distance - lower_bound <= the tolerance), and
/// contact = !(lower_bound > radius): the motion cannot be certified free of contact.
template <class Scalar>
struct SweptContact {
  Scalar min_distance = std::numeric_limits<Scalar>::infinity();
  Scalar lower_bound = std::numeric_limits<Scalar>::infinity();
  Scalar time = Scalar(0);
  Eigen::Index segment_a = -1, segment_b = -1;
  bool contact = false;
  int evaluations = 0;  ///< segment distances computed
};

/// Certified minimum distance of two chains whose points move linearly from P0 to P1 (3 x N1
/// each) and from Q0 to Q1 (3 x N2 each) as tau goes from 0 to 1 — the motion between two frames
/// as the examples draw it. Conservative advancement in the form of a Lipschitz branch and bound
/// (detail/swept_distance.hpp): for every segment pair the distance is bounded below on every
/// time interval by its values at the ends and the pair's largest endpoint speed, and intervals
/// are split until the bound is within the tolerance of the best distance found; segment pairs
/// whose swept bounding boxes are farther apart than the best are skipped. Never by sampling
/// alone: lower_bound is a proof. radius: the combined capsule radius r_1 + r_2 (0 for lines);
/// contact when the chains may come within it. The tolerance is relative_tolerance x the
/// distance plus 1e-12 x the size of the motion's bounding box. Chains of one point are points. Non-finite input gives NaN distances
/// and contact = true; mismatched shapes fail TOPOCOORDS_ENSURE (then NaN, contact = true).
template <class D0, class D1, class D2, class D3>
SweptContact<typename D0::Scalar> swept_contact(const Eigen::MatrixBase<D0>& P0,
                                                const Eigen::MatrixBase<D1>& P1,
                                                const Eigen::MatrixBase<D2>& Q0,
                                                const Eigen::MatrixBase<D3>& Q1,
                                                typename D0::Scalar radius = typename D0::Scalar(0),
                                                typename D0::Scalar relative_tolerance = typename D0::Scalar(1e-3)) {
  using Scalar = typename D0::Scalar;
  using V3 = Eigen::Matrix<Scalar, 3, 1>;
  using Index = Eigen::Index;
  SweptContact<Scalar> out;
  const bool ok = P0.rows() == 3 && P1.rows() == 3 && Q0.rows() == 3 && Q1.rows() == 3 &&
                  P0.cols() >= 1 && P0.cols() == P1.cols() && Q0.cols() >= 1 &&
                  Q0.cols() == Q1.cols();
  TOPOCOORDS_ENSURE(ok, "swept_contact: P0, P1 must be 3 x N1 and Q0, Q1 3 x N2 (N >= 1)");
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  if (!ok || !P0.allFinite() || !P1.allFinite() || !Q0.allFinite() || !Q1.allFinite() ||
      !(radius == radius)) {
    out.min_distance = out.lower_bound = nan;
    out.contact = true;
    return out;
  }
  V3 lo = P0.rowwise().minCoeff().cwiseMin(P1.rowwise().minCoeff());
  V3 hi = P0.rowwise().maxCoeff().cwiseMax(P1.rowwise().maxCoeff());
  lo = lo.cwiseMin(Q0.rowwise().minCoeff()).cwiseMin(Q1.rowwise().minCoeff());
  hi = hi.cwiseMax(Q0.rowwise().maxCoeff()).cwiseMax(Q1.rowwise().maxCoeff());
  const Scalar absolute = Scalar(1e-12) * std::max((hi - lo).norm(), std::numeric_limits<Scalar>::min());
  if (!(relative_tolerance >= Scalar(0))) relative_tolerance = Scalar(1e-3);
  const Index n1 = std::max<Index>(P0.cols() - 1, 1), n2 = std::max<Index>(Q0.cols() - 1, 1);
  auto end_of = [](Index i, Index cols) { return std::min<Index>(i + 1, cols - 1); };
  // Each pair's swept box distance is a lower bound of its distance over the whole motion.
  using Box = detail::swept::SweptBox<Scalar>;
  std::vector<Box> boxes2(static_cast<std::size_t>(n2));
  for (Index j = 0; j < n2; ++j) {
    const Index j1 = end_of(j, Q0.cols());
    boxes2[static_cast<std::size_t>(j)] = detail::swept::swept_box<Scalar>(Q0.col(j), Q0.col(j1), Q1.col(j), Q1.col(j1));
  }
  struct Candidate {
    Scalar gap;
    Index i, j;
  };
  std::vector<Candidate> candidates;
  candidates.reserve(static_cast<std::size_t>(n1 * n2));
  for (Index i = 0; i < n1; ++i) {
    const Index i1 = end_of(i, P0.cols());
    const Box bi = detail::swept::swept_box<Scalar>(P0.col(i), P0.col(i1), P1.col(i), P1.col(i1));
    for (Index j = 0; j < n2; ++j) {
      candidates.push_back(Candidate{detail::swept::box_gap(bi, boxes2[static_cast<std::size_t>(j)]), i, j});
    }
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const Candidate& x, const Candidate& y) { return x.gap < y.gap; });
  Scalar lower = std::numeric_limits<Scalar>::infinity();
  for (const Candidate& c : candidates) {
    if (c.gap >= out.min_distance * (Scalar(1) - relative_tolerance) - absolute) {
      // this pair and every later one: nothing better than the tolerance
      lower = std::min(lower, c.gap);
      break;
    }
    const Index i1 = end_of(c.i, P0.cols()), j1 = end_of(c.j, Q0.cols());
    detail::swept::MovingSegments<Scalar> m;
    m.a0 = P0.col(c.i);
    m.a1 = P0.col(i1);
    m.b0 = Q0.col(c.j);
    m.b1 = Q0.col(j1);
    m.da0 = P1.col(c.i) - m.a0;
    m.da1 = P1.col(i1) - m.a1;
    m.db0 = Q1.col(c.j) - m.b0;
    m.db1 = Q1.col(j1) - m.b1;
    auto at = [&m](Scalar tau) {
      const V3 a0 = m.a0 + tau * m.da0, a1 = m.a1 + tau * m.da1;
      const V3 b0 = m.b0 + tau * m.db0, b1 = m.b1 + tau * m.db1;
      return segment_distance(a0, a1, b0, b1);
    };
    const detail::swept::SweptMinimum<Scalar> r = detail::swept::minimise_lipschitz<Scalar>(
        at, m.speed(), absolute, relative_tolerance,
        out.min_distance * (Scalar(1) - relative_tolerance) - absolute,
        -std::numeric_limits<Scalar>::infinity(), 4096);
    out.evaluations += r.evaluations;
    lower = std::min(lower, r.lower_bound);
    if (r.value < out.min_distance) {
      out.min_distance = r.value;
      out.time = r.time;
      out.segment_a = c.i;
      out.segment_b = c.j;
    }
  }
  out.lower_bound = std::min(lower, out.min_distance);
  out.contact = !(out.lower_bound > radius);
  return out;
}

}  // namespace topocoords
