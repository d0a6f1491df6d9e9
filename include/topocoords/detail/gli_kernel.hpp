// topocoords/detail/gli_kernel.hpp — the evaluation of segment_gli (gli.hpp): the scalar
// kernel of eq. (1) as the solid angle of the loop {g2(t) - g1(s)}, its closed-form gradient,
// the canonical ordering that makes T bit-identical under relabelling, and the 3-vector helpers
// it is written with. Not part of the public API; docs/math.md has the derivations.
//
// Everything is templated on the scalar S (float, double, long double, Eigen::AutoDiffScalar);
// no helper branches on anything but values, and every helper is exact for the special values
// the kernel relies on (a zero vector has norm exactly 0; scaling by a power of two is exact).
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <type_traits>

#include "topocoords/detail/numeric.hpp"
#include "topocoords/ensure.hpp"

namespace topocoords {

namespace detail {

// ----- 3-vector helpers -----


template <class S>
struct Vec3 {
  S x, y, z;
};

template <class S>
inline Vec3<S> operator+(const Vec3<S>& p, const Vec3<S>& q) {
  return {S(p.x + q.x), S(p.y + q.y), S(p.z + q.z)};
}
template <class S>
inline Vec3<S> operator-(const Vec3<S>& p, const Vec3<S>& q) {
  return {S(p.x - q.x), S(p.y - q.y), S(p.z - q.z)};
}
template <class S>
inline Vec3<S> operator*(const S& k, const Vec3<S>& p) {
  return {S(k * p.x), S(k * p.y), S(k * p.z)};
}
template <class S>
inline S dot(const Vec3<S>& p, const Vec3<S>& q) {
  return S(p.x * q.x + p.y * q.y + p.z * q.z);
}
template <class S>
inline Vec3<S> cross(const Vec3<S>& p, const Vec3<S>& q) {
  return {S(p.y * q.z - p.z * q.y), S(p.z * q.x - p.x * q.z), S(p.x * q.y - p.y * q.x)};
}
template <class S>
inline bool is_zero(const Vec3<S>& p) {
  return p.x == S(0) && p.y == S(0) && p.z == S(0);
}

template <class S>
inline S max_of(const S& p, const S& q) {
  return p < q ? q : p;
}
template <class S>
inline S abs_of(const S& p) {
  using std::abs;
  return S(abs(p));
}
template <class S>
inline S max_abs(const Vec3<S>& p) {
  return max_of(max_of(abs_of(p.x), abs_of(p.y)), abs_of(p.z));
}

/// Euclidean norm that neither overflows nor underflows in the squares:
/// |p| = m sqrt((p/m).(p/m)), m = max_i |p_i|. Exactly 0 for the zero vector.
template <class S>
inline S stable_norm(const Vec3<S>& p) {
  using std::sqrt;
  const S m = max_abs(p);
  if (!(m > S(0))) return m;  // 0, or NaN for NaN input
  const S inv = S(1) / m;
  const Vec3<S> w = inv * p;
  return S(m * sqrt(dot(w, w)));
}

/// sqrt(p^2 + q^2) without overflow/underflow; exact (= |p|) when q == 0.
template <class S>
inline S stable_hypot(const S& p, const S& q) {
  using std::sqrt;
  const S ap = abs_of(p);
  const S aq = abs_of(q);
  const S m = max_of(ap, aq);
  if (!(m > S(0))) return m;
  const S lo = ap < aq ? ap : aq;
  const S r = lo / m;
  return S(m * sqrt(S(1) + r * r));
}

/// A factor k > 0 with k * m in [1/2, 1) (up to the exponent range): a power of two for
/// floating-point S, so that multiplying by it is exact; 1/m for other scalars (AutoDiff), whose
/// uses in the kernel are scale invariant. m must be finite and > 0.
template <class S>
inline S prescale_factor(const S& m) {
  if constexpr (std::is_floating_point<S>::value) {
    int e = 0;
    static_cast<void>(std::frexp(m, &e));
    // Keep 2^-e a normal number: beyond that the inputs have more dynamic range than S holds.
    constexpr int lo = std::numeric_limits<S>::min_exponent + 2;
    constexpr int hi = std::numeric_limits<S>::max_exponent - 2;
    e = e < lo ? lo : (e > hi ? hi : e);
    return std::ldexp(S(1), -e);
  } else {
    return S(S(1) / m);
  }
}

/// True when a prescaled length (the pair's largest coordinate is about 1) is so small that its
/// reciprocal or a product of two such lengths would leave the exponent range: below
/// min()/epsilon() (about 1e-292 in double, 1e-31 in float). The kernel treats a corner that
/// short as a shared endpoint and an edge cross product that short as parallel segments; the GLI
/// of such a pair is decided by perturbations 1e-292 times smaller than the pair, i.e. it is
/// not determined by double input at all. For non-floating scalars (AutoDiff): exactly zero.
template <class S>
inline bool negligible_length(const S& len) {
  if constexpr (std::is_floating_point<S>::value) {
    return !(len >= std::numeric_limits<S>::min() / std::numeric_limits<S>::epsilon());
  } else {
    return !(len > S(0));
  }
}

/// A long double constant as S (explicit conversion; AutoDiff scalars go through double).
template <class S>
inline S constant(long double v) {
  if constexpr (std::is_floating_point<S>::value) {
    return static_cast<S>(v);
  } else {
    return S(static_cast<double>(v));
  }
}


// ----- the kernel -----

/// Classification of a segment pair before the formula is evaluated.
enum class GliCase {
  regular,     // the formula applies
  non_finite,  // an input coordinate is inf or NaN: value and gradient are NaN
  touching,    // the segments share an endpoint or touch exactly: T = 0, gradient 0 (see below)
};

/// The closed loop that the GLI integrates over: the parallelogram {g2(t) - g1(s)}, whose solid
/// angle seen from the origin is 4 pi T. Corners r_k in loop order (s, t) = (0,0), (1,0), (1,1),
/// (0,1), i.e. r0 = c-a, r1 = c-b, r2 = d-b, r3 = d-a, all multiplied by `scale` (a power of two
/// that brings the largest corner or edge coordinate into [1/2, 1); 1/max for AutoDiff).
template <class S>
struct GliLoop {
  GliCase kind = GliCase::regular;
  S scale = S(1);
  Vec3<S> e1{}, e2{};  // scale * (b - a), scale * (d - c)
  Vec3<S> r[4]{};      // scaled corners
  S len[4]{};          // |r_k|
  Vec3<S> u[4]{};      // r_k / |r_k|
  Vec3<S> v[4]{};      // u_k + u_{k+1}
  S p[4]{};            // |v_k|^2 / 2 = 1 + cos(angle between r_k and r_{k+1}), without cancellation
};

template <class S>
inline GliLoop<S> gli_loop(const S& ax, const S& ay, const S& az, const S& bx, const S& by,
                           const S& bz, const S& cx, const S& cy, const S& cz, const S& dx,
                           const S& dy, const S& dz) {
  GliLoop<S> L;
  const S coords[12] = {ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz};
  for (const S& x : coords) {
    if (!is_finite(x)) {
      L.kind = GliCase::non_finite;
      return L;
    }
  }
  const Vec3<S> A{ax, ay, az}, B{bx, by, bz}, C{cx, cy, cz}, D{dx, dy, dz};
  // Each corner and edge is one rounded difference of the inputs; a difference is exactly zero
  // iff the two points are equal, so shared endpoints are detected exactly.
  L.r[0] = C - A;
  L.r[1] = C - B;
  L.r[2] = D - B;
  L.r[3] = D - A;
  L.e1 = B - A;
  L.e2 = D - C;
  for (const Vec3<S>& rk : L.r) {
    if (is_zero(rk)) {
      L.kind = GliCase::touching;
      return L;
    }
  }
  S m = max_of(max_abs(L.e1), max_abs(L.e2));
  for (const Vec3<S>& rk : L.r) m = max_of(m, max_abs(rk));
  S pre = S(1);
  if (!is_finite(m)) {
    // A difference overflowed (finite inputs beyond half the largest value): halve first.
    const S half = S(0.5);
    const Vec3<S> hA = half * A, hB = half * B, hC = half * C, hD = half * D;
    L.r[0] = hC - hA;
    L.r[1] = hC - hB;
    L.r[2] = hD - hB;
    L.r[3] = hD - hA;
    L.e1 = hB - hA;
    L.e2 = hD - hC;
    m = max_of(max_abs(L.e1), max_abs(L.e2));
    for (const Vec3<S>& rk : L.r) m = max_of(m, max_abs(rk));
    pre = half;
  }
  const S factor = prescale_factor(m);
  for (Vec3<S>& rk : L.r) rk = factor * rk;
  L.e1 = factor * L.e1;
  L.e2 = factor * L.e2;
  L.scale = S(pre * factor);  // scaled coordinates per caller coordinate
  for (int k = 0; k < 4; ++k) {
    L.len[k] = stable_norm(L.r[k]);
    if (negligible_length(L.len[k])) {
      // An endpoint within ~1e-292 of the pair's extent of the other segment's endpoint: as
      // shared (its reciprocal would overflow; no double input determines T there).
      L.kind = GliCase::touching;
      return L;
    }
    const S inv = S(1) / L.len[k];
    L.u[k] = inv * L.r[k];
  }
  for (int k = 0; k < 4; ++k) {
    L.v[k] = L.u[k] + L.u[(k + 1) & 3];
    L.p[k] = S(dot(L.v[k], L.v[k]) / S(2));
    if (negligible_length(L.p[k])) {
      // r_k and r_{k+1} antiparallel to within ~1e-146 rad: the origin lies on an edge, i.e. an
      // endpoint of one segment lies on the other segment (touching; T jumps there).
      L.kind = GliCase::touching;
      return L;
    }
  }
  return L;
}

/// T from the loop: Omega/2 = sum over the fan triangles (apex A, r_k, r_{k+1}) of their
/// Van Oosterom–Strackee half solid angles, the apex being the foot of the perpendicular from
/// the origin to the parallelogram's plane, clamped to the parallelogram (docs/math.md).
template <class S>
inline S gli_value(const GliLoop<S>& L) {
  using std::atan2;
  if (L.kind == GliCase::non_finite) return std::numeric_limits<S>::quiet_NaN();
  if (L.kind == GliCase::touching) return S(0);
  const Vec3<S> n = cross(L.e1, L.e2);
  const S n_len = stable_norm(n);
  if (negligible_length(n_len)) return S(0);  // parallel or zero-length segment
  const S N = dot(L.r[0], n);        // (c-a).((b-a) x (d-c)), the shared VOS numerator (negated)
  if (N == S(0)) return S(0);        // coplanar
  const S inv_n = S(1) / n_len;
  const Vec3<S> nh = inv_n * n;
  const S h = S(N * inv_n);  // signed distance of the plane from the origin along n-hat
  // Foot of the perpendicular: r(s_F, t_F) = h n-hat, with r(s, t) = r0 - s e1 + t e2.
  const S sF = S(dot(cross(L.r[0], L.e2), nh) * inv_n);
  const S tF = S(dot(cross(L.r[0], L.e1), nh) * inv_n);
  const S sA = sF < S(0) ? S(0) : (sF > S(1) ? S(1) : sF);
  const S tA = tF < S(0) ? S(0) : (tF > S(1) ? S(1) : tF);
  // Apex vector r_A. Foot inside: r_A = h n-hat exactly, so its direction is exact however small
  // |h| is (the origin just above a crossing). Foot outside: the point (s_A, t_A) of the boundary,
  // from the nearest corner; r_A is then at least the origin's distance to the boundary, so its
  // absolute error (a few ulp of the corners) only matters where T is ill-conditioned anyway.
  const bool inside = sA == sF && tA == tF;
  Vec3<S> uA;
  S ch;  // r_A . n-hat / |r_A|
  if (inside) {
    ch = h > S(0) ? S(1) : S(-1);
    uA = ch * nh;
  } else {
    const bool s_hi = sA > S(0.5), t_hi = tA > S(0.5);
    const int k0 = s_hi ? (t_hi ? 2 : 1) : (t_hi ? 3 : 0);  // corner (s_hi, t_hi)
    const S ds = s_hi ? S(sA - S(1)) : sA;
    const S dt = t_hi ? S(tA - S(1)) : tA;
    const Vec3<S> rA = L.r[k0] - ds * L.e1 + dt * L.e2;
    const S rA_len = stable_norm(rA);
    if (!(rA_len > S(0))) return S(0);  // the origin on the boundary: the segments touch
    const S inv_rA = S(1) / rA_len;
    uA = inv_rA * rA;
    ch = S(h / rA_len);
  }
  // |r_A . (r_k x r_{k+1})| / (|r_A||r_k||r_{k+1}|) = |N| det_k / (|r_A||r_k||r_{k+1}|), where
  // det_k is the parametric double area of the fan triangle k: no cancellation.
  const S w = S(n_len * abs_of(ch));
  const S det[4] = {tA, S(S(1) - sA), S(S(1) - tA), sA};
  S re = S(1), im = S(0);
  for (int k = 0; k < 4; ++k) {
    if (det[k] == S(0)) continue;  // degenerate fan triangle (apex on edge k): contributes 0
    const int k1 = (k + 1) & 3;
    const S Dk = S(L.p[k] + dot(uA, L.v[k]));  // VOS denominator / (|r_A||r_k||r_{k+1}|)
    // Divide by the longer corner first: the quotient is at most the shorter corner's length
    // (the result is a triple product of unit vectors), so nothing overflows or underflows
    // where the product |r_k||r_{k+1}| of two short corners would.
    const bool k_longer = L.len[k] >= L.len[k1];
    const S len_hi = k_longer ? L.len[k] : L.len[k1];
    const S len_lo = k_longer ? L.len[k1] : L.len[k];
    // Mathematically Nk <= 1. Only where the value is ill-conditioned anyway (a corner within
    // rounding of the origin, the plane's distance then pure rounding) can the computed quotient
    // exceed it; the clamp keeps the product finite and |T| <= 1/2 there.
    const S Nk_raw = S(S(w * det[k] / len_hi) / len_lo);
    const S Nk = Nk_raw < S(1) ? Nk_raw : S(1);
    const S re2 = S(re * Dk - im * Nk);
    im = S(re * Nk + im * Dk);
    re = re2;
  }
  // All fan triangles have the orientation of the loop, so all terms have the sign -sign(N) and
  // |Omega/2| < pi: the argument of the product is the sum of the half solid angles.
  const S half_omega = S(atan2(abs_of(im), re));
  const S t = S(half_omega * constant<S>(0.159154943091895335768883763372514362L));  // 1/(2 pi)
  return N > S(0) ? S(-t) : t;
}

/// dT/d(a, b, c, d) from the loop. Deforming the loop by delta r changes its solid angle by the
/// boundary integral OInt delta r . (dr x r)/|r|^3; on the edge r_k -> r_{k+1} this integrates in
/// closed form to -c_k . (delta r_k / |r_k| + delta r_{k+1} / |r_{k+1}|) with
/// c_k = (u_k x u_{k+1}) / (1 + u_k.u_{k+1}) (docs/math.md), so
/// dT/dr_k = -(c_{k-1} + c_k) / (4 pi |r_k|).
template <class S>
inline void gli_gradient(const GliLoop<S>& L, S* out) {
  if (L.kind != GliCase::regular) {
    // non-finite: NaN. touching: T is identically 0 on the motions that keep the segments touching
    // (and jumps across them), so 0 is the derivative along those motions.
    const S fill = L.kind == GliCase::non_finite ? std::numeric_limits<S>::quiet_NaN() : S(0);
    for (int i = 0; i < 12; ++i) out[i] = fill;
    return;
  }
  // u_k x u_{k+1} = (r_k x E_k) / (|r_k||r_{k+1}|) with the exact edge vector E_k = r_{k+1} - r_k
  // (-e1, e2, e1, -e2): accurate also when r_k, r_{k+1} are nearly parallel (far pairs).
  const Vec3<S> edge[4] = {S(-1) * L.e1, L.e2, L.e1, S(-1) * L.e2};
  Vec3<S> c[4];
  for (int k = 0; k < 4; ++k) {
    // (r_k x E_k) / (|r_k||r_{k+1}| p_k) = (u_k x E_k) / (|r_{k+1}| p_k): one length in the
    // denominator, so two short corners cannot underflow it.
    const S inv = S(1) / (L.p[k] * L.len[(k + 1) & 3]);
    c[k] = inv * cross(L.u[k], edge[k]);
  }
  Vec3<S> g[4];  // dT/dr_k in the caller's units
  const S k4pi = constant<S>(0.0795774715459476678844418816862571810L);  // 1/(4 pi)
  for (int k = 0; k < 4; ++k) {
    const S f = S(-k4pi * L.scale / L.len[k]);
    g[k] = f * (c[(k + 3) & 3] + c[k]);
  }
  // r0 = c-a, r1 = c-b, r2 = d-b, r3 = d-a.
  const Vec3<S> ga = S(-1) * (g[0] + g[3]);
  const Vec3<S> gb = S(-1) * (g[1] + g[2]);
  const Vec3<S> gc = g[0] + g[1];
  const Vec3<S> gd = g[2] + g[3];
  const Vec3<S>* parts[4] = {&ga, &gb, &gc, &gd};
  for (int i = 0; i < 4; ++i) {
    out[3 * i + 0] = parts[i]->x;
    out[3 * i + 1] = parts[i]->y;
    out[3 * i + 2] = parts[i]->z;
  }
}

/// Lexicographic order of two points (x, then y, then z). False whenever a NaN is compared.
template <class S>
inline bool lex_less(const S* p, const S* q) {
  if (p[0] < q[0]) return true;
  if (q[0] < p[0]) return false;
  if (p[1] < q[1]) return true;
  if (q[1] < p[1]) return false;
  return p[2] < q[2];
}

/// The canonical representative of a segment pair under the symmetries of eq. (1): each segment
/// oriented so that its first point is the lexicographically smaller one (reversing a segment
/// flips the sign of T), then the segment with the smaller first point (then second point) put
/// first (swapping the segments leaves T unchanged). Evaluating the canonical pair makes
/// T(ab, cd) == T(cd, ab) and T(ba, cd) == -T(ab, cd) hold bit for bit, and the same input gives
/// the same bits whichever way round a caller passes it.
/// pt[k] is input point from[k] (0 = a, 1 = b, 2 = c, 3 = d); T(input) = sign * T(pt).
template <class S>
struct CanonicalPair {
  S pt[4][3];
  int from[4];
  bool negate;
};

template <class S>
inline CanonicalPair<S> canonical_pair(const S& ax, const S& ay, const S& az, const S& bx,
                                       const S& by, const S& bz, const S& cx, const S& cy,
                                       const S& cz, const S& dx, const S& dy, const S& dz) {
  const S in[4][3] = {{ax, ay, az}, {bx, by, bz}, {cx, cy, cz}, {dx, dy, dz}};
  int first[2] = {0, 2};
  int second[2] = {1, 3};
  bool negate = false;
  for (int k = 0; k < 2; ++k) {
    if (lex_less(in[second[k]], in[first[k]])) {
      const int t = first[k];
      first[k] = second[k];
      second[k] = t;
      negate = !negate;
    }
  }
  const bool swap_segments =
      lex_less(in[first[1]], in[first[0]]) ||
      (!lex_less(in[first[0]], in[first[1]]) && lex_less(in[second[1]], in[second[0]]));
  const int s0 = swap_segments ? 1 : 0;
  const int s1 = 1 - s0;
  CanonicalPair<S> out{};
  out.from[0] = first[s0];
  out.from[1] = second[s0];
  out.from[2] = first[s1];
  out.from[3] = second[s1];
  out.negate = negate;
  for (int k = 0; k < 4; ++k)
    for (int i = 0; i < 3; ++i) out.pt[k][i] = in[out.from[k]][i];
  return out;
}

template <class S>
inline GliLoop<S> gli_loop_of_canonical(const CanonicalPair<S>& p) {
  return gli_loop(p.pt[0][0], p.pt[0][1], p.pt[0][2], p.pt[1][0], p.pt[1][1], p.pt[1][2],
                  p.pt[2][0], p.pt[2][1], p.pt[2][2], p.pt[3][0], p.pt[3][1], p.pt[3][2]);
}

/// T of the input from T of its canonical pair (+0 for every exact zero, never -0).
template <class S>
inline S gli_value_of_canonical(const CanonicalPair<S>& p, const GliLoop<S>& L) {
  const S v = gli_value(L);
  return S((p.negate ? S(-v) : v) + S(0));
}

/// The input's gradient (d/da, d/db, d/dc, d/dd) from the canonical pair's.
template <class S>
inline void gli_gradient_of_canonical(const CanonicalPair<S>& p, const GliLoop<S>& L, S* out) {
  S g[12];
  gli_gradient(L, g);
  for (int k = 0; k < 4; ++k)
    for (int i = 0; i < 3; ++i) {
      const S v = g[3 * k + i];
      out[3 * p.from[k] + i] = S((p.negate ? S(-v) : v) + S(0));
    }
}

/// Scalar entry point on plain coordinates, for SIMD callers' per-lane fallback:
/// the GLI of segment (ax,ay,az)->(bx,by,bz) with segment (cx,cy,cz)->(dx,dy,dz), exactly as
/// topocoords::segment_gli (same value bit for bit, same exact zeros, NaN for non-finite input).
template <class S>
inline S segment_gli_components(const S& ax, const S& ay, const S& az, const S& bx, const S& by,
                                const S& bz, const S& cx, const S& cy, const S& cz, const S& dx,
                                const S& dy, const S& dz) {
  const CanonicalPair<S> p = canonical_pair(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz);
  return gli_value_of_canonical(p, gli_loop_of_canonical(p));
}

/// Gradient on plain coordinates: writes the 12 entries of topocoords::segment_gli_gradient
/// (d/da xyz, d/db, d/dc, d/dd) to out[0..11].
template <class S>
inline void segment_gli_gradient_components(const S& ax, const S& ay, const S& az, const S& bx,
                                            const S& by, const S& bz, const S& cx, const S& cy,
                                            const S& cz, const S& dx, const S& dy, const S& dz,
                                            S* out) {
  const CanonicalPair<S> p = canonical_pair(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz);
  gli_gradient_of_canonical(p, gli_loop_of_canonical(p), out);
}

template <class DA, class DB, class DC, class DD>
inline bool gli_check_shapes(const Eigen::MatrixBase<DA>& a, const Eigen::MatrixBase<DB>& b,
                             const Eigen::MatrixBase<DC>& c, const Eigen::MatrixBase<DD>& d) {
  const bool ok = a.size() == 3 && b.size() == 3 && c.size() == 3 && d.size() == 3;
  TOPOCOORDS_ENSURE(ok, "segment_gli: a, b, c, d must be 3-vectors");
  return ok;
}

template <class S, class DA, class DB, class DC, class DD>
inline CanonicalPair<S> canonical_pair_of(const Eigen::MatrixBase<DA>& a,
                                          const Eigen::MatrixBase<DB>& b,
                                          const Eigen::MatrixBase<DC>& c,
                                          const Eigen::MatrixBase<DD>& d) {
  return canonical_pair<S>(a(0), a(1), a(2), b(0), b(1), b(2), c(0), c(1), c(2), d(0), d(1), d(2));
}

template <class DA, class DB, class DC, class DD>
inline void gli_static_checks() {
  static_assert(std::is_same<typename DA::Scalar, typename DB::Scalar>::value &&
                    std::is_same<typename DA::Scalar, typename DC::Scalar>::value &&
                    std::is_same<typename DA::Scalar, typename DD::Scalar>::value,
                "segment_gli: a, b, c, d must have the same Scalar");
  static_assert((DA::SizeAtCompileTime == 3 || DA::SizeAtCompileTime == Eigen::Dynamic) &&
                    (DB::SizeAtCompileTime == 3 || DB::SizeAtCompileTime == Eigen::Dynamic) &&
                    (DC::SizeAtCompileTime == 3 || DC::SizeAtCompileTime == Eigen::Dynamic) &&
                    (DD::SizeAtCompileTime == 3 || DD::SizeAtCompileTime == Eigen::Dynamic),
                "segment_gli: a, b, c, d must be 3-vectors");
}

}  // namespace detail
}  // namespace topocoords
