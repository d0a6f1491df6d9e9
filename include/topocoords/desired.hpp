// topocoords/desired.hpp — the desired writhe matrix of a target in topology coordinates:
// eq. (4) of Ho & Komura (Eurographics 2009), T_d = S(Tr(R(I, d_d + pi/4), c_d), w_d), with the
// base matrix I, the density rotation R (appendix 2), the centre translation Tr and the writhe
// scaling S. Matrices are n1 x n2, rows chain 1's segments, columns chain 2's; coordinates and
// their conventions are those of coordinates.hpp.
//
// R and Tr resample by mass-conserving bilinear splatting (detail/placement.hpp) and iterate until
// the measured coordinates reach the target (density within 0.01 rad, centre within 0.05
// segments, and far inside that where reachable); outside the reachable region they return the
// closest reachable matrix. Writhe is kept to rounding by R and Tr, set to rounding by S.
// desired_writhe_matrix builds the fixed point of Tr(R(I)) directly (see its comment). See
// docs/coordinates.md for the schemes, the reachable region and measured errors.
//
// Bad input: non-finite matrix entries or a non-finite angle / centre / writhe give a matrix of
// NaN (same shape); empty matrices come back empty; negative sizes are a precondition failure
// (TOPOCOORDS_ENSURE) and give an empty matrix. Float, double and long double; not AutoDiff
// (the operators are iterative and resample, they have no useful derivative).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>

#include "topocoords/coordinates.hpp"
#include "topocoords/detail/desired_line.hpp"
#include "topocoords/detail/numeric.hpp"
#include "topocoords/detail/placement.hpp"
#include "topocoords/ensure.hpp"

namespace topocoords {

/// The paper's base matrix I, n1 x n2 (section 3.1): 1/n1 down the middle column (the
/// (n2+1)/2-th, 1-based) if n2 is odd, 1/(2 n1) down the two middle columns if n2 is even —
/// chain 1 twisting once around the middle of chain 2. Its coordinates are (w, d, c) =
/// (1, -pi/4, (0, 0)) up to rounding, except where the two middle columns are the whole width
/// (n2 == 2, n1 >= 3) or side by side in one row (n1 == 1, n2 even): there d = +pi/4.
/// n1 == 0 or n2 == 0 gives the empty matrix.
template <class Scalar = double>
Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> base_writhe_matrix(Eigen::Index n1,
                                                                         Eigen::Index n2) {
  TOPOCOORDS_ENSURE(n1 >= 0 && n2 >= 0, "base_writhe_matrix: sizes must be >= 0");
  if (n1 < 0 || n2 < 0) return detail::placement::MatrixX<Scalar>();
  detail::placement::MatrixX<Scalar> I = detail::placement::MatrixX<Scalar>::Zero(n1, n2);
  if (n1 == 0 || n2 == 0) return I;
  const Scalar n1s = detail::placement::from_index<Scalar>(n1);
  if (n2 % 2 == 1) {
    I.col(n2 / 2).setConstant(Scalar(1) / n1s);
  } else {
    I.col(n2 / 2 - 1).setConstant(Scalar(1) / (Scalar(2) * n1s));
    I.col(n2 / 2).setConstant(Scalar(1) / (Scalar(2) * n1s));
  }
  return I;
}

/// R(M, phi): M (n1 x n2) with its density rotated by phi — the result has density
/// d(M) + phi (wrapped into (-pi/2, pi/2]), the same centre and the same writhe (appendix 2).
/// The matrix is mapped square -> disc, rotated by an angle a about the matrix centre, mapped
/// back, resampled, and translated back to M's centre; a is iterated (starting at phi) until
/// the density is reached. If M's density is undefined (isotropic covariance, n1 == 1 or
/// n2 == 1), only the geometric rotation by phi is applied and the centre restored.
template <class Derived>
Eigen::Matrix<typename Derived::Scalar, Eigen::Dynamic, Eigen::Dynamic> rotate_density(
    const Eigen::MatrixBase<Derived>& M, typename Derived::Scalar phi) {
  using Scalar = typename Derived::Scalar;
  detail::placement::MatrixX<Scalar> src = M;  // not const: returned (moved) as is
  if (!detail::all_finite(src) || !detail::is_finite(phi))
    return detail::placement::nan_matrix<Scalar>(src.rows(), src.cols());
  if (src.size() == 0) return src;
  int e = 0;
  const detail::placement::MatrixX<Scalar> unit = detail::placement::normalised(src, e);
  const TopologyCoordinates<Scalar> tc = topology_coordinates(unit);
  detail::placement::PlacementTarget<Scalar> target;
  target.density = density_difference(tc.density + phi, Scalar(0));
  target.center = tc.center;
  target.control_density = detail::placement::density_defined(unit);
  return detail::placement::denormalised(
      detail::placement::place(unit, target, phi, Eigen::Matrix<Scalar, 2, 1>(Scalar(0), Scalar(0)))
          .matrix,
      e);
}

/// Tr(M, c): M (n1 x n2) translated so that its centre is c (segment units, (0, 0) at the
/// matrix centre), keeping its writhe and its density. The matrix is shifted by bilinear
/// resampling, what leaves the matrix is dropped, the rest renormalised (each sign back to its
/// sum), and the shift iterated until the centre is reached; a small density correction (the
/// rotation of rotate_density) is iterated with it. A centre outside the matrix is clamped to
/// its edge; an unreachable centre gives the closest reachable matrix. For n_k == 1, c(k) is
/// ignored (the only centre is 0).
template <class Derived>
Eigen::Matrix<typename Derived::Scalar, Eigen::Dynamic, Eigen::Dynamic> translate_center(
    const Eigen::MatrixBase<Derived>& M, const Eigen::Matrix<typename Derived::Scalar, 2, 1>& c) {
  using Scalar = typename Derived::Scalar;
  detail::placement::MatrixX<Scalar> src = M;  // not const: returned (moved) as is
  if (!detail::all_finite(src) || !detail::is_finite(c(0)) ||
      !detail::is_finite(c(1)))
    return detail::placement::nan_matrix<Scalar>(src.rows(), src.cols());
  if (src.size() == 0) return src;
  int e = 0;
  const detail::placement::MatrixX<Scalar> unit = detail::placement::normalised(src, e);
  const TopologyCoordinates<Scalar> tc = topology_coordinates(unit);
  detail::placement::PlacementTarget<Scalar> target;
  target.density = tc.density;
  target.center = c;
  target.control_density = detail::placement::density_defined(unit);
  return detail::placement::denormalised(
      detail::placement::place(unit, target, Scalar(0), Eigen::Matrix<Scalar, 2, 1>(c - tc.center))
          .matrix,
      e);
}

/// S(M, w): M (n1 x n2) scaled to writhe w, i.e. M * (w / sum M); density and centre are
/// unchanged (the weights |T| / sum|T| are invariant under scaling). w == 0 gives the zero
/// matrix. If sum M is 0 up to its rounding (|sum M| <= 4 n1 n2 eps sum|M|), or w / sum M is
/// not finite, no scaling reaches w reliably and M is returned unchanged.
template <class Derived>
Eigen::Matrix<typename Derived::Scalar, Eigen::Dynamic, Eigen::Dynamic> scale_writhe(
    const Eigen::MatrixBase<Derived>& M, typename Derived::Scalar w) {
  using Scalar = typename Derived::Scalar;
  detail::placement::MatrixX<Scalar> src = M;  // not const: returned (moved) as is
  if (!detail::all_finite(src) || !detail::is_finite(w))
    return detail::placement::nan_matrix<Scalar>(src.rows(), src.cols());
  if (w == Scalar(0)) return detail::placement::MatrixX<Scalar>::Zero(src.rows(), src.cols());
  using std::abs;
  const Scalar current = detail::entry_sum(src);
  const Scalar abs_sum =
      detail::entry_sum(detail::placement::MatrixX<Scalar>(src.cwiseAbs()));
  const Scalar noise =
      Scalar(4) * Scalar(src.size()) * std::numeric_limits<Scalar>::epsilon() * abs_sum;
  const Scalar factor = w / current;
  if (!(abs(current) > noise) || !detail::is_finite(factor)) return src;
  return src * factor;
}

/// T_d = S(Tr(R(I, d_d + pi/4), c_d), w_d) — eq. (4): the n1 x n2 writhe matrix whose topology
/// coordinates are `target`: writhe to rounding; density within 0.01 rad and centre within 0.05
/// segments inside the reachable region of docs/coordinates.md (measured: density to 1e-5 rad,
/// centre to 1e-14 segments for |c_k| <= 0.35 (n_k - 1)); the closest reachable matrix (exact
/// centre, best density) outside it. The rotation is by d_d + pi/4, not the printed d_d - pi/4,
/// because I sits at d = -pi/4 in our convention.
///
/// R and Tr are not applied one after the other: the result is their fixed point, built
/// directly. R turns I's column into the full line at the angle theta = d_d + pi/4 of the
/// square's coordinates; Tr shifts it, drops what leaves the matrix and repeats until what is
/// left is centred at c_d, which is the line through c_d at theta trimmed symmetrically about
/// c_d. That segment is drawn with I's weights (one unit per row or column spanned, half a unit
/// at each end) by exact integration of the bilinear weights along it, so the centre is exact
/// and the blur is applied once; theta is then solved for so that the drawn matrix has the
/// density d_d (a 1-D root, 3-4 evaluations typically). d_d = -pi/4 with c_d = 0 gives I itself.
///
/// target.density may be any angle (taken modulo pi); target.center is clamped to the matrix;
/// w_d == 0 gives the zero matrix. A single row (n1 == 1) gets the line along the row
/// (d = +pi/4 unless it shrinks to a point at an end), a single column the line along it
/// (d = -pi/4): their density cannot be chosen.
template <class Scalar>
Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> desired_writhe_matrix(
    Eigen::Index n1, Eigen::Index n2, const TopologyCoordinates<Scalar>& target) {
  TOPOCOORDS_ENSURE(n1 >= 0 && n2 >= 0, "desired_writhe_matrix: sizes must be >= 0");
  if (n1 < 0 || n2 < 0) return detail::placement::MatrixX<Scalar>();
  if (!detail::is_finite(target.writhe) ||
      !detail::is_finite(target.density) ||
      !detail::is_finite(target.center(0)) ||
      !detail::is_finite(target.center(1)))
    return detail::placement::nan_matrix<Scalar>(n1, n2);
  if (n1 == 0 || n2 == 0 || target.writhe == Scalar(0))
    return detail::placement::MatrixX<Scalar>::Zero(n1, n2);
  detail::placement::PlacementTarget<Scalar> placement;
  placement.density = density_difference(target.density, Scalar(0));
  placement.center = target.center;
  placement.control_density = n1 >= 2 && n2 >= 2;
  const detail::placement::MatrixX<Scalar> placed =
      detail::desired_line::place_line(n1, n2, placement).matrix;
  return scale_writhe(placed, target.writhe);
}

}  // namespace topocoords
