// topocoords/detail/desired_line.hpp — the desired writhe matrix T_d of eq. (4) drawn directly:
// the line of I rotated to the target density and shifted to the target centre, integrated
// exactly along its length with the bilinear weights of placement.hpp, its angle solved for so
// that the drawn matrix has the target density. Not part of the public API; docs/coordinates.md
// ("The desired matrix") has the construction.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>

#include "topocoords/coordinates.hpp"
#include "topocoords/detail/placement.hpp"

namespace topocoords {
namespace detail {
namespace desired_line {

using coords::from_index;
using coords::square_scale;
using placement::MatrixX;
using placement::PlacementResult;
using placement::PlacementSettings;
using placement::PlacementTarget;
using placement::splat;

/// Adds `mass` spread uniformly along the segment from P to Q (continuous index positions in
/// [0, n1-1] x [0, n2-1]) with the bilinear weights integrated exactly along it: the segment is
/// cut where it crosses grid lines, on each piece the four weights are quadratic in the segment
/// parameter and Simpson's rule integrates them exactly. Like the point splat it preserves the
/// total and the mean position (here the segment's midpoint), and it is continuous in P and Q.
template <class Scalar>
void line_splat(MatrixX<Scalar>& out, const Eigen::Matrix<Scalar, 2, 1>& P,
                const Eigen::Matrix<Scalar, 2, 1>& Q, Scalar mass) {
  using std::ceil;
  using std::floor;
  const Eigen::Index n[2] = {out.rows(), out.cols()};
  const Eigen::Matrix<Scalar, 2, 1> D = Q - P;
  if (D(0) == Scalar(0) && D(1) == Scalar(0)) {
    splat(out, P(0), P(1), mass);
    return;
  }
  const Scalar never(2);  // beyond the end of the segment (s in [0, 1])
  Scalar next[2], grid[2], step[2];
  for (int k = 0; k < 2; ++k) {
    step[k] = D(k) > Scalar(0) ? Scalar(1) : Scalar(-1);
    grid[k] = D(k) > Scalar(0) ? floor(P(k)) + Scalar(1) : ceil(P(k)) - Scalar(1);
    next[k] = D(k) != Scalar(0) ? (grid[k] - P(k)) / D(k) : never;
  }
  auto weights_at = [&](Scalar sv, Scalar fi, Scalar fj, Scalar w[4]) {
    // In [0, 1] up to rounding; clamped so that no weight is negative.
    const Scalar ax = std::min(Scalar(1), std::max(Scalar(0), P(0) + sv * D(0) - fi));
    const Scalar ay = std::min(Scalar(1), std::max(Scalar(0), P(1) + sv * D(1) - fj));
    w[0] = (Scalar(1) - ax) * (Scalar(1) - ay);
    w[1] = ax * (Scalar(1) - ay);
    w[2] = (Scalar(1) - ax) * ay;
    w[3] = ax * ay;
  };
  Scalar sa(0);
  const Eigen::Index max_pieces = n[0] + n[1] + 8;
  for (Eigen::Index piece = 0; piece < max_pieces; ++piece) {
    const Scalar sb = std::min(Scalar(1), std::min(next[0], next[1]));
    if (sb > sa) {
      const Scalar sm = (sa + sb) / Scalar(2);
      const Scalar fi = floor(P(0) + sm * D(0));
      const Scalar fj = floor(P(1) + sm * D(1));
      if (fi > Scalar(-1) && fi < from_index<Scalar>(n[0]) && fj > Scalar(-1) &&
          fj < from_index<Scalar>(n[1])) {
        Scalar wa[4], wm[4], wb[4];
        weights_at(sa, fi, fj, wa);
        weights_at(sm, fi, fj, wm);
        weights_at(sb, fi, fj, wb);
        const Scalar k = mass * (sb - sa) / Scalar(6);
        const Eigen::Index i0 = static_cast<Eigen::Index>(fi);
        const Eigen::Index j0 = static_cast<Eigen::Index>(fj);
        for (int c = 0; c < 4; ++c) {
          const Eigen::Index i = i0 + (c & 1), j = j0 + (c >> 1);
          if (i >= 0 && i < n[0] && j >= 0 && j < n[1])
            out(i, j) += k * (wa[c] + Scalar(4) * wm[c] + wb[c]);
        }
      }
    }
    if (!(sb < Scalar(1))) break;
    for (int k = 0; k < 2; ++k) {
      if (next[k] == sb) {
        grid[k] += step[k];
        next[k] = (grid[k] - P(k)) / D(k);
      }
    }
    sa = sb;
  }
}

/// The segment, in continuous index coordinates of an n1 x n2 matrix, through the centre c
/// (segment units from the matrix centre, inside the matrix) at axis angle theta in the
/// square's coordinates (u, v) (theta = 0 along u, i.e. a column), trimmed symmetrically about
/// c to the longest length that stays in the square. It is what Tr(R(I, theta), c) converges
/// to: R turns I's column into the full line at theta, Tr shifts it, drops what leaves and
/// repeats until the remaining part is centred at c. For n1 == 1 the line runs along v, for
/// n2 == 1 along u.
template <class Scalar>
void symmetric_segment(Eigen::Index n1, Eigen::Index n2, Scalar theta,
                       const Eigen::Matrix<Scalar, 2, 1>& c, Eigen::Matrix<Scalar, 2, 1>& P,
                       Eigen::Matrix<Scalar, 2, 1>& Q) {
  using std::abs;
  using std::cos;
  using std::sin;
  const Scalar su = square_scale<Scalar>(n1), sv = square_scale<Scalar>(n2);
  Eigen::Matrix<Scalar, 2, 1> e(cos(theta), sin(theta));
  if (n1 < 2) e = Eigen::Matrix<Scalar, 2, 1>(Scalar(0), Scalar(1));
  if (n2 < 2) e = Eigen::Matrix<Scalar, 2, 1>(Scalar(1), Scalar(0));
  const Eigen::Matrix<Scalar, 2, 1> p(c(0) * su, c(1) * sv);
  Scalar lp = std::numeric_limits<Scalar>::max(), lm = lp;
  const bool live[2] = {n1 >= 2, n2 >= 2};
  for (int k = 0; k < 2; ++k) {
    if (!live[k] || e(k) == Scalar(0)) continue;
    const Scalar ak = abs(e(k));
    const Scalar sgn = e(k) > Scalar(0) ? Scalar(1) : Scalar(-1);
    lp = std::min(lp, (Scalar(1) - sgn * p(k)) / ak);
    lm = std::min(lm, (Scalar(1) + sgn * p(k)) / ak);
  }
  Scalar L = std::max(Scalar(0), std::min(lp, lm));
  if (!(L <= Scalar(4))) L = Scalar(0);  // both sizes 1: a point
  auto to_index = [&](const Eigen::Matrix<Scalar, 2, 1>& uv) {
    Eigen::Matrix<Scalar, 2, 1> x;
    x(0) = n1 >= 2
               ? std::min(from_index<Scalar>(n1 - 1), std::max(Scalar(0), (uv(0) + Scalar(1)) / su))
               : Scalar(0);
    x(1) = n2 >= 2
               ? std::min(from_index<Scalar>(n2 - 1), std::max(Scalar(0), (uv(1) + Scalar(1)) / sv))
               : Scalar(0);
    return x;
  };
  P = to_index(Eigen::Matrix<Scalar, 2, 1>(p - L * e));
  Q = to_index(Eigen::Matrix<Scalar, 2, 1>(p + L * e));
}

/// The placement of desired_writhe_matrix: the line of I along symmetric_segment through the
/// target centre (clamped to the matrix), drawn by line_splat (mass 1 per row or column it
/// spans, 1/2 at each end; total 1 after normalising). Its centre is the target's by
/// construction (a symmetric measure, a mean-preserving splat, nothing outside the matrix);
/// the splat's blur biases the density a little, so the drawn angle is solved for: a
/// safeguarded secant on the wrapped density error g(theta), regula falsi (Illinois) once a
/// root is bracketed, and a scan over the half-turn if neither converges. The angle 0 with
/// c = 0 draws exactly I. Returns the best angle's matrix by merit.
template <class Scalar>
PlacementResult<Scalar> place_line(Eigen::Index n1, Eigen::Index n2,
                                   const PlacementTarget<Scalar>& target,
                                   const PlacementSettings<Scalar>& settings = {}) {
  using std::abs;
  using Vec2 = Eigen::Matrix<Scalar, 2, 1>;
  PlacementResult<Scalar> result;
  result.matrix = MatrixX<Scalar>::Zero(n1, n2);
  if (n1 == 0 || n2 == 0) {
    result.merit = Scalar(0);
    return result;
  }
  const Eigen::Index n[2] = {n1, n2};
  Vec2 c = target.center;
  for (int k = 0; k < 2; ++k) {
    const Scalar half = from_index<Scalar>(n[k] - 1) / Scalar(2);
    c(k) = n[k] >= 2 ? std::min(half, std::max(-half, c(k))) : Scalar(0);
  }
  const bool control = n1 >= 2 && n2 >= 2 && target.control_density;
  MatrixX<Scalar> cur(n1, n2);
  Vec2 P, Q;
  // g(theta) = wrapped (target density - measured density); merit as in place().
  auto evaluate = [&](Scalar theta) {
    ++result.evaluations;
    symmetric_segment(n1, n2, theta, c, P, Q);
    cur.setZero();
    // The line of I: mass 1 per row (its inf-norm index length) along the segment and 1/2 at
    // each end, so that the full column at the centre is exactly I (the line splat gives the
    // end rows half a row's weight).
    using std::abs;
    const Scalar length = std::max(abs(Q(0) - P(0)), abs(Q(1) - P(1)));
    line_splat(cur, P, Q, length);
    splat(cur, P(0), P(1), Scalar(0.5));
    splat(cur, Q(0), Q(1), Scalar(0.5));
    cur /= (length + Scalar(1));
    const TopologyCoordinates<Scalar> tc = topology_coordinates(cur);
    const Scalar g = control ? density_difference(target.density, tc.density) : Scalar(0);
    Scalar ec(0);
    for (int k = 0; k < 2; ++k)
      if (n[k] >= 2) ec = std::max(ec, abs(target.center(k) - tc.center(k)));
    const Scalar merit = std::max(abs(g) / settings.accept_density, ec / settings.accept_center);
    if (merit < result.merit) {
      result.matrix = cur;
      result.merit = merit;
    }
    return g;
  };
  const Scalar pi = coords::pi<Scalar>();
  Scalar t0 = target.density + pi / Scalar(4);
  Scalar g0 = evaluate(t0);
  if (!control) return result;
  auto done = [&](Scalar g) { return abs(g) <= settings.stop_density; };
  if (done(g0) || settings.max_evaluations < 2) return result;
  const Scalar max_step = Scalar(0.3);
  const int secant_budget = std::min(16, settings.max_evaluations);
  Scalar t1 = t0 + g0;
  Scalar g1 = evaluate(t1);
  bool bracketed = false;
  Scalar side(0);
  while (!done(g1) && result.evaluations < secant_budget) {
    // A sign change with both errors small is a root (not the wrap at +-pi/2).
    if (!bracketed && g0 * g1 < Scalar(0) && abs(g0) + abs(g1) < pi / Scalar(2)) bracketed = true;
    Scalar tn;
    if (bracketed) {
      tn = t1 - g1 * (t1 - t0) / (g1 - g0);
    } else {
      // g falls with theta (slope ~ -1 for a long line); refuse other secants.
      const Scalar dt = t1 - t0;
      const Scalar slope = abs(dt) > Scalar(1e-12) ? (g1 - g0) / dt : Scalar(-1);
      const Scalar use = slope < Scalar(-0.1) ? slope : Scalar(-1);
      tn = t1 - std::min(max_step, std::max(-max_step, g1 / use));
    }
    const Scalar gn = evaluate(tn);
    if (bracketed) {
      if (gn * g1 < Scalar(0)) {
        t0 = t1;
        g0 = g1;
        side = Scalar(1);
      } else {
        if (side < Scalar(0)) g0 /= Scalar(2);  // Illinois: halve the stale end
        side = Scalar(-1);
      }
    } else {
      t0 = t1;
      g0 = g1;
    }
    t1 = tn;
    g1 = gn;
  }
  const int scan = 48;
  if (done(g1) || result.merit <= Scalar(1) ||
      result.evaluations + scan + 1 > settings.max_evaluations)
    return result;
  // Scan the half-turn around the first guess for the bracket with the smallest errors, then
  // refine it by Illinois until the budget is used.
  const Scalar start = target.density + pi / Scalar(4) - pi / Scalar(2);
  Scalar ta = start, ga = evaluate(ta), best_t(0), best_width = std::numeric_limits<Scalar>::max();
  Scalar best_ga(0), best_gb(0);
  bool found = false;
  for (int k = 1; k <= scan; ++k) {
    const Scalar tb = start + pi * from_index<Scalar>(k) / from_index<Scalar>(scan);
    const Scalar gb = evaluate(tb);
    if (ga * gb <= Scalar(0) && abs(ga) + abs(gb) < pi / Scalar(2) &&
        abs(ga) + abs(gb) < best_width) {
      best_width = abs(ga) + abs(gb);
      best_t = ta;
      best_ga = ga;
      best_gb = gb;
      found = true;
    }
    ta = tb;
    ga = gb;
  }
  if (!found) return result;
  t0 = best_t;
  g0 = best_ga;
  t1 = best_t + pi / from_index<Scalar>(scan);
  g1 = best_gb;
  side = Scalar(0);
  while (!done(g1) && g1 != g0 && result.evaluations < settings.max_evaluations) {
    const Scalar tn = t1 - g1 * (t1 - t0) / (g1 - g0);
    const Scalar gn = evaluate(tn);
    if (gn * g1 < Scalar(0)) {
      t0 = t1;
      g0 = g1;
      side = Scalar(1);
    } else {
      if (side < Scalar(0)) g0 /= Scalar(2);
      side = Scalar(-1);
    }
    t1 = tn;
    g1 = gn;
  }
  return result;
}

}  // namespace desired_line
}  // namespace detail
}  // namespace topocoords
