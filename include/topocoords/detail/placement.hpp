// topocoords/detail/placement.hpp — the R and Tr operators of desired.hpp (section 3.2,
// appendix 2): mass-conserving resampling of a writhe-like matrix under "rotate the density"
// (square -> disc -> rotate -> square) and "translate the centre", and the iteration that places
// a matrix at a target (density, centre). Not part of the public API.
//
// Scheme (docs/coordinates.md, "Resampling"): forward bilinear splatting ("cloud in cell"): every
// source entry moves to a continuous index position and is split over the four surrounding nodes
// with bilinear weights, which preserves the total, each sign's sum and the mean position (up to
// the shares that leave the matrix, which are dropped).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>
#include <Eigen/LU>

#include "topocoords/coordinates.hpp"
#include "topocoords/detail/numeric.hpp"

namespace topocoords {
namespace detail {
namespace placement {

using coords::from_index;
using coords::square_scale;

template <class Scalar>
using MatrixX = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;

using detail::entry_sum;


/// Adds v at continuous index position (x, y) of the n1 x n2 matrix `out` with bilinear
/// weights; shares that fall on nodes outside the matrix are dropped. A position that is not
/// finite, or outside (-1, n), contributes nothing (and is never converted to an integer).
template <class Scalar>
inline void splat(MatrixX<Scalar>& out, Scalar x, Scalar y, Scalar v) {
  using std::floor;
  const Eigen::Index n1 = out.rows();
  const Eigen::Index n2 = out.cols();
  if (!(x > Scalar(-1) && x < from_index<Scalar>(n1))) return;
  if (!(y > Scalar(-1) && y < from_index<Scalar>(n2))) return;
  const Scalar fx = floor(x);
  const Scalar fy = floor(y);
  const Eigen::Index i0 = static_cast<Eigen::Index>(fx);
  const Eigen::Index j0 = static_cast<Eigen::Index>(fy);
  const Scalar ax = x - fx;
  const Scalar ay = y - fy;
  const Scalar w00 = (Scalar(1) - ax) * (Scalar(1) - ay);
  const Scalar w10 = ax * (Scalar(1) - ay);
  const Scalar w01 = (Scalar(1) - ax) * ay;
  const Scalar w11 = ax * ay;
  const bool in_i0 = i0 >= 0;
  const bool in_i1 = i0 + 1 < n1;
  const bool in_j0 = j0 >= 0;
  const bool in_j1 = j0 + 1 < n2;
  if (in_i0 && in_j0) out(i0, j0) += w00 * v;
  if (in_i1 && in_j0) out(i0 + 1, j0) += w10 * v;
  if (in_i0 && in_j1) out(i0, j0 + 1) += w01 * v;
  if (in_i1 && in_j1) out(i0 + 1, j0 + 1) += w11 * v;
}

/// Where entry (i, j) of an n1 x n2 matrix goes under a density rotation by angle a
/// (cos_a, sin_a) about the matrix centre, in continuous index coordinates.
///
/// Appendix 2: map the square [-1, 1]^2 of (u, v) to the unit disc, rotate by a, map back.
/// We use the radial stretch p = q * |q|_inf / |q|_2 (and its inverse): it maps the square's
/// boundary onto the circle and every line through the centre onto itself, so the composite
/// keeps the inf-norm radius s = max(|u|, |v|) and rotates the ray angle by a:
///   (u', v') = s * e / |e|_inf,  e = Rot(a) (u, v) / |(u, v)|.
/// A line of weight through the centre at axis angle theta (a column of I: theta = 0) becomes
/// the full-length line at theta + a, corner to corner at theta + a = +-pi/4.
template <class Scalar>
inline void rotated_position(Eigen::Index i, Eigen::Index j, Eigen::Index n1, Eigen::Index n2,
                             Scalar cos_a, Scalar sin_a, Scalar& x, Scalar& y) {
  using std::abs;
  using std::sqrt;
  const Scalar su = square_scale<Scalar>(n1);
  const Scalar sv = square_scale<Scalar>(n2);
  const Scalar u = su * from_index<Scalar>(i) - Scalar(1);
  const Scalar v = sv * from_index<Scalar>(j) - Scalar(1);
  const Scalar s = std::max(abs(u), abs(v));
  Scalar ur(0), vr(0);
  if (s > Scalar(0)) {
    const Scalar r = sqrt(u * u + v * v);
    const Scalar ex = (cos_a * u - sin_a * v) / r;
    const Scalar ey = (sin_a * u + cos_a * v) / r;
    const Scalar k = s / std::max(abs(ex), abs(ey));
    ur = std::min(Scalar(1), std::max(Scalar(-1), k * ex));
    vr = std::min(Scalar(1), std::max(Scalar(-1), k * ey));
  }
  x = (ur + Scalar(1)) / su;
  y = (vr + Scalar(1)) / sv;
}

/// The resampled positive and negative parts of `src` (n1 x n2) under a density rotation by
/// `a` (ignored unless both n1, n2 >= 2; a == 0 is the identity, exactly) followed by a shift
/// by `t` (index units; t(k) is ignored when n_k == 1). Not renormalised: pos.sum() and
/// neg.sum() equal the source's sums of positive / negative entries minus what left the
/// matrix (up to rounding).
template <class Scalar>
void resample_parts(const MatrixX<Scalar>& src, Scalar a, const Eigen::Matrix<Scalar, 2, 1>& t,
                    MatrixX<Scalar>& pos, MatrixX<Scalar>& neg) {
  using std::cos;
  using std::sin;
  const Eigen::Index n1 = src.rows();
  const Eigen::Index n2 = src.cols();
  pos.setZero(n1, n2);
  neg.setZero(n1, n2);
  const bool rotate = n1 >= 2 && n2 >= 2 && a != Scalar(0);
  const Scalar t1 = n1 >= 2 ? t(0) : Scalar(0);
  const Scalar t2 = n2 >= 2 ? t(1) : Scalar(0);
  const Scalar ca = cos(a);
  const Scalar sa = sin(a);
  for (Eigen::Index j = 0; j < n2; ++j) {
    for (Eigen::Index i = 0; i < n1; ++i) {
      const Scalar v = src(i, j);
      if (v == Scalar(0)) continue;
      Scalar x = from_index<Scalar>(i);
      Scalar y = from_index<Scalar>(j);
      if (rotate) rotated_position(i, j, n1, n2, ca, sa, x, y);
      splat(v > Scalar(0) ? pos : neg, x + t1, y + t2, v);
    }
  }
}

/// Tolerances of the placement iteration. `accept_*` define "reached" (the accuracy:
/// 0.01 rad, 0.05 segments) and the merit that ranks iterates when a target is not reachable;
/// the iteration goes on to `stop_*` (well inside) or `max_evaluations` resamplings.
template <class Scalar>
struct PlacementSettings {
  Scalar accept_density = Scalar(0.01);
  Scalar accept_center = Scalar(0.05);
  Scalar stop_density =
      std::max(Scalar(1e-5), Scalar(1000) * std::numeric_limits<Scalar>::epsilon());
  Scalar stop_center =
      std::max(Scalar(1e-5), Scalar(1000) * std::numeric_limits<Scalar>::epsilon());
  int max_joint_evaluations = 40;  ///< budget of the joint Broyden phase
  int max_evaluations = 300;       ///< total budget, with the nested fallback
};

/// What placement aims at: a density (if control_density) and a centre, for a source whose
/// writhe and per-sign sums are kept.
template <class Scalar>
struct PlacementTarget {
  Scalar density{0};
  Eigen::Matrix<Scalar, 2, 1> center = Eigen::Matrix<Scalar, 2, 1>::Zero();
  bool control_density = true;
};

template <class Scalar>
struct PlacementResult {
  MatrixX<Scalar> matrix;
  Scalar merit = std::numeric_limits<Scalar>::infinity();  ///< max(e_d/accept_d, e_c/accept_c)
  int evaluations = 0;                                     ///< resamplings used
};

/// Places `src` (finite, n1 x n2) at `target`: finds a rotation angle a and a shift t such
/// that the resampled, renormalised matrix M(a, t) has the target density and centre,
/// starting from (a0, t0). Renormalisation scales the surviving positive and negative parts
/// separately back to the source's sums, so the writhe (and sum|T| when no two signs share a
/// cell) is kept. Every evaluation resamples the source once, so the blur of bilinear
/// splatting never accumulates over the iterations.
///
/// The iteration is Broyden's method on the system (d, c1, c2)(a, t1, t2) = target (restricted
/// to the active variables), starting from the identity Jacobian — d moves with a and c with t
/// for an unclipped line — and learning the coupling (the centre moves with the rotation and,
/// through what is clipped, with both shifts) from the steps taken. No line search: the map is
/// only piecewise smooth (bilinear weights have kinks at grid lines), local decrease is a poor
/// guide, and the full secant steps converge in a few evaluations; a step that loses a whole
/// sign part is halved. If the joint phase has not converged after max_joint_evaluations, a
/// nested fallback takes over from the best point (see the code). Every evaluation is ranked
/// by its merit and the best one is returned: the closest reachable matrix when the target is
/// not reachable.
template <class Scalar>
PlacementResult<Scalar> place(const MatrixX<Scalar>& src, const PlacementTarget<Scalar>& target,
                              Scalar a0, const Eigen::Matrix<Scalar, 2, 1>& t0,
                              const PlacementSettings<Scalar>& settings = {}) {
  using std::abs;
  using Vec2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Mat3 = Eigen::Matrix<Scalar, 3, 3>;
  const Eigen::Index n1 = src.rows();
  const Eigen::Index n2 = src.cols();
  const Eigen::Index n[2] = {n1, n2};
  PlacementResult<Scalar> result;
  result.matrix = src;
  if (n1 == 0 || n2 == 0) {
    result.merit = Scalar(0);
    return result;
  }
  Scalar pos_sum(0), neg_sum(0);
  for (Eigen::Index j = 0; j < n2; ++j) {
    for (Eigen::Index i = 0; i < n1; ++i) {
      const Scalar v = src(i, j);
      if (v > Scalar(0)) pos_sum += v;
      if (v < Scalar(0)) neg_sum += v;
    }
  }
  if (pos_sum == Scalar(0) && neg_sum == Scalar(0)) {
    result.merit = Scalar(0);
    return result;
  }
  // Active variables: x = (a, t1, t2); the rotation only with a defined density on a grid of
  // at least 2 x 2, a shift only along an axis of at least 2.
  bool active[3] = {n1 >= 2 && n2 >= 2 && target.control_density, n1 >= 2, n2 >= 2};
  // A centre beyond the matrix is the same target as the nearest edge; the shift never needs
  // to exceed the matrix size (beyond it nothing is left).
  Vec2 c_target = target.center;
  for (int k = 0; k < 2; ++k) {
    const Scalar half = from_index<Scalar>(n[k] - 1) / Scalar(2);
    c_target(k) = n[k] >= 2 ? std::min(half, std::max(-half, c_target(k))) : Scalar(0);
  }
  const Scalar scale[3] = {Scalar(1) / settings.accept_density, Scalar(1) / settings.accept_center,
                           Scalar(1) / settings.accept_center};

  struct Eval {
    bool valid = false;
    Vec3 e = Vec3::Zero();  // target - measured, (density, c1, c2)
    Scalar norm2{0};        // |scaled e|^2
    Scalar merit{0};        // |scaled e|_inf
  };
  MatrixX<Scalar> pos, neg, cur;
  Vec3 best_x(a0, t0(0), t0(1));
  const Scalar keep = std::ldexp(Scalar(1), -40);
  auto clamp = [&](Vec3& x) {
    if (!active[0]) x(0) = n1 >= 2 && n2 >= 2 ? x(0) : Scalar(0);
    for (int k = 0; k < 2; ++k) {
      const Scalar lim = from_index<Scalar>(n[k]);
      x(k + 1) = active[k + 1] ? std::min(lim, std::max(-lim, x(k + 1))) : Scalar(0);
    }
  };
  auto evaluate = [&](const Vec3& x) {
    Eval ev;
    ++result.evaluations;
    resample_parts(src, x(0), Vec2(x(1), x(2)), pos, neg);
    const Scalar p = entry_sum(pos);
    const Scalar q = entry_sum(neg);
    // Invalid: (nearly) everything of one sign left the matrix; renormalising what is left
    // would amplify it by more than 2^40.
    if ((pos_sum > Scalar(0) && !(p > keep * pos_sum)) ||
        (neg_sum < Scalar(0) && !(q < keep * neg_sum)))
      return ev;
    const Scalar alpha = pos_sum > Scalar(0) ? pos_sum / p : Scalar(0);
    const Scalar beta = neg_sum < Scalar(0) ? neg_sum / q : Scalar(0);
    if (neg_sum < Scalar(0))
      cur = pos * alpha + neg * beta;
    else
      cur = pos * alpha;
    const TopologyCoordinates<Scalar> tc = topology_coordinates(cur);
    ev.valid = true;
    ev.e(0) = active[0] ? density_difference(target.density, tc.density) : Scalar(0);
    for (int k = 0; k < 2; ++k)
      ev.e(k + 1) = active[k + 1] ? c_target(k) - tc.center(k) : Scalar(0);
    for (int k = 0; k < 3; ++k) {
      const Scalar s = ev.e(k) * scale[k];
      ev.norm2 += s * s;
      ev.merit = std::max(ev.merit, abs(s));
    }
    if (ev.merit < result.merit) {
      result.matrix = cur;
      result.merit = ev.merit;
      best_x = x;
    }
    return ev;
  };
  auto converged = [&](const Eval& ev) {
    return ev.valid && abs(ev.e(0)) <= settings.stop_density &&
           std::max(abs(ev.e(1)), abs(ev.e(2))) <= settings.stop_center;
  };

  Vec3 x(a0, t0(0), t0(1));
  clamp(x);
  Eval f = evaluate(x);
  // The starting point may already lose a whole sign: walk back towards no shift.
  for (int k = 0; k < 30 && !f.valid; ++k) {
    x.template tail<2>() /= Scalar(2);
    f = evaluate(x);
  }
  if (!f.valid) return result;
  // Broyden's method: J starts as the identity (d moves with a, c with t, as they do for an
  // unclipped line) and learns the coupling from every step taken. Variables are compared in
  // the units of the tolerances (0.01 rad ~ 0.05 segments) in the rank-one update.
  Mat3 J = Mat3::Identity();
  const Vec3 w(scale[0], scale[1], scale[2]);
  while (!converged(f) && result.evaluations < settings.max_joint_evaluations) {
    Eigen::FullPivLU<Mat3> lu(J);
    Vec3 dx = lu.isInvertible() ? Vec3(lu.solve(f.e)) : f.e;
    bool finite_step = true;
    for (int k = 0; k < 3; ++k) {
      if (!active[k]) dx(k) = Scalar(0);
      if (!(abs(dx(k)) <= std::numeric_limits<Scalar>::max())) finite_step = false;
    }
    if (!finite_step) break;
    Vec3 xn = x + dx;
    clamp(xn);
    Eval fn = evaluate(xn);
    for (int ls = 0; ls < 30 && !fn.valid; ++ls) {
      xn = (x + xn) / Scalar(2);
      fn = evaluate(xn);
    }
    if (!fn.valid) break;
    const Vec3 sx = (xn - x).cwiseProduct(w);
    const Scalar ss = sx(0) * sx(0) + sx(1) * sx(1) + sx(2) * sx(2);
    if (ss > Scalar(0)) {
      const Vec3 dm = f.e - fn.e;
      J += ((dm - J * (xn - x)) * sx.cwiseProduct(w).transpose()) / ss;
      for (int k = 0; k < 3; ++k)
        if (!active[k]) {
          J.row(k).setZero();
          J.col(k).setZero();
          J(k, k) = Scalar(1);
        }
    }
    x = xn;
    f = fn;
  }
  if (converged(f)) return result;

  // Fallback, rare inside the reachable region (where clipping makes the centre a kinked
  // function of the rotation): nested iteration from the best point so far. Inner: Broyden on
  // the shift alone, for a fixed angle, until the centre is reached. Outer: the density error
  // of the centred matrix as a scalar function of the angle, solved by a safeguarded secant
  // that switches to regula falsi (Illinois) once the root is bracketed.
  const int budget = settings.max_evaluations;
  auto centre_error = [](const Eval& ev) { return std::max(abs(ev.e(1)), abs(ev.e(2))); };
  struct Inner {
    Eval f;
    Vec3 x;
  };
  auto inner = [&](Scalar a, const Vec2& t_start) {
    Vec3 xi(a, t_start(0), t_start(1));
    clamp(xi);
    Eval fi = evaluate(xi);
    for (int k = 0; k < 30 && !fi.valid && result.evaluations < budget; ++k) {
      xi.template tail<2>() /= Scalar(2);
      fi = evaluate(xi);
    }
    Inner best{fi, xi};
    Eigen::Matrix<Scalar, 2, 2> Jc = Eigen::Matrix<Scalar, 2, 2>::Identity();
    for (int k = 0; k < 16 && fi.valid && centre_error(fi) > settings.stop_center &&
                    result.evaluations < budget;
         ++k) {
      Eigen::FullPivLU<Eigen::Matrix<Scalar, 2, 2>> lu2(Jc);
      const Vec2 ec = fi.e.template tail<2>();
      const Vec2 dt = lu2.isInvertible() ? Vec2(lu2.solve(ec)) : ec;
      if (!(abs(dt(0)) <= std::numeric_limits<Scalar>::max()) ||
          !(abs(dt(1)) <= std::numeric_limits<Scalar>::max()))
        break;
      Vec3 xn = xi;
      xn.template tail<2>() += dt;
      clamp(xn);
      Eval fn = evaluate(xn);
      for (int ls = 0; ls < 30 && !fn.valid && result.evaluations < budget; ++ls) {
        xn = (xi + xn) / Scalar(2);
        fn = evaluate(xn);
      }
      if (!fn.valid) break;
      const Vec2 st = (xn - xi).template tail<2>();
      const Scalar ss = st.dot(st);
      if (ss > Scalar(0)) {
        const Vec2 dm = (fi.e - fn.e).template tail<2>();
        Jc += ((dm - Jc * st) * st.transpose()) / ss;
        for (int r = 0; r < 2; ++r)
          if (!active[r + 1]) {
            Jc.row(r).setZero();
            Jc.col(r).setZero();
            Jc(r, r) = Scalar(1);
          }
      }
      xi = xn;
      fi = fn;
      if (centre_error(fi) < centre_error(best.f)) best = Inner{fi, xi};
    }
    return best;
  };
  if (!active[0]) {
    inner(best_x(0), best_x.template tail<2>());
    return result;
  }
  const Scalar max_step = Scalar(0.3);
  Inner p0 = inner(best_x(0), best_x.template tail<2>());
  if (!p0.f.valid || converged(p0.f)) return result;
  Scalar a1 = p0.x(0) + std::min(max_step, std::max(-max_step, p0.f.e(0)));
  Inner p1 = inner(a1, p0.x.template tail<2>());
  bool bracketed = false;
  Scalar side(0);  // Illinois: which end was kept last (-1: p0, +1: p1)
  while (p1.f.valid && !converged(p1.f) && result.evaluations < budget) {
    const Scalar g0 = p0.f.e(0), g1 = p1.f.e(0);
    const Scalar da = p1.x(0) - p0.x(0);
    if (!bracketed && g0 * g1 < Scalar(0)) bracketed = true;
    Scalar a_next;
    if (bracketed) {
      a_next = p1.x(0) - g1 * da / (g1 - g0);
    } else {
      // g = target - measured falls with a (slope ~ -1); refuse other secants.
      const Scalar slope = abs(da) > Scalar(1e-12) ? (g1 - g0) / da : Scalar(-1);
      const Scalar use = slope < Scalar(-0.1) ? slope : Scalar(-1);
      a_next = p1.x(0) - std::min(max_step, std::max(-max_step, g1 / use));
    }
    Inner pn = inner(a_next, p1.x.template tail<2>());
    if (!pn.f.valid) break;
    if (bracketed) {
      // Keep the bracket: replace the end with the same sign as the new point.
      if (pn.f.e(0) * g1 < Scalar(0)) {
        p0 = p1;
        side = Scalar(1);
      } else {
        if (side < Scalar(0)) p0.f.e(0) /= Scalar(2);  // Illinois: halve the stale end
        side = Scalar(-1);
      }
      p1 = pn;
    } else {
      p0 = p1;
      p1 = pn;
    }
  }
  return result;
}


template <class Scalar>
inline MatrixX<Scalar> nan_matrix(Eigen::Index n1, Eigen::Index n2) {
  return MatrixX<Scalar>::Constant(n1, n2, std::numeric_limits<Scalar>::quiet_NaN());
}

/// M scaled by the power of two 2^-e that brings max|M| into [1, 2) (exact), and e; R and Tr
/// work on it so that they are scale-invariant and subnormal entries keep their digits.
template <class Scalar>
inline MatrixX<Scalar> normalised(const MatrixX<Scalar>& M, int& e) {
  using std::abs;
  Scalar m(0);
  for (Eigen::Index j = 0; j < M.cols(); ++j)
    for (Eigen::Index i = 0; i < M.rows(); ++i) m = std::max(m, abs(M(i, j)));
  e = m > Scalar(0) ? std::ilogb(m) : 0;
  MatrixX<Scalar> out(M.rows(), M.cols());
  for (Eigen::Index j = 0; j < M.cols(); ++j)
    for (Eigen::Index i = 0; i < M.rows(); ++i) out(i, j) = std::ldexp(M(i, j), -e);
  return out;
}

template <class Scalar>
inline MatrixX<Scalar> denormalised(MatrixX<Scalar> M, int e) {
  for (Eigen::Index j = 0; j < M.cols(); ++j)
    for (Eigen::Index i = 0; i < M.rows(); ++i) M(i, j) = std::ldexp(M(i, j), e);
  return M;
}

/// Whether the density of M can be controlled: both sizes >= 2 and a covariance that is not
/// isotropic (otherwise the density is undefined and only the centre is placed).
template <class Scalar>
inline bool density_defined(const MatrixX<Scalar>& M) {
  if (M.rows() < 2 || M.cols() < 2) return false;
  const coords::WeightMoments<Scalar> m = coords::weight_moments(M);
  if (!m.finite || m.zero) return false;
  return !coords::density_terms(m, M.rows(), M.cols()).isotropic;
}

}  // namespace placement
}  // namespace detail
}  // namespace topocoords
