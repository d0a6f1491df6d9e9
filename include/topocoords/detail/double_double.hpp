// topocoords/detail/double_double.hpp — unevaluated sums hi + lo of two floating-point numbers
// ("double-double", or float-float for T = float) on the vectors of detail/simd.hpp: error-free
// transformations and the few operations the writhe kernel's precise tier needs. Not part of
// the public API.
//
// Algorithms: Knuth's TwoSum, Dekker's FastTwoSum and TwoProduct (with a fused multiply-add
// where the target has one, else Veltkamp splitting), and the "sloppy" pair addition and
// multiplication of Bailey's QD library. Their errors are bounded by a small multiple of
// eps^2 times the size of the operands (not of the result): what an absolute error bound in
// units of the operands' size needs. They require IEEE arithmetic evaluated as written: under
// -ffast-math (__FAST_MATH__) the kernel does not use them.
// Per-pass header (detail/kernel_pass.hpp): compiled once per kernel target.
#include "topocoords/detail/kernel_pass.hpp"
#if defined(TOPOCOORDS_PASS_DOUBLE_DOUBLE) == defined(TOPOCOORDS_KERNEL_TOGGLE)
#ifdef TOPOCOORDS_PASS_DOUBLE_DOUBLE
#undef TOPOCOORDS_PASS_DOUBLE_DOUBLE
#else
#define TOPOCOORDS_PASS_DOUBLE_DOUBLE
#endif

#include <cmath>
#include <limits>

#include "topocoords/detail/simd.hpp"

TOPOCOORDS_KERNEL_NAMESPACE_BEGIN
namespace dd {

template <class O>
struct Pair {
  typename O::V hi, lo;
};

/// s + e = a + b exactly (Knuth).
template <class O>
TOPOCOORDS_SIMD_INLINE Pair<O> two_sum(typename O::V a, typename O::V b) {
  const auto s = O::add(a, b);
  const auto bb = O::sub(s, a);
  const auto e = O::add(O::sub(a, O::sub(s, bb)), O::sub(b, bb));
  return {s, e};
}

/// s + e = a + b exactly when |a| >= |b| or a == 0 (Dekker).
template <class O>
TOPOCOORDS_SIMD_INLINE Pair<O> fast_two_sum(typename O::V a, typename O::V b) {
  const auto s = O::add(a, b);
  return {s, O::sub(b, O::sub(s, a))};
}

/// a = hi + lo with hi, lo of half the significand (Veltkamp), for TwoProduct without FMA.
template <class O, class T>
TOPOCOORDS_SIMD_INLINE Pair<O> split(typename O::V a) {
  constexpr T factor = T((1ull << ((std::numeric_limits<T>::digits + 1) / 2)) + 1);
  const auto c = O::mul(O::set1(factor), a);
  const auto hi = O::sub(c, O::sub(c, a));
  return {hi, O::sub(a, hi)};
}

/// p + e = a * b exactly (barring underflow).
template <class O, class T>
TOPOCOORDS_SIMD_INLINE Pair<O> two_prod(typename O::V a, typename O::V b) {
  const auto p = O::mul(a, b);
  if constexpr (O::fused) {
    return {p, O::fmsub(a, b, p)};
  } else {
    const Pair<O> as = split<O, T>(a), bs = split<O, T>(b);
    const auto e = O::add(
        O::add(O::add(O::sub(O::mul(as.hi, bs.hi), p), O::mul(as.hi, bs.lo)), O::mul(as.lo, bs.hi)),
        O::mul(as.lo, bs.lo));
    return {p, e};
  }
}

template <class O>
TOPOCOORDS_SIMD_INLINE Pair<O> add(const Pair<O>& x, const Pair<O>& y) {
  const Pair<O> s = two_sum<O>(x.hi, y.hi);
  return fast_two_sum<O>(s.hi, O::add(s.lo, O::add(x.lo, y.lo)));
}

template <class O>
TOPOCOORDS_SIMD_INLINE Pair<O> neg(const Pair<O>& x) {
  return {O::neg(x.hi), O::neg(x.lo)};
}

template <class O>
TOPOCOORDS_SIMD_INLINE Pair<O> sub(const Pair<O>& x, const Pair<O>& y) {
  return add<O>(x, neg<O>(y));
}

template <class O, class T>
TOPOCOORDS_SIMD_INLINE Pair<O> mul(const Pair<O>& x, const Pair<O>& y) {
  const Pair<O> p = two_prod<O, T>(x.hi, y.hi);
  const auto e = O::fmadd(x.lo, y.hi, O::fmadd(x.hi, y.lo, p.lo));
  return fast_two_sum<O>(p.hi, e);
}

/// x . y of two 3-vectors of pairs.
template <class O, class T>
TOPOCOORDS_SIMD_INLINE Pair<O> dot(const Pair<O>* x, const Pair<O>* y) {
  return add<O>(add<O>(mul<O, T>(x[0], y[0]), mul<O, T>(x[1], y[1])), mul<O, T>(x[2], y[2]));
}

/// sqrt(x) for x >= 0 (0 for x = 0): one Newton correction of the rounded root.
template <class O, class T>
TOPOCOORDS_SIMD_INLINE Pair<O> sqrt(const Pair<O>& x) {
  const auto zero = O::set1(T(0));
  const auto s = O::sqrt(x.hi);
  const Pair<O> p = two_prod<O, T>(s, s);
  const auto r = O::add(O::sub(O::sub(x.hi, p.hi), p.lo), x.lo);
  const auto pos = O::gt(s, zero);
  const auto corr = O::div(r, O::select(pos, O::add(s, s), O::set1(T(1))));
  return fast_two_sum<O>(s, O::select(pos, corr, zero));
}

}  // namespace dd
TOPOCOORDS_KERNEL_NAMESPACE_END

#endif  // per-pass guard
