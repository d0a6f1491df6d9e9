// Tests for topocoords/gli.hpp: segment_gli, the Gauss linking integral of two segments (eq. (1)).
//
// Oracles: the two-triangle Van Oosterom–Strackee form in __float128 (oracles/gli_reference.hpp)
// and direct adaptive quadrature of eq. (1) (oracles/gauss_quadrature.hpp); closed polygons whose
// linking numbers are known (Hopf link, (2, 2k) torus links) and an open chain through a ring
// with a closed-form value. Each accuracy situation of docs/math.md is one TEST_CASE; each
// reports its measured maximum error with WARN.
#include <catch2/catch.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <unsupported/Eigen/AutoDiff>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <utility>

#include "oracles/gauss_quadrature.hpp"
#include "oracles/gli_reference.hpp"
#include "topocoords/gli.hpp"

namespace {

using topocoords::segment_gli;
using topocoords::test::SegmentPair;
using V = Eigen::Vector3d;

constexpr double kEps = std::numeric_limits<double>::epsilon();
// The accuracy bar of docs/math.md: 4e-15 = 18 eps for double.
constexpr double kBar = 4e-15;

std::string describe(const SegmentPair& p) {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "a=(%.17g, %.17g, %.17g) b=(%.17g, %.17g, %.17g) c=(%.17g, %.17g, %.17g) "
                "d=(%.17g, %.17g, %.17g)",
                p.a.x(), p.a.y(), p.a.z(), p.b.x(), p.b.y(), p.b.z(), p.c.x(), p.c.y(), p.c.z(),
                p.d.x(), p.d.y(), p.d.z());
  return buf;
}

double gli(const SegmentPair& p) { return segment_gli(p.a, p.b, p.c, p.d); }
double ref(const SegmentPair& p) { return topocoords::test::reference_gli(p.a, p.b, p.c, p.d); }

/// Componentwise condition number of T with respect to its 12 input coordinates,
/// sum_i |dT/dx_i| |x_i|, from the reference gradient: an input error of one unit roundoff per
/// coordinate moves T by up to (eps/2) times this.
double input_condition(const SegmentPair& p) {
  const Eigen::Matrix<double, 12, 1> g =
      topocoords::test::reference_gli_gradient(p.a, p.b, p.c, p.d);
  double s = 0;
  for (int i = 0; i < 3; ++i) {
    s += std::abs(g(i) * p.a(i)) + std::abs(g(3 + i) * p.b(i)) + std::abs(g(6 + i) * p.c(i)) +
         std::abs(g(9 + i) * p.d(i));
  }
  return s;
}

/// Runs `n` pairs from `make` and checks |T - reference| <= tol; returns the max error.
template <class Make>
double sweep_absolute(int n, double tol, Make make) {
  double worst = 0;
  for (int i = 0; i < n; ++i) {
    const SegmentPair p = make(i);
    const double t = gli(p), r = ref(p);
    const double err = std::abs(t - r);
    if (!(err <= tol)) {
      CAPTURE(i, describe(p), t, r, err, tol);
      CHECK(err <= tol);
    }
    worst = err > worst ? err : worst;
  }
  CHECK(worst <= tol);
  return worst;
}

std::string fmt(const char* what, double v) {
  char buf[200];
  std::snprintf(buf, sizeof buf, "%s: %.3g", what, v);
  return buf;
}

double log_uniform(std::mt19937_64& rng, double lo_exp, double hi_exp) {
  return std::pow(10.0, topocoords::test::uniform(rng, lo_exp, hi_exp));
}

/// Closed polygon of `n` points sampled from curve(u), u in [0, 2 pi); the last point repeats the
/// first (exactly).
template <class Curve>
Eigen::Matrix3Xd closed_polygon(int n, Curve curve) {
  Eigen::Matrix3Xd P(3, n + 1);
  for (int i = 0; i < n; ++i) P.col(i) = curve(2.0 * M_PI * i / n);
  P.col(n) = P.col(0);
  return P;
}

/// Sum of segment_gli over all segment pairs of two polylines (3 x N each), in long double.
double polyline_gli(const Eigen::Matrix3Xd& P, const Eigen::Matrix3Xd& Q) {
  long double s = 0;
  for (Eigen::Index i = 0; i + 1 < P.cols(); ++i) {
    for (Eigen::Index j = 0; j + 1 < Q.cols(); ++j) {
      s += segment_gli(P.col(i), P.col(i + 1), Q.col(j), Q.col(j + 1));
    }
  }
  return static_cast<double>(s);
}

Eigen::Matrix3d random_rotation(std::mt19937_64& rng) {
  const Eigen::Vector4d q(
      topocoords::test::uniform(rng, -1, 1), topocoords::test::uniform(rng, -1, 1),
      topocoords::test::uniform(rng, -1, 1), topocoords::test::uniform(rng, -1, 1));
  return Eigen::Quaterniond(q.normalized()).toRotationMatrix();
}

void near_touching_sweep(const char* name, std::uint64_t seed, int n, bool same, bool opposite,
                         bool centre) {
  std::mt19937_64 rng(seed);
  const double worst = sweep_absolute(n, kBar, [&](int) {
    const double gap = (rng() & 1 ? 1.0 : -1.0) * log_uniform(rng, -12, -2);
    double s = topocoords::test::uniform(rng, 0.15, 0.85);
    double t = topocoords::test::uniform(rng, 0.15, 0.85);
    if (same) t = s;
    if (opposite) t = 1 - s;
    if (centre) s = t = 0.5;
    return topocoords::test::near_touching_pair(rng, gap, s, t);
  });
  WARN(fmt(name, worst));
}

}  // namespace

TEST_CASE("gli: the reference oracle computes in quad precision", "[gli][oracle]") {
  using topocoords::test::RefReal;
  namespace ref = topocoords::test;
  REQUIRE(ref::kReferenceIsQuad);  // the tolerances below assume a 113-bit reference
  const RefReal tol = 8 * ref::ref_epsilon();
  auto close = [&](RefReal x, RefReal y) { return (x - y < 0 ? y - x : x - y) <= tol; };
  const RefReal pi = ref::ref_pi();
  const RefReal s2 = ref::ref_sqrt(2), s3 = ref::ref_sqrt(3);
  CHECK(close(s2 * s2, 2));
  CHECK(close(s3 * s3, 3));
  CHECK(close(ref::ref_atan2(1, 1), pi / 4));
  CHECK(close(ref::ref_atan2(1, s3), pi / 6));
  CHECK(close(ref::ref_atan2(s3, -1), 2 * pi / 3));
  CHECK(close(ref::ref_atan2(s2 - 1, 1), pi / 8));
  CHECK(close(ref::ref_atan2(-1, -s3), -5 * pi / 6));
  CHECK(static_cast<double>(pi) == M_PI);
#if defined(__SIZEOF_FLOAT128__)
  // The portable sqrt/atan2 (used without libquadmath) against the same identities, and against
  // libquadmath when both exist.
  std::mt19937_64 rng(1);
  for (int i = 0; i < 2000; ++i) {
    const RefReal y = static_cast<RefReal>(ref::uniform(rng, -2, 2)) / 3;
    const RefReal x = static_cast<RefReal>(ref::uniform(rng, -2, 2)) / 7;
    const RefReal t = ref::portable::atan2(y, x);
    CHECK(close(t, ref::ref_atan2(y, x)));
    const RefReal q = ref::portable::sqrt(x * x + y * y);
    CHECK(close(q / ref::ref_sqrt(x * x + y * y), 1));
  }
  CHECK(close(ref::portable::atan2(1, s3), pi / 6));
  CHECK(close(ref::portable::atan2(-(s2 - 1), -1), -7 * pi / 8));
#endif
}

TEST_CASE("gli: generic pairs agree with the quad reference to 4e-15", "[gli][accuracy]") {
  std::mt19937_64 rng(1001);
  const double worst =
      sweep_absolute(3000, kBar, [&](int) { return topocoords::test::random_generic_pair(rng); });
  WARN(fmt("generic pairs, max |T - ref|", worst));
}

TEST_CASE("gli: generic pairs agree with direct quadrature of eq. (1) to 1e-10", "[gli][oracle]") {
  std::mt19937_64 rng(1002);
  double worst = 0, worst_ref = 0;
  for (int i = 0; i < 60; ++i) {
    const SegmentPair p = topocoords::test::random_generic_pair(rng, 0.1);
    const double q = topocoords::test::quadrature_gli(p.a, p.b, p.c, p.d);
    const double t = gli(p);
    CAPTURE(i, describe(p), t, q);
    CHECK(std::abs(t - q) <= 1e-10);
    worst = std::max(worst, std::abs(t - q));
    worst_ref = std::max(worst_ref, std::abs(ref(p) - q));
  }
  WARN(fmt("generic pairs, max |T - quadrature|", worst));
  // The two oracles agree with each other too (sign and 1/(4 pi) of eq. (1)).
  CHECK(worst_ref <= 1e-10);
}

TEST_CASE("gli: nearly touching, crossing inside both segments", "[gli][accuracy]") {
  near_touching_sweep("near touching (random s, t), max error", 1101, 2000, false, false, false);
}
TEST_CASE("gli: nearly touching, crossing at s = t", "[gli][accuracy]") {
  near_touching_sweep("near touching (s = t), max error", 1102, 2000, true, false, false);
}
TEST_CASE("gli: nearly touching, crossing at s = 1 - t", "[gli][accuracy]") {
  near_touching_sweep("near touching (s = 1 - t), max error", 1103, 2000, false, true, false);
}
TEST_CASE("gli: nearly touching, crossing at s = t = 1/2", "[gli][accuracy]") {
  near_touching_sweep("near touching (s = t = 1/2), max error", 1104, 2000, false, false, true);
}

TEST_CASE("gli: nearly touching pairs approach +-1/2 with the side of the crossing",
          "[gli][accuracy]") {
  std::mt19937_64 rng(1105);
  for (int i = 0; i < 200; ++i) {
    const double gap = 1e-12;
    const SegmentPair p = topocoords::test::near_touching_pair(rng, gap, 0.5, 0.5);
    SegmentPair q = p;
    const V nh = (p.b - p.a).cross(p.d - p.c).normalized();
    q.c -= 2 * gap * nh;
    q.d -= 2 * gap * nh;
    CAPTURE(describe(p));
    CHECK(std::abs(std::abs(gli(p)) - 0.5) < 1e-11);
    CHECK(gli(p) * gli(q) < 0);  // crossing the other segment flips the sign
    // eq. (1): T < 0 when (c - a) . ((b - a) x (d - c)) > 0.
    CHECK((gli(p) < 0) == ((p.c - p.a).dot((p.b - p.a).cross(p.d - p.c)) > 0));
  }
}

TEST_CASE("gli: nearly coplanar pairs (offsets 1e-14 .. 1e-4)", "[gli][accuracy]") {
  std::mt19937_64 rng(1201);
  const double worst = sweep_absolute(3000, kBar, [&](int) {
    return topocoords::test::nearly_coplanar_pair(rng, log_uniform(rng, -14, -4));
  });
  WARN(fmt("nearly coplanar, max error", worst));
}

TEST_CASE("gli: parallel pairs", "[gli][accuracy][exact]") {
  std::mt19937_64 rng(1301);
  // Exactly parallel as represented (integer direction, integer multiple): exactly 0.
  std::uniform_int_distribution<int> digit(-9, 9);
  for (int i = 0; i < 500; ++i) {
    const V e(digit(rng), digit(rng), digit(rng));
    if (e.squaredNorm() == 0) continue;
    const int k = digit(rng);
    const V a = topocoords::test::random_point(rng);
    const V c = topocoords::test::random_point(rng, 3.0);
    // Differences of these doubles are exact multiples of e when a, c are multiples of 2^-4.
    const V a4 = (a * 16).array().round() / 16, c4 = (c * 16).array().round() / 16;
    CAPTURE(i, e.transpose(), k, a4.transpose(), c4.transpose());
    CHECK(segment_gli(a4, V(a4 + e), c4, V(c4 + double(k) * e)) == 0.0);
  }
  // Parallel up to the rounding of the inputs (d - c = lambda (b - a) rounded): against the
  // reference, lines at least 0.1 apart.
  const double worst = sweep_absolute(2000, kBar, [&](int) {
    for (;;) {
      const V a = topocoords::test::random_point(rng);
      const V u = topocoords::test::random_unit(rng);
      const V off =
          topocoords::test::orthogonal_unit(u, rng) * topocoords::test::uniform(rng, 0.1, 1.0);
      const double l1 = topocoords::test::uniform(rng, 0.2, 2.0);
      const double l2 = topocoords::test::uniform(rng, -2.0, 2.0);
      const double s0 = topocoords::test::uniform(rng, -1.0, 1.0);
      SegmentPair p{a, a + l1 * u, a + off + s0 * u, a + off + (s0 + l2) * u};
      if (std::abs(l2) > 0.2) return p;
    }
  });
  WARN(fmt("parallel (rounded), max error", worst));
}

TEST_CASE("gli: far pairs (distance/length up to 1e5) are relatively accurate", "[gli][accuracy]") {
  std::mt19937_64 rng(1401);
  double worst = 0, worst_abs = 0;
  for (int i = 0; i < 2000; ++i) {
    const SegmentPair p = topocoords::test::far_pair(rng, log_uniform(rng, 0.5, 5));
    const double t = gli(p), r = ref(p);
    // The relative condition of T is ~1 unless the pair is nearly coplanar as seen at its
    // distance; cond/|T| measures it (inputs are ~distance in size, so a unit roundoff in them is
    // ~1e-11 absolute at 1e5).
    const double rel_cond = input_condition(p) / std::abs(r);
    const double tol = 1e-12 + 8 * kEps * rel_cond;
    const double rel = std::abs(t - r) / std::abs(r);
    if (!(rel <= tol)) {
      CAPTURE(i, describe(p), t, r, rel, rel_cond);
      CHECK(rel <= tol);
    }
    if (rel_cond < 1e3) worst = std::max(worst, rel);
    worst_abs = std::max(worst_abs, std::abs(t - r));
  }
  CHECK(worst <= 1e-12);
  CHECK(worst_abs <= kBar);
  WARN(fmt("far pairs, max relative error (relative condition < 1e3)", worst));
}

TEST_CASE("gli: tiny segments next to unit ones", "[gli][accuracy]") {
  std::mt19937_64 rng(1501);
  double worst_abs = 0, worst_rel = 0;
  for (int i = 0; i < 2000; ++i) {
    // A segment of length 1e-9 at distance >= 0.05 from a unit segment.
    SegmentPair p = topocoords::test::random_generic_pair(rng, 0.05);
    p.b = p.a + 1e-9 * topocoords::test::random_unit(rng);
    if (topocoords::test::endpoint_clearance(p) < 0.05) continue;
    if (i & 1) {
      std::swap(p.a, p.c);
      std::swap(p.b, p.d);
    }
    const double t = gli(p), r = ref(p);
    const double rel = std::abs(t - r) / std::abs(r);
    CAPTURE(i, describe(p), t, r);
    CHECK(std::abs(t - r) <= kBar);
    // T ~ 1e-9 |Biot-Savart field| here; smaller only by near-coplanarity. Relative accuracy is
    // checked where |T| >= 1e-12 (b - a is exact, so the tiny segment keeps its direction).
    if (std::abs(r) >= 1e-12) {
      CHECK(rel <= 1e-12);
      worst_rel = std::max(worst_rel, rel);
    }
    worst_abs = std::max(worst_abs, std::abs(t - r));
  }
  WARN(fmt("tiny segments, max abs error", worst_abs));
  WARN(fmt("tiny segments, max relative error (|T| >= 1e-12)", worst_rel));
  CHECK(worst_rel <= 1e-12);
}

TEST_CASE("gli: tiny segments within their own length of a unit one (condition-bound)",
          "[gli][accuracy][conditioning]") {
  // Here T is O(1) and its endpoints sit ~1e-9 from the unit segment, so a unit roundoff in the
  // O(1) coordinates moves T by ~1e-16/1e-9: the error is bounded by the input condition.
  std::mt19937_64 rng(1502);
  double worst_ratio = 0;
  for (int i = 0; i < 500; ++i) {
    const V a = topocoords::test::random_point(rng);
    const V u = topocoords::test::random_unit(rng);
    const V b = a + u;
    const V x =
        a + topocoords::test::uniform(rng, 0.2, 0.8) * u +
        1e-9 * topocoords::test::uniform(rng, 0.5, 2.0) * topocoords::test::orthogonal_unit(u, rng);
    const V c = x - 0.5e-9 * topocoords::test::random_unit(rng);
    const V d = x + 0.5e-9 * topocoords::test::random_unit(rng);
    const SegmentPair p{a, b, c, d};
    const double t = gli(p), r = ref(p);
    const double cond = input_condition(p);
    const double tol = kBar + 4 * kEps * cond;
    CAPTURE(i, describe(p), t, r, cond);
    CHECK(std::abs(t - r) <= tol);
    worst_ratio = std::max(worst_ratio, std::abs(t - r) / (kEps * cond));
  }
  WARN(fmt("tiny segment near a unit one, max error / (eps * input condition)", worst_ratio));
}

TEST_CASE("gli: an endpoint nearly touching the other segment is condition-bound",
          "[gli][accuracy][conditioning]") {
  // Inherent: T changes by O(1) when the endpoint passes the other segment, so its sensitivity
  // is ~length/gap. The error stays within a small multiple of eps times the input condition.
  std::mt19937_64 rng(1601);
  double worst_ratio = 0, worst_abs = 0;
  for (int i = 0; i < 1000; ++i) {
    const double gap = (rng() & 1 ? 1.0 : -1.0) * log_uniform(rng, -12, -2);
    const double s = topocoords::test::uniform(rng, 0.15, 0.85);
    SegmentPair p = topocoords::test::near_touching_pair(rng, gap, s, 0.0);
    // endpoint c near the interior of a->b; variants with the other endpoints
    switch (i % 4) {
      case 1:
        std::swap(p.c, p.d);
        break;
      case 2:
        std::swap(p.a, p.c);
        std::swap(p.b, p.d);
        break;
      case 3:
        std::swap(p.a, p.d);
        std::swap(p.b, p.c);
        break;
      default:
        break;
    }
    const double t = gli(p), r = ref(p);
    const double cond = input_condition(p);
    const double tol = kBar + 16 * kEps * cond;
    CAPTURE(i, describe(p), t, r, cond);
    CHECK(std::abs(t - r) <= tol);
    worst_ratio = std::max(worst_ratio, std::abs(t - r) / (kEps * cond));
    worst_abs = std::max(worst_abs, std::abs(t - r));
  }
  WARN(fmt("endpoint near touch, max error / (eps * input condition)", worst_ratio));
  WARN(fmt("endpoint near touch, max abs error (gaps 1e-12 .. 1e-2)", worst_abs));
}

TEST_CASE("gli: uniform scaling 1e-150 .. 1e150 leaves T unchanged", "[gli][invariance]") {
  std::mt19937_64 rng(1701);
  double worst = 0;
  for (int i = 0; i < 1000; ++i) {
    const SegmentPair p =
        i % 2 ? topocoords::test::random_generic_pair(rng)
              : topocoords::test::near_touching_pair(rng, log_uniform(rng, -12, -2), 0.5, 0.5);
    const double t = gli(p);
    const double k = log_uniform(rng, -150, 150);
    const SegmentPair q{k * p.a, k * p.b, k * p.c, k * p.d};
    const double tq = gli(q);
    CAPTURE(i, describe(p), k, t, tq);
    CHECK(std::abs(tq - t) <= kBar);
    CHECK(std::abs(tq - ref(q)) <= kBar);
    worst = std::max(worst, std::abs(tq - t));
    // A power of two scales the inputs exactly: the result is bit-identical.
    const int e = static_cast<int>(topocoords::test::uniform(rng, -480, 480));
    const SegmentPair q2{std::ldexp(1.0, e) * p.a, std::ldexp(1.0, e) * p.b,
                         std::ldexp(1.0, e) * p.c, std::ldexp(1.0, e) * p.d};
    CHECK(gli(q2) == t);
  }
  WARN(fmt("scaled by 1e-150 .. 1e150, max |T(k x) - T(x)|", worst));
}

TEST_CASE("gli: finite inputs anywhere in the double range", "[gli][invariance]") {
  // Up to the largest doubles, where the differences of the inputs overflow (the kernel then
  // halves first), and down to 1e-305; subnormal inputs have lost bits but stay finite and < 1/2.
  auto pair_at = [](double H) {
    return SegmentPair{V(-H, 0, 0), V(H, 0, 0), V(0.1 * H, -H, 0.3 * H), V(0.2 * H, H, 0.1 * H)};
  };
  const double t1 = gli(pair_at(1.0));
  REQUIRE(std::abs(t1 - ref(pair_at(1.0))) <= kBar);
  for (double H : {1e-305, 1e-300, 1e-150, 1e150, 1e300, 1e307, 8e307, 1.5e308}) {
    CAPTURE(H);
    CHECK(std::abs(gli(pair_at(H)) - t1) <= kBar);
  }
  for (double H : {1e-310, 4e-320}) {
    CAPTURE(H);
    CHECK(std::abs(gli(pair_at(H))) < 0.5);
  }
  // Overflowing differences with a shared endpoint are still an exact zero.
  CHECK(segment_gli(V(-1.5e308, 0, 0), V(1.5e308, 0, 0), V(1.5e308, 0, 0), V(0, 1.5e308, 1)) ==
        0.0);
}

TEST_CASE("gli: swapping, reversing, mirroring and rigid motions", "[gli][invariance]") {
  std::mt19937_64 rng(1801);
  for (int i = 0; i < 1000; ++i) {
    const SegmentPair p =
        i % 3 ? topocoords::test::random_generic_pair(rng)
              : topocoords::test::near_touching_pair(rng, log_uniform(rng, -12, -2),
                                                     topocoords::test::uniform(rng, 0.2, 0.8),
                                                     topocoords::test::uniform(rng, 0.2, 0.8));
    const double t = gli(p);
    CAPTURE(i, describe(p), t);
    CHECK(std::abs(segment_gli(p.c, p.d, p.a, p.b) - t) <= kBar);  // swap the segments
    CHECK(std::abs(segment_gli(p.b, p.a, p.c, p.d) + t) <= kBar);  // reverse a->b
    CHECK(std::abs(segment_gli(p.a, p.b, p.d, p.c) + t) <= kBar);  // reverse c->d
    CHECK(std::abs(segment_gli(p.b, p.a, p.d, p.c) - t) <= kBar);  // reverse both
    const Eigen::Vector3d m(-1, 1, 1);
    CHECK(std::abs(segment_gli(V(m.cwiseProduct(p.a)), V(m.cwiseProduct(p.b)),
                               V(m.cwiseProduct(p.c)), V(m.cwiseProduct(p.d))) +
                   t) <= kBar);  // mirror x -> -x
    const Eigen::Matrix3d R = random_rotation(rng);
    const V shift = topocoords::test::random_point(rng);
    const V ra = R * p.a + shift, rb = R * p.b + shift, rc = R * p.c + shift, rd = R * p.d + shift;
    CHECK(std::abs(segment_gli(ra, rb, rc, rd) - t) <= kBar);
    CHECK(std::abs(segment_gli(ra, rb, rc, rd) - topocoords::test::reference_gli(ra, rb, rc, rd)) <=
          kBar);
  }
}

TEST_CASE("gli: the pair symmetries hold bit for bit (canonical evaluation order)",
          "[gli][invariance][determinism]") {
  // segment_gli evaluates a canonical ordering of the pair, so swapping the segments and
  // reversing either one give exactly the same bits (with the sign flipped for a reversal), also
  // where the value is ill-conditioned (an endpoint touching the other segment). The gradient
  // is permuted and negated in the same way.
  std::mt19937_64 rng(4242);
  for (int i = 0; i < 3000; ++i) {
    SegmentPair p = i % 2 ? topocoords::test::random_generic_pair(rng)
                          : topocoords::test::near_touching_pair(
                                rng, log_uniform(rng, -14, -1), topocoords::test::uniform(rng, 0, 1),
                                topocoords::test::uniform(rng, 0, 1));
    if (i % 7 == 0) p.c = p.b + 1e-13 * topocoords::test::random_point(rng);  // near-shared endpoint
    if (i % 11 == 0) p.d = p.a;                                                // shared endpoint
    CAPTURE(i, describe(p));
    const double t = gli(p);
    CHECK(segment_gli(p.c, p.d, p.a, p.b) == t);
    CHECK(segment_gli(p.b, p.a, p.c, p.d) == -t);
    CHECK(segment_gli(p.a, p.b, p.d, p.c) == -t);
    CHECK(segment_gli(p.d, p.c, p.b, p.a) == t);
    CHECK(!std::signbit(t == 0 ? t : 1.0));  // exact zeros are +0
    const Eigen::Matrix<double, 12, 1> g = topocoords::segment_gli_gradient(p.a, p.b, p.c, p.d);
    const Eigen::Matrix<double, 12, 1> gs = topocoords::segment_gli_gradient(p.c, p.d, p.a, p.b);
    const Eigen::Matrix<double, 12, 1> gr = topocoords::segment_gli_gradient(p.b, p.a, p.c, p.d);
    CHECK(gs.head<6>() == g.tail<6>());
    CHECK(gs.tail<6>() == g.head<6>());
    CHECK(gr.segment<3>(0) == -g.segment<3>(3));
    CHECK(gr.segment<3>(3) == -g.segment<3>(0));
    CHECK(gr.tail<6>() == -g.tail<6>());
    // Same input, same bits, run to run.
    CHECK(gli(p) == t);
  }
}

TEST_CASE("gli: exactly 0 for shared endpoints, zero length, coincident points", "[gli][exact]") {
  std::mt19937_64 rng(1901);
  for (int i = 0; i < 1000; ++i) {
    const V p = topocoords::test::random_point(rng), q = topocoords::test::random_point(rng),
            r = topocoords::test::random_point(rng), s = topocoords::test::random_point(rng);
    CAPTURE(i, p.transpose(), q.transpose(), r.transpose(), s.transpose());
    CHECK(segment_gli(p, q, p, r) == 0.0);  // a == c
    CHECK(segment_gli(p, q, r, p) == 0.0);  // a == d
    CHECK(segment_gli(q, p, p, r) == 0.0);  // b == c (adjacent segments of a chain)
    CHECK(segment_gli(q, p, r, p) == 0.0);  // b == d
    CHECK(segment_gli(p, p, r, s) == 0.0);  // zero-length a->b
    CHECK(segment_gli(p, q, r, r) == 0.0);  // zero-length c->d
    CHECK(segment_gli(p, p, p, p) == 0.0);
    CHECK(segment_gli(p, q, p, q) == 0.0);  // the same segment twice
    CHECK(segment_gli(p, q, q, p) == 0.0);
  }
}

TEST_CASE("gli: exactly 0 for exactly coplanar and exactly touching pairs", "[gli][exact]") {
  std::mt19937_64 rng(1902);
  std::uniform_int_distribution<int> small(-20, 20), coef(-30, 30);
  int crossing = 0;
  for (int i = 0; i < 2000; ++i) {
    // Points o + i u + j v with integer o, u, v: exactly coplanar and exactly representable.
    const V o(small(rng), small(rng), small(rng)), u(small(rng), small(rng), small(rng)),
        v(small(rng), small(rng), small(rng));
    if (u.cross(v).squaredNorm() == 0) continue;
    auto pt = [&]() {
      const int x = coef(rng);
      const int y = coef(rng);
      return V(o + double(x) * u + double(y) * v);
    };
    const V a = pt(), b = pt(), c = pt(), d = pt();
    CAPTURE(i, a.transpose(), b.transpose(), c.transpose(), d.transpose());
    CHECK(segment_gli(a, b, c, d) == 0.0);
    // Lifting d off the plane a little makes the pair crossing (|T| near 1/2) or not (T small):
    // the exact zero above is the value on the plane itself, between the two sides.
    const V lift = u.cross(v).normalized() * 1e-9;
    if (std::abs(segment_gli(a, b, V(c + lift), V(d + lift))) > 0.25) ++crossing;
    // c exactly at the midpoint of a->b (even coordinates): touching.
    const V a2 = 2 * a, b2 = 2 * b, m = (a2 + b2) / 2;
    CHECK(segment_gli(a2, b2, m, V(2 * d + V(1, 2, 3))) == 0.0);
  }
  CHECK(crossing > 100);  // the exactly coplanar sample contains crossing pairs
}

TEST_CASE("gli: NaN for infinite or NaN input, in any coordinate", "[gli][nan]") {
  const double bad[3] = {std::numeric_limits<double>::infinity(),
                         -std::numeric_limits<double>::infinity(),
                         std::numeric_limits<double>::quiet_NaN()};
  const SegmentPair base{V(0, 0, 0), V(1, 0, 0), V(0.5, -0.5, 0.25), V(0.5, 0.5, 0.3)};
  REQUIRE(std::isfinite(gli(base)));
  for (int k = 0; k < 12; ++k) {
    for (double x : bad) {
      SegmentPair p = base;
      V* pts[4] = {&p.a, &p.b, &p.c, &p.d};
      (*pts[k / 3])(k % 3) = x;
      CAPTURE(k, x);
      CHECK(std::isnan(gli(p)));
    }
  }
  // Also when the rest would be an exact zero (shared endpoint).
  CHECK(std::isnan(segment_gli(V(0, 0, 0), V(1, 0, 0), V(0, 0, 0),
                               V(std::numeric_limits<double>::infinity(), 0, 0))));
  CHECK(std::isnan(segment_gli(V(0, 0, 0), V(0, 0, 0), V(0, 0, 0),
                               V(std::numeric_limits<double>::quiet_NaN(), 0, 0))));
}

TEST_CASE("gli: Hopf link of two polygonal circles sums to +-1", "[gli][linking]") {
  // Circle 1 counter-clockwise in the xy-plane; circle 2 in the xz-plane through circle 1's
  // centre. Passing through circle 1's disk in +z (circle 1's right-hand normal): +1.
  for (int n : {16, 100, 400}) {
    const Eigen::Matrix3Xd P =
        closed_polygon(n, [](double u) { return V(std::cos(u), std::sin(u), 0); });
    const Eigen::Matrix3Xd Qup =
        closed_polygon(n, [](double v) { return V(1 + std::cos(v), 0, -std::sin(v)); });
    const Eigen::Matrix3Xd Qdown =
        closed_polygon(n, [](double v) { return V(1 + std::cos(v), 0, std::sin(v)); });
    CAPTURE(n);
    CHECK(std::abs(polyline_gli(P, Qup) - 1) <= 1e-12);
    CHECK(std::abs(polyline_gli(P, Qdown) + 1) <= 1e-12);
    CHECK(std::abs(polyline_gli(Qup, P) - 1) <= 1e-12);  // symmetric
  }
}

TEST_CASE("gli: (2, 2k) torus links have linking number k", "[gli][linking]") {
  // Components (phi, psi) = (u, -k u) and (u, -k u + pi) on the torus
  // ((R + r cos psi) cos phi, (R + r cos psi) sin phi, r sin psi): the positive torus link
  // (k = 1 is the positive Hopf link); psi = +k u is its mirror image, with linking number -k.
  const double R = 2, r = 0.7;
  for (int k = 1; k <= 4; ++k) {
    const int n = 60 * k;
    auto component = [&](double offset, double handedness) {
      return closed_polygon(n, [&](double u) {
        const double psi = handedness * k * u + offset;
        return V((R + r * std::cos(psi)) * std::cos(u), (R + r * std::cos(psi)) * std::sin(u),
                 r * std::sin(psi));
      });
    };
    const double lk = polyline_gli(component(0, -1), component(M_PI, -1));
    const double lk_mirror = polyline_gli(component(0, 1), component(M_PI, 1));
    CAPTURE(k, lk, lk_mirror);
    CHECK(std::abs(lk - k) <= 1e-12);
    CHECK(std::abs(lk_mirror + k) <= 1e-12);
  }
}

TEST_CASE("gli: a straight chain on the axis of a ring", "[gli][linking]") {
  // Chain (0,0,-L) -> (0,0,L) in m segments, ring: regular n-gon of circumradius 1 in the
  // xy-plane, counter-clockwise. The exact value for the n-gon (Biot–Savart on its axis) is
  // (n/pi) atan(L tan(pi/n) / sqrt(1 + L^2)) -> L / sqrt(1 + L^2) for the circle.
  for (double L : {0.3, 1.0, 5.0}) {
    double previous_gap = 1;
    for (int n : {8, 32, 128, 512}) {
      const Eigen::Matrix3Xd ring =
          closed_polygon(n, [](double u) { return V(std::cos(u), std::sin(u), 0); });
      const int m = 7;
      Eigen::Matrix3Xd chain(3, m + 1);
      for (int i = 0; i <= m; ++i) chain.col(i) = V(0, 0, -L + 2 * L * i / m);
      const double lk = polyline_gli(chain, ring);
      const double exact_polygon =
          n / M_PI * std::atan(L * std::tan(M_PI / n) / std::sqrt(1 + L * L));
      const double circle = L / std::sqrt(1 + L * L);
      CAPTURE(L, n, lk, exact_polygon, circle);
      CHECK(std::abs(lk - exact_polygon) <= 1e-13);
      const double gap = std::abs(lk - circle);
      CHECK(gap <= std::pow(M_PI / n, 2));  // sampling error O(1/n^2)
      CHECK(gap < previous_gap);
      previous_gap = gap;
    }
  }
}

TEST_CASE("gli: float and long double, tolerances scaled to their epsilon", "[gli][types]") {
  std::mt19937_64 rng(2001);
  // The double bar is 18 eps; the same multiple of each type's epsilon.
  const double bar_f = 18.0 * std::numeric_limits<float>::epsilon();
  const long double bar_ld = 18.0L * std::numeric_limits<long double>::epsilon();
  double worst_f = 0;
  long double worst_ld = 0;
  for (int i = 0; i < 1000; ++i) {
    // Near-touching gaps down to 1e-5 for float (its unit roundoff is 6e-8), 1e-15 for long
    // double.
    const bool generic = i % 2 == 0;
    const SegmentPair pf =
        generic ? topocoords::test::random_generic_pair(rng)
                : topocoords::test::near_touching_pair(rng, log_uniform(rng, -5, -1), 0.5, 0.5);
    const Eigen::Vector3f af = pf.a.cast<float>(), bf = pf.b.cast<float>(), cf = pf.c.cast<float>(),
                          df = pf.d.cast<float>();
    const float tf = segment_gli(af, bf, cf, df);
    const double rf = topocoords::test::reference_gli(af, bf, cf, df);
    CAPTURE(i, describe(pf), tf, rf);
    CHECK(std::abs(double(tf) - rf) <= bar_f);
    worst_f = std::max(worst_f, std::abs(double(tf) - rf));

    const SegmentPair pl =
        generic ? topocoords::test::random_generic_pair(rng)
                : topocoords::test::near_touching_pair(rng, log_uniform(rng, -15, -1), 0.5, 0.5);
    using V3l = Eigen::Matrix<long double, 3, 1>;
    // Put bits below double precision into the inputs.
    auto jitter = [&](const V& x) {
      V3l y = x.cast<long double>();
      for (int j = 0; j < 3; ++j)
        y(j) += static_cast<long double>(topocoords::test::uniform(rng, -1, 1)) * 1e-17L;
      return y;
    };
    const V3l al = jitter(pl.a), bl = jitter(pl.b), cl = jitter(pl.c), dl = jitter(pl.d);
    const long double tl = segment_gli(al, bl, cl, dl);
    const long double rl = topocoords::test::reference_gli(al, bl, cl, dl);
    CHECK(std::abs(tl - rl) <= bar_ld);
    worst_ld = std::max(worst_ld, std::abs(tl - rl));
  }
  WARN(fmt("float, max error", worst_f));
  WARN(fmt("long double, max error", static_cast<double>(worst_ld)));
  // Exact zeros and NaN hold for the other types too.
  const Eigen::Vector3f p(0.1f, 0.2f, 0.3f), q(1, 0, 0), r(0, 1, 0.5f);
  CHECK(segment_gli(p, q, q, r) == 0.0f);
  CHECK(std::isnan(
      segment_gli(p, q, r, Eigen::Vector3f(std::numeric_limits<float>::infinity(), 0, 0))));
  // Scaling by 1e-30 .. 1e30 in float.
  for (int i = 0; i < 200; ++i) {
    const SegmentPair p2 = topocoords::test::random_generic_pair(rng);
    const float k = static_cast<float>(log_uniform(rng, -30, 30));
    const Eigen::Vector3f a = p2.a.cast<float>(), b = p2.b.cast<float>(), c = p2.c.cast<float>(),
                          d = p2.d.cast<float>();
    const Eigen::Vector3f ka = k * a, kb = k * b, kc = k * c, kd = k * d;
    CHECK(std::abs(double(segment_gli(ka, kb, kc, kd)) -
                   topocoords::test::reference_gli(ka, kb, kc, kd)) <= bar_f);
  }
}

TEST_CASE("gli: AutoDiff instantiation gives the same value", "[gli][types]") {
  using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;
  using VAD = Eigen::Matrix<AD, 3, 1>;
  std::mt19937_64 rng(2101);
  for (int i = 0; i < 200; ++i) {
    const SegmentPair p =
        i % 2 ? topocoords::test::random_generic_pair(rng)
              : topocoords::test::near_touching_pair(rng, log_uniform(rng, -12, -2), 0.5, 0.5);
    VAD a, b, c, d;
    for (int j = 0; j < 3; ++j) {
      a(j) = AD(p.a(j), 12, j);
      b(j) = AD(p.b(j), 12, 3 + j);
      c(j) = AD(p.c(j), 12, 6 + j);
      d(j) = AD(p.d(j), 12, 9 + j);
    }
    const AD t = segment_gli(a, b, c, d);
    CAPTURE(i, describe(p));
    CHECK(std::abs(t.value() - ref(p)) <= kBar);
    REQUIRE(t.derivatives().size() == 12);
  }
}

TEST_CASE("gli: Eigen expressions as arguments, the component entry point", "[gli][api]") {
  Eigen::Matrix<double, 3, 4> P;
  P << 0, 1, 0.3, 0.4, 0, 0.1, -1, 1, 0, 0.2, 0.5, 0.45;
  const double t = segment_gli(P.col(0), P.col(1), P.col(2), P.col(3));
  CHECK(t == segment_gli(V(P.col(0)), V(P.col(1)), V(P.col(2)), V(P.col(3))));
  const Eigen::RowVector3d ra = P.col(0).transpose();
  CHECK(t == segment_gli(ra, P.col(1).transpose(), P.col(2), 1.0 * P.col(3)));
  CHECK(t == topocoords::detail::segment_gli_components(P(0, 0), P(1, 0), P(2, 0), P(0, 1), P(1, 1),
                                                        P(2, 1), P(0, 2), P(1, 2), P(2, 2), P(0, 3),
                                                        P(1, 3), P(2, 3)));
  const double r =
      topocoords::test::reference_gli(V(P.col(0)), V(P.col(1)), V(P.col(2)), V(P.col(3)));
  CHECK(std::abs(t - r) <= kBar);
  CHECK(std::abs(t) < 0.5);
}

TEST_CASE("gli: wrong shapes are a precondition failure", "[gli][ensure]") {
  // (Filled element-wise: gcc 12 -march=native warns falsely on Vector3d -> VectorXd copies.)
  Eigen::VectorXd ok(3), other(3), bad(2);
  ok << 1, 2, 3;
  other << 0, 1, 0;
  bad << 1, 2;
  CHECK_THROWS_AS(segment_gli(ok, bad, ok, ok), topocoords::EnsureFailure);
  CHECK_THROWS_AS(topocoords::segment_gli_gradient(ok, ok, ok, bad), topocoords::EnsureFailure);
  CHECK_THROWS_AS(topocoords::segment_gli_with_gradient(bad, ok, ok, ok),
                  topocoords::EnsureFailure);
  CHECK_NOTHROW(segment_gli(ok, other, ok, ok));
  // A handler that returns: the functions answer NaN instead of reading out of bounds.
  const auto previous =
      topocoords::set_ensure_handler([](const char*, const char*, const char*, int) {});
  CHECK(std::isnan(segment_gli(ok, bad, ok, ok)));
  CHECK(topocoords::segment_gli_gradient(ok, ok, ok, bad).array().isNaN().all());
  CHECK(std::isnan(topocoords::segment_gli_with_gradient(bad, ok, ok, ok).value));
  topocoords::set_ensure_handler(previous);
}
