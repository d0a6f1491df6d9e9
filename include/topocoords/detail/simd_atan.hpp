// topocoords/detail/simd_atan.hpp — a branch-free atan2 for float and double on the vectors
// of detail/simd.hpp (selects and one division, no calls, no tables), and its scalar lane.
// Not part of the public API; used by the batched writhe kernels (topocoords/writhe.hpp).
//
// Method: the usual octant reduction. With ax = |x|, ay = |y|, t = min(ax, ay) / max(ax, ay) is
// in [0, 1] and atan(t) = t + t z P(z), z = t^2; then atan2 follows from
//   ay > ax: pi/2 - atan(t);   x < 0: pi - (that);   y < 0: negate.
// P is a polynomial in z of degree 19 (double) or 8 (float) that interpolates
// (atan(sqrt(z)) - sqrt(z)) / z^(3/2) at the Chebyshev nodes of z in [0, 1]. The coefficients
// were computed for topocoords with mpmath at 60 digits (Vandermonde solve at the 20 resp. 9
// nodes, then rounded to the target type). Maximum error of atan2 (tests/test_gli.cpp measures
// it at every width the build has): docs/math.md.
//
// Special values: atan2(+-0, +-0) = 0; finite arguments only (the writhe kernels never pass
// others). Not IEEE-complete on purpose: it is an inner-loop helper, not a libm replacement.
// Per-pass header (detail/kernel_pass.hpp): compiled once per kernel target.
#include "topocoords/detail/kernel_pass.hpp"
#if defined(TOPOCOORDS_PASS_SIMD_ATAN) == defined(TOPOCOORDS_KERNEL_TOGGLE)
#ifdef TOPOCOORDS_PASS_SIMD_ATAN
#undef TOPOCOORDS_PASS_SIMD_ATAN
#else
#define TOPOCOORDS_PASS_SIMD_ATAN
#endif

#include <limits>

#include "topocoords/detail/simd.hpp"

TOPOCOORDS_KERNEL_NAMESPACE_BEGIN

template <class T>
struct AtanPoly;

template <>
struct AtanPoly<double> {
  // c[k] multiplies z^k.
  static constexpr int size = 20;
  static constexpr double c[size] = {
      -0.3333333333333333,     0.1999999999999753,     -0.14285714285384132,
      0.11111111093490827,     -0.09090908590891934,   0.07692298971033217,
      -0.06666564699289104,    0.05881506877793656,    -0.052579733342841106,
      0.04737749579527779,     -0.04260356632601652,   0.03749486812535247,
      -0.031277189066996385,   0.023696731580048622,   -0.015535152475414177,
      0.008368931178450162,    -0.0034958859739163094, 0.0010496035084968515,
      -0.00019996189377901382, 1.806195461861215e-05};
  static constexpr double half_pi = 1.57079632679489661923;
  static constexpr double pi = 3.14159265358979323846;
};

template <>
struct AtanPoly<float> {
  static constexpr int size = 9;
  static constexpr float c[size] = {-0.333333313f,  0.199997395f,   -0.142785683f,
                                    0.110337645f,   -0.0865688026f, 0.0625016913f,
                                    -0.0358715393f, 0.0135077713f,  -0.00238699722f};
  static constexpr float half_pi = 1.57079632679489661923f;
  static constexpr float pi = 3.14159265358979323846f;
};

/// One Horner chain over the coefficients c[k], c[k - 2], ..., c[stop] (k >= stop, same parity),
/// unrolled at compile time (gcc -O2 does not unroll the equivalent loop).
template <class Ops, class T, int k, int stop>
struct AtanHorner {
  static TOPOCOORDS_SIMD_INLINE typename Ops::V eval(typename Ops::V acc, typename Ops::V z2) {
    return AtanHorner<Ops, T, k - 2, stop>::eval(
        Ops::fmadd(acc, z2, Ops::set1(AtanPoly<T>::c[k - 2])), z2);
  }
};
template <class Ops, class T, int stop>
struct AtanHorner<Ops, T, stop, stop> {
  static TOPOCOORDS_SIMD_INLINE typename Ops::V eval(typename Ops::V acc, typename Ops::V) {
    return acc;
  }
};

/// P(z) by Horner in z^2 on the even and odd coefficients (two independent chains, half the
/// latency of plain Horner), on a vector of the SIMD layer (detail/simd.hpp).
template <class Ops, class T>
TOPOCOORDS_SIMD_INLINE typename Ops::V atan_poly(typename Ops::V z) {
  using C = AtanPoly<T>;
  using V = typename Ops::V;
  const V z2 = Ops::mul(z, z);
  constexpr int n = C::size;
  constexpr int top_even = (n - 1) & ~1;
  constexpr int top_odd = ((n - 1) & 1) ? n - 1 : n - 2;
  const V even = AtanHorner<Ops, T, top_even, 0>::eval(Ops::set1(C::c[top_even]), z2);
  const V odd = AtanHorner<Ops, T, top_odd, 1>::eval(Ops::set1(C::c[top_odd]), z2);
  return Ops::fmadd(z, odd, even);
}

/// atan2(y, x) lane by lane for a vector of the SIMD layer: branch-free, one division. The
/// reduction (min / max, the octant corrections pi/2 - a, pi - r, -r) is exact, so the error is
/// that of the polynomial (file comment). Finite arguments only (the kernels never pass others:
/// min / max do not propagate NaN on x86); atan2(+-0, +-0) = 0.
template <class Ops, class T>
TOPOCOORDS_SIMD_INLINE typename Ops::V atan2_lanes(typename Ops::V y, typename Ops::V x) {
  using C = AtanPoly<T>;
  using V = typename Ops::V;
  const V zero = Ops::set1(T(0));
  const V ax = Ops::abs(x);
  const V ay = Ops::abs(y);
  const V num = Ops::min(ax, ay);
  const V den = Ops::max(ax, ay);
  // den == 0 only when both are zero (then t = 0).
  const V safe = Ops::select(Ops::eq(den, zero), Ops::set1(std::numeric_limits<T>::min()), den);
  const V t = Ops::div(num, safe);
  const V z = Ops::mul(t, t);
  const V a = Ops::fmadd(Ops::mul(t, z), atan_poly<Ops, T>(z), t);
  const V r = Ops::select(Ops::gt(ay, ax), Ops::sub(Ops::set1(C::half_pi), a), a);
  const V s = Ops::select(Ops::lt(x, zero), Ops::sub(Ops::set1(C::pi), r), r);
  return Ops::select(Ops::lt(y, zero), Ops::neg(s), s);
}

/// Scalar atan2 with the same polynomial and reduction (one lane of atan2_lanes).
template <class T>
inline T fast_atan2(T y, T x) {
  using O = simd::Ops1<T>;
  return atan2_lanes<O, T>(O::set1(y), O::set1(x)).v;
}

TOPOCOORDS_KERNEL_NAMESPACE_END

#endif  // per-pass guard
