// topocoords/detail/step_guard.hpp — the distance guard of the step (docs/step.md, "The distance
// guard"): for the segment pairs (i, j) of a guarded pair of chains whose gap d - (r_a + r_b) is
// below the activation distance, the linearised velocity-damper row (Faverjon & Tournassoud
// 1987; Kanehiro et al. 2008)
//
//   grad d . J dq >= -xi (d - d_safe)        d_safe = r_a + r_b + margin, xi = damping in (0, 1]
//
// with grad d from the closest points x = a_i + s (a_i+1 - a_i), y = b_j + t (b_j+1 - b_j) and
// n = (x - y) / d:  grad d . J dq = n . ((1-s) J a_i + s J a_i+1 - (1-t) J b_j - t J b_j+1) dq.
// Where d < d_safe already the row becomes "not closer" (lower bound 0), or with
// GuardSettings::recover = rho > 0 "back out": rho (d_safe - d); where the capsules are in
// contact (d < r_a + r_b) the objective also asks for the separation xi (d_safe - d) (a linear
// term: the rows stay feasible at dq = 0). Segment pairs that share an endpoint are not guarded;
// for a chain with itself (a self pair) neither are neighbours |i - j| <= 1, and each segment pair
// is guarded once, as (i, j) with i < j - 1. Not part of the public API.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "topocoords/distance.hpp"
#include "topocoords/step_settings.hpp"

namespace topocoords {
namespace detail {
namespace step_guard {

using Index = Eigen::Index;

/// What the guard knows about one segment pair of a guarded pair of chains this frame.
enum class SegmentPairState : unsigned char {
  Far,       // no row: its distance (or a lower bound of it) is beyond the activation distance
  Row,       // a guard row in the QP
  Adjacent,  // the segments share an endpoint (or are neighbours of one chain): never guarded
  Mirror,    // a self pair's (i, j) with i > j + 1: the segment pair is guarded as (j, i)
};

/// The guard's per-pair state, sized n1 n2 (entry k = i + n1 j, as the writhe matrix).
template <class Scalar>
struct PairGuard {
  std::vector<SegmentPairState> state;
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> distance;  // d_ij, or a lower bound where Far
  Eigen::Matrix<Scalar, 2, Eigen::Dynamic> st;         // closest-point parameters (s, t)
  Eigen::Matrix<Scalar, 3, Eigen::Dynamic> normal;     // n = (x - y) / d
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> lower;      // the row's lower bound
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> push;       // separation asked for in contact (or 0)
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> tightening; // added by certification re-solves
  Index rows = 0, contacts = 0;
  Scalar min_gap = std::numeric_limits<Scalar>::infinity();  // min over pairs of d - (r_a + r_b)

  void resize(Index n1, Index n2) {
    const Index n = n1 * n2;
    state.assign(static_cast<std::size_t>(n), SegmentPairState::Far);
    distance.setZero(n);
    st.setZero(2, n);
    normal.setZero(3, n);
    lower.setZero(n);
    push.setZero(n);
    tightening.setZero(n);
  }
};

template <class Scalar>
using V3 = Eigen::Matrix<Scalar, 3, 1>;

template <class Scalar>
V3<Scalar> cross3(const V3<Scalar>& p, const V3<Scalar>& q) {
  return V3<Scalar>(p.y() * q.z() - p.z() * q.y(), p.z() * q.x() - p.x() * q.z(),
                    p.x() * q.y() - p.y() * q.x());
}

/// A unit normal for segments at (numerically) zero distance, crossing or touching: the
/// normalised cross product of their directions, else (parallel) a unit vector perpendicular to
/// the first; its sign makes it point along `away` (from chain b towards chain a: the same for
/// every segment pair of the two chains, so that the push-out rows agree), or from the second
/// segment's midpoint towards the first's when `away` is perpendicular to it.
template <class Scalar>
V3<Scalar> contact_normal(const V3<Scalar>& a0, const V3<Scalar>& a1, const V3<Scalar>& b0,
                          const V3<Scalar>& b1, const V3<Scalar>& away = V3<Scalar>::Zero()) {
  const V3<Scalar> ea = a1 - a0, eb = b1 - b0;
  V3<Scalar> n = cross3(ea, eb);
  if (!(n.norm() > Scalar(0))) {
    Index axis = 0;
    ea.cwiseAbs().minCoeff(&axis);
    n = cross3(ea, V3<Scalar>(V3<Scalar>::Unit(axis)));
    if (!(n.norm() > Scalar(0))) n = V3<Scalar>::UnitX();
  }
  n.normalize();
  const Scalar along = n.dot(away);
  if (along < Scalar(0) || (along == Scalar(0) && n.dot((a0 + a1) - (b0 + b1)) < Scalar(0))) n = -n;
  return n;
}

/// n = (x - y) / |x - y| from the closest points, or contact_normal where the distance is below
/// 1e-9 of the segments' size (its direction is then rounding noise).
template <class Scalar>
V3<Scalar> guard_normal(const V3<Scalar>& a0, const V3<Scalar>& a1, const V3<Scalar>& b0,
                        const V3<Scalar>& b1, const SegmentClosestPoints<Scalar>& cp,
                        const V3<Scalar>& away) {
  const V3<Scalar> diff = (a0 + cp.s * (a1 - a0)) - (b0 + cp.t * (b1 - b0));
  const Scalar len = diff.norm();
  const Scalar size = (a1 - a0).norm() + (b1 - b0).norm();
  if (len > Scalar(1e-9) * size) return diff / len;
  return contact_normal(a0, a1, b0, b1, away);
}

/// The gap below which a segment pair gets a row, and the lower bound of its row.
template <class Scalar>
struct GuardLimits {
  Scalar contact = Scalar(0);  // r_a + r_b
  Scalar safe = Scalar(0);     // d_safe
  Scalar activation = Scalar(0);
  Scalar damping = Scalar(1);
  Scalar recover = Scalar(0);
  /// grad d . J dq >= lower_bound(d): approach at most xi of the way to d_safe; inside the
  /// margin and in contact step back out by rho of the deficit ("not closer" for rho = 0; in
  /// contact push_out(d) is also asked for through the objective).
  Scalar lower_bound(Scalar d) const {
    if (d >= safe) return -damping * (d - safe);
    return recover * (safe - d);
  }
  /// The separation asked for (through the objective, step_qp.hpp) from a pair in contact.
  Scalar push_out(Scalar d) const { return d < contact ? damping * (safe - d) : Scalar(0); }
};

/// Classifies every segment pair of chains A (3 x N1 points) and B, computes the distances of
/// the candidates and the rows' geometry. Returns the number of segment pairs in contact.
/// self: B is A (a self pair); entries with i >= j - 1 are Adjacent (|i - j| <= 1) or Mirror.
template <class Scalar>
Index classify(const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& A,
               const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& B, const GuardLimits<Scalar>& lim,
               bool self, PairGuard<Scalar>& g) {
  const Index n1 = A.cols() - 1, n2 = B.cols() - 1;
  g.rows = 0;
  g.contacts = 0;
  g.min_gap = std::numeric_limits<Scalar>::infinity();
  const Scalar reach = lim.contact + lim.activation;
  const V3<Scalar> away = A.rowwise().mean() - B.rowwise().mean();
  for (Index j = 0; j < n2; ++j) {
    const V3<Scalar> b0 = B.col(j), b1 = B.col(j + 1);
    const V3<Scalar> blo = b0.cwiseMin(b1), bhi = b0.cwiseMax(b1);
    for (Index i = 0; i < n1; ++i) {
      const Index k = i + n1 * j;
      const V3<Scalar> a0 = A.col(i), a1 = A.col(i + 1);
      g.tightening(k) = Scalar(0);
      if (self && i + 1 >= j) {
        g.state[static_cast<std::size_t>(k)] = i <= j + 1 ? SegmentPairState::Adjacent : SegmentPairState::Mirror;
        continue;
      }
      if (a0 == b0 || a0 == b1 || a1 == b0 || a1 == b1) {
        g.state[static_cast<std::size_t>(k)] = SegmentPairState::Adjacent;
        continue;
      }
      const V3<Scalar> gap3 = (a0.cwiseMin(a1) - bhi).cwiseMax(blo - a0.cwiseMax(a1)).cwiseMax(V3<Scalar>::Zero());
      const Scalar box = gap3.norm();
      if (box >= reach) {
        g.state[static_cast<std::size_t>(k)] = SegmentPairState::Far;
        g.distance(k) = box;
        g.min_gap = std::min(g.min_gap, box - lim.contact);
        continue;
      }
      const SegmentClosestPoints<Scalar> cp = segment_closest_points(a0, a1, b0, b1);
      g.distance(k) = cp.distance;
      g.min_gap = std::min(g.min_gap, cp.distance - lim.contact);
      if (!(cp.distance < reach)) {
        g.state[static_cast<std::size_t>(k)] = SegmentPairState::Far;
        continue;
      }
      g.state[static_cast<std::size_t>(k)] = SegmentPairState::Row;
      ++g.rows;
      if (cp.distance < lim.contact) ++g.contacts;
      g.st(0, k) = cp.s;
      g.st(1, k) = cp.t;
      g.normal.col(k) = guard_normal(a0, a1, b0, b1, cp, away);
      g.lower(k) = lim.lower_bound(cp.distance);
      g.push(k) = lim.push_out(cp.distance);
    }
  }
  return g.contacts;
}

/// Activates a Far segment pair (a row from now on this frame) at its exact distance.
template <class Scalar>
void activate(const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& A,
              const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& B, const GuardLimits<Scalar>& lim,
              Index k, PairGuard<Scalar>& g) {
  const Index n1 = A.cols() - 1;
  const Index i = k % n1, j = k / n1;
  const V3<Scalar> a0 = A.col(i), a1 = A.col(i + 1), b0 = B.col(j), b1 = B.col(j + 1);
  const SegmentClosestPoints<Scalar> cp = segment_closest_points(a0, a1, b0, b1);
  g.state[static_cast<std::size_t>(k)] = SegmentPairState::Row;
  ++g.rows;
  g.distance(k) = cp.distance;
  g.st(0, k) = cp.s;
  g.st(1, k) = cp.t;
  g.normal.col(k) = guard_normal(a0, a1, b0, b1, cp, V3<Scalar>(A.rowwise().mean() - B.rowwise().mean()));
  g.lower(k) = lim.lower_bound(cp.distance);
  g.push(k) = lim.push_out(cp.distance);
  if (cp.distance < lim.contact) ++g.contacts;
}

/// Row k of the guard, over the pair's compact columns (a's then b's): n . (J_x - J_y), with
/// J_x = (1-s) J a_i + s J a_i+1 (rows of dP_a/dq), J_y likewise on b. self: Jb is Ja and the
/// columns are the chain's once (both closest points move with the same J).
template <class Scalar, class Out>
void compact_row(const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>& Ja,
                 const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>& Jb, Index n1, bool self,
                 const PairGuard<Scalar>& g, Index k, Out&& out) {
  const Index i = k % n1, j = k / n1;
  const Scalar s = g.st(0, k), t = g.st(1, k);
  const V3<Scalar> n = g.normal.col(k);
  for (Index c = 0; c < Ja.cols(); ++c) {
    Scalar v(0);
    for (int x = 0; x < 3; ++x) v += n(x) * ((Scalar(1) - s) * Ja(3 * i + x, c) + s * Ja(3 * (i + 1) + x, c));
    out(c) = v;
  }
  for (Index c = 0; c < Jb.cols(); ++c) {
    Scalar v(0);
    for (int x = 0; x < 3; ++x) v += n(x) * ((Scalar(1) - t) * Jb(3 * j + x, c) + t * Jb(3 * (j + 1) + x, c));
    if (self) {
      out(c) -= v;
    } else {
      out(Ja.cols() + c) = -v;
    }
  }
}

}  // namespace step_guard
}  // namespace detail
}  // namespace topocoords
