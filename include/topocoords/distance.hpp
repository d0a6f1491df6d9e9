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
  using Scalar = typename D0::Scalar;
  EIGEN_STATIC_ASSERT_VECTOR_SPECIFIC_SIZE(D0, 3);
  bool finite = true;
  for (Eigen::Index k = 0; k < 3; ++k) {
    finite = finite && detail::finite_value(a0(k)) && detail::finite_value(a1(k)) &&
             detail::finite_value(b0(k)) && detail::finite_value(b1(k));
  }
  if (!finite) return detail::distance_nan<Scalar>();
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
  if (m == Scalar(0)) return Scalar(0);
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
  auto at = [&](const Scalar& s, const Scalar& t) { return (r + s * da - t * db).norm(); };
  Scalar best = at(Scalar(0), e > Scalar(0) ? detail::clamp01(Scalar(f / e)) : Scalar(0));
  if (e > Scalar(0)) best = std::min(best, at(Scalar(1), detail::clamp01(Scalar((f + b) / e))));
  if (a > Scalar(0)) {
    best = std::min(best, at(detail::clamp01(Scalar(-c / a)), Scalar(0)));
    if (e > Scalar(0)) best = std::min(best, at(detail::clamp01(Scalar((b - c) / a)), Scalar(1)));
  }
  const Scalar denom = a * e - b * b;  // a e sin^2(angle)
  if (a > Scalar(0) && e > Scalar(0) && denom > Scalar(0)) {
    const Scalar s = (b * f - c * e) / denom, t = (a * f - b * c) / denom;
    if (s > Scalar(0) && s < Scalar(1) && t > Scalar(0) && t < Scalar(1)) best = std::min(best, at(s, t));
  }
  return m * best;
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

}  // namespace topocoords
