// Tests for topocoords/distance.hpp: segment_distance against a brute-force oracle (nested
// ternary search in long double over the convex squared distance), special configurations with
// known answers, invariants (swap, reversal, rigid motion, scale), the box lower bound, the
// far-field GLI bound against segment_gli and writhe_matrix, bad input, other scalar types.
#include <catch2/catch.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <unsupported/Eigen/AutoDiff>

#include <cmath>
#include <limits>
#include <random>

#include "topocoords/distance.hpp"
#include "topocoords/gli.hpp"
#include "topocoords/writhe.hpp"

using topocoords::chain_box_distance;
using topocoords::chain_distance;
using topocoords::chain_length;
using topocoords::gli_far_bound;
using topocoords::segment_distance;
using V = Eigen::Vector3d;

namespace {
using VL = Eigen::Matrix<long double, 3, 1>;

// min over t in [0, 1] of |x - (b0 + t db)|^2 by ternary search (convex in t).
long double min_over_t(const VL& x, const VL& b0, const VL& db) {
  long double lo = 0, hi = 1;
  for (int it = 0; it < 100; ++it) {
    const long double m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
    if ((x - b0 - m1 * db).squaredNorm() < (x - b0 - m2 * db).squaredNorm())
      hi = m2;
    else
      lo = m1;
  }
  return (x - b0 - (lo + hi) / 2 * db).squaredNorm();
}

// Oracle: min over s of min over t (both convex; the min over t of a jointly convex function is
// convex in s).
double oracle_distance(const V& a0, const V& a1, const V& b0, const V& b1) {
  const VL A0 = a0.cast<long double>(), DA = (a1 - a0).cast<long double>();
  const VL B0 = b0.cast<long double>(), DB = (b1 - b0).cast<long double>();
  long double lo = 0, hi = 1;
  for (int it = 0; it < 100; ++it) {
    const long double m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
    if (min_over_t(A0 + m1 * DA, B0, DB) < min_over_t(A0 + m2 * DA, B0, DB))
      hi = m2;
    else
      lo = m1;
  }
  return static_cast<double>(std::sqrt(min_over_t(A0 + (lo + hi) / 2 * DA, B0, DB)));
}

V random_point(std::mt19937_64& rng, double scale) {
  std::normal_distribution<double> g(0, scale);
  return V(g(rng), g(rng), g(rng));
}
}  // namespace

TEST_CASE("segment_distance: matches a brute-force oracle on random and near-degenerate pairs", "[distance]") {
  std::mt19937_64 rng(20261213);
  std::uniform_real_distribution<double> u(0, 1);
  double worst = 0;
  for (int trial = 0; trial < 1500; ++trial) {
    V a0 = random_point(rng, 1), a1 = random_point(rng, 1), b0 = random_point(rng, 1), b1;
    switch (trial % 5) {
      case 0: b1 = random_point(rng, 1); break;
      case 1: b1 = b0 + (a1 - a0) * (0.5 + u(rng)) + 1e-9 * random_point(rng, 1); break;  // near parallel
      case 2: b1 = b0 + (a1 - a0) * (u(rng) - 1.5); break;                               // antiparallel
      case 3: b0 = a0 + u(rng) * (a1 - a0) + 1e-6 * random_point(rng, 1); b1 = random_point(rng, 1); break;
      default: b1 = b0 + 1e-12 * random_point(rng, 1); break;                           // tiny segment
    }
    const double d = segment_distance(a0, a1, b0, b1);
    const double ref = oracle_distance(a0, a1, b0, b1);
    const double scale = std::max({a0.norm(), a1.norm(), b0.norm(), b1.norm(), 1.0});
    // The oracle locates the minimiser to (2/3)^100 ~ 2.5e-18 in each parameter, so its squared
    // distance is exact to long double rounding; the squared distance is then exact to
    // long double rounding, so 8 eps * scale bounds both sides' error (sqrt of a rounding of the
    // squared distance where d ~ 0 costs sqrt(eps) scale: compare squares there).
    CAPTURE(trial, d, ref);
    const double err = std::abs(d * d - ref * ref) / (scale * scale);
    worst = std::max(worst, err);
    CHECK(err <= 64 * std::numeric_limits<double>::epsilon());
  }
  CAPTURE(worst);
  CHECK(worst > 0);  // the comparison is not vacuous
}

TEST_CASE("segment_distance: configurations with known distances", "[distance]") {
  const V o(0, 0, 0), x(1, 0, 0), y(0, 1, 0), z(0, 0, 1);
  CHECK(segment_distance(o, x, V(0.5, -1, 1), V(0.5, 1, 1)) == Approx(1).epsilon(1e-15));  // skew, interior
  CHECK(segment_distance(o, x, V(0.5, -1, 0), V(0.5, 1, 0)) == 0);                         // crossing
  CHECK(segment_distance(o, x, x, V(1, 1, 0)) == 0);                                       // shared endpoint
  CHECK(segment_distance(o, x, V(0.25, 0.5, 0), V(2, 0.5, 0)) == Approx(0.5).epsilon(1e-15));  // parallel, overlap
  CHECK(segment_distance(o, x, V(3, 0, 0), V(5, 0, 0)) == Approx(2).epsilon(1e-15));     // collinear, apart
  CHECK(segment_distance(o, x, V(5, 0, 0), V(3, 0, 0)) == Approx(2).epsilon(1e-15));
  CHECK(segment_distance(o, o, z, z) == Approx(1).epsilon(1e-15));                         // two points
  CHECK(segment_distance(o, x, V(2, 1, 0), V(2, 1, 0)) == Approx(std::sqrt(2.0)).epsilon(1e-15));  // point to end
  CHECK(segment_distance(y, y, o, x) == Approx(1).epsilon(1e-15));                         // point to interior
  CHECK(segment_distance(o, x, o, x) == 0);                                                // identical
}

TEST_CASE("segment_distance: swap, reversal, rigid motion and scale invariance", "[distance]") {
  std::mt19937_64 rng(7);
  const double eps = std::numeric_limits<double>::epsilon();
  for (int trial = 0; trial < 500; ++trial) {
    const V a0 = random_point(rng, 1), a1 = random_point(rng, 1), b0 = random_point(rng, 1),
            b1 = random_point(rng, 1);
    const double d = segment_distance(a0, a1, b0, b1);
    CAPTURE(trial, d);
    const double tol = 64 * eps * 4;
    CHECK(std::abs(segment_distance(b0, b1, a0, a1) - d) <= tol);
    CHECK(std::abs(segment_distance(a1, a0, b0, b1) - d) <= tol);
    CHECK(std::abs(segment_distance(a0, a1, b1, b0) - d) <= tol);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3 + trial, random_point(rng, 1).normalized()).toRotationMatrix();
    const V t = random_point(rng, 3);
    CHECK(std::abs(segment_distance(V(R * a0 + t), V(R * a1 + t), V(R * b0 + t), V(R * b1 + t)) - d) <= tol * 8);
    for (double s : {1e-100, 1e-20, 1e20, 1e100}) {
      CHECK(std::abs(segment_distance(V(s * a0), V(s * a1), V(s * b0), V(s * b1)) / s - d) <= tol);
    }
  }
}

TEST_CASE("segment_distance and chain distances: bad input", "[distance][bad-input]") {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  const V o(0, 0, 0), x(1, 0, 0);
  CHECK(std::isnan(segment_distance(V(nan, 0, 0), x, o, x)));
  CHECK(std::isnan(segment_distance(o, x, o, V(0, inf, 0))));
  CHECK(std::isnan(segment_distance(o, x, V(0, 0, -inf), V(0, 0, 5))));
  Eigen::Matrix3Xd P(3, 3), Q(3, 2);
  P << 0, 1, 2, 0, 0, 0, 0, 0, 0;
  Q << 0, 1, 1, 1, 0, 0;
  CHECK(chain_distance(P, Q) == Approx(1).epsilon(1e-15));
  Q(2, 1) = nan;
  CHECK(std::isnan(chain_distance(P, Q)));
  CHECK(std::isnan(chain_box_distance(P, Q)));
  // chains of zero points: a precondition failure (the test main installs a throwing handler)
  Eigen::Matrix3Xd empty(3, 0);
  CHECK_THROWS(chain_distance(P, empty));
  CHECK_THROWS(chain_box_distance(empty, P));
}

TEST_CASE("chain_distance: one-point chains, box lower bound, brute force over segments", "[distance]") {
  std::mt19937_64 rng(99);
  for (int trial = 0; trial < 100; ++trial) {
    const int n1 = 1 + static_cast<int>(rng() % 8), n2 = 1 + static_cast<int>(rng() % 8);
    Eigen::Matrix3Xd P(3, n1), Q(3, n2);
    for (int i = 0; i < n1; ++i) P.col(i) = random_point(rng, 1);
    const V shift = random_point(rng, 3);
    for (int j = 0; j < n2; ++j) Q.col(j) = random_point(rng, 1) + shift;
    const double d = chain_distance(P, Q);
    double ref = std::numeric_limits<double>::infinity();
    for (int i = 0; i < std::max(n1 - 1, 1); ++i) {
      for (int j = 0; j < std::max(n2 - 1, 1); ++j) {
        ref = std::min(ref, oracle_distance(P.col(i), P.col(std::min(i + 1, n1 - 1)), Q.col(j),
                                            Q.col(std::min(j + 1, n2 - 1))));
      }
    }
    CAPTURE(trial, n1, n2, d, ref);
    CHECK(std::abs(d - ref) <= 1e-7 * std::max(1.0, ref) + 1e-7);
    CHECK(chain_box_distance(P, Q) <= d * (1 + 1e-15));
    if (n1 == 1 && n2 == 1) CHECK(d == Approx((P.col(0) - Q.col(0)).norm()).epsilon(1e-15));
  }
}

TEST_CASE("gli_far_bound bounds |GLI| of segments and |w| of chains at a distance", "[distance]") {
  std::mt19937_64 rng(4);
  int tight = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const V a0 = random_point(rng, 1), a1 = random_point(rng, 1);
    const V b0 = random_point(rng, 1), b1 = random_point(rng, 1);
    const double d = segment_distance(a0, a1, b0, b1);
    if (d < 1e-3) continue;
    const double T = topocoords::segment_gli(a0, a1, b0, b1);
    const double bound = gli_far_bound((a1 - a0).norm(), (b1 - b0).norm(), d);
    CAPTURE(trial, T, bound, d);
    CHECK(std::abs(T) <= bound * (1 + 1e-12));
    if (std::abs(T) > 0.25 * bound) ++tight;
  }
  CHECK(tight > 0);  // the bound is within a factor 4 somewhere: not vacuous
  // chains: total writhe of two helices' pieces far apart
  for (double sep : {2.0, 5.0, 20.0}) {
    Eigen::Matrix3Xd P(3, 9), Q(3, 9);
    for (int i = 0; i < 9; ++i) {
      P.col(i) = V(std::cos(0.7 * i), std::sin(0.7 * i), 0.2 * i);
      Q.col(i) = V(sep + 0.3 * std::sin(1.1 * i), 0.2 * i, std::cos(0.9 * i));
    }
    const double D = chain_distance(P, Q);
    const double w = topocoords::writhe_matrix(P, Q).sum();
    CAPTURE(sep, D, w);
    CHECK(std::abs(w) <= gli_far_bound(chain_length(P), chain_length(Q), D));
  }
  CHECK(gli_far_bound(1.0, 1.0, 0.0) == std::numeric_limits<double>::infinity());
}

TEST_CASE("segment_distance: float, long double and AutoDiff", "[distance][scalar]") {
  const Eigen::Vector3f fo(0, 0, 0), fx(1, 0, 0);
  CHECK(segment_distance(fo, fx, Eigen::Vector3f(0.5f, -1, 2), Eigen::Vector3f(0.5f, 1, 2)) ==
        Approx(2.0f).epsilon(1e-6));
  using VLd = Eigen::Matrix<long double, 3, 1>;
  CHECK(std::abs(segment_distance(VLd(0, 0, 0), VLd(1, 0, 0), VLd(0.5L, -1, 2), VLd(0.5L, 1, 2)) - 2.0L) <=
        4 * std::numeric_limits<long double>::epsilon());
  // d/dh of the distance of a skew pair separated by h along z is 1, and along x (the first
  // segment's direction, interior closest point) it is 0.
  using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;
  using VA = Eigen::Matrix<AD, 3, 1>;
  const AD h(2.0, 2, 0), sx(0.25, 2, 1);
  const VA a0(AD(0), AD(0), AD(0)), a1(AD(1), AD(0), AD(0));
  const VA b0(sx + 0.25, AD(-1), h), b1(sx + 0.25, AD(1), h);
  const AD d = segment_distance(a0, a1, b0, b1);
  CHECK(d.value() == Approx(2.0));
  CHECK(d.derivatives()(0) == Approx(1.0));
  CHECK(std::abs(d.derivatives()(1)) <= 1e-15);
  const AD nan_in(std::numeric_limits<double>::quiet_NaN(), 2, 0);
  CHECK(std::isnan(segment_distance(VA(nan_in, AD(0), AD(0)), a1, b0, b1).value()));
}

TEST_CASE("segment_closest_points: the points realise the distance, defined choices where not unique", "[distance]") {
  std::mt19937_64 rng(21);
  for (int k = 0; k < 2000; ++k) {
    const V a0 = random_point(rng, 1), a1 = random_point(rng, 1);
    const V b0 = random_point(rng, 1), b1 = random_point(rng, 1);
    const auto cp = topocoords::segment_closest_points(a0, a1, b0, b1);
    CAPTURE(k);
    REQUIRE(cp.s >= 0);
    REQUIRE(cp.s <= 1);
    REQUIRE(cp.t >= 0);
    REQUIRE(cp.t <= 1);
    const double realised = ((a0 + cp.s * (a1 - a0)) - (b0 + cp.t * (b1 - b0))).norm();
    CHECK(std::abs(realised - cp.distance) <= 1e-12);
    CHECK(cp.distance == segment_distance(a0, a1, b0, b1));
    CHECK(std::abs(cp.distance - oracle_distance(a0, a1, b0, b1)) <= 1e-12);
  }
  // parallel, overlapping on [0.5, 1] of the first: the midpoint of the overlap
  const auto par = topocoords::segment_closest_points(V(0, 0, 0), V(2, 0, 0), V(1, 1, 0), V(3, 1, 0));
  CHECK(par.s == Approx(0.75));
  CHECK(par.t == Approx(0.25));
  CHECK(par.distance == Approx(1.0));
  // crossing: unique point, distance 0
  const auto x = topocoords::segment_closest_points(V(-1, 0, 0), V(1, 0, 0), V(0, -1, 0), V(0, 1, 0));
  CHECK(x.distance == 0);
  CHECK(x.s == Approx(0.5));
  CHECK(x.t == Approx(0.5));
  // non-finite input: NaN
  const auto bad = topocoords::segment_closest_points(V(std::nan(""), 0, 0), V(1, 0, 0), V(0, 0, 0), V(0, 1, 0));
  CHECK(std::isnan(bad.distance));
}

namespace {
// The distance of two moving chains at tau (points interpolated linearly), by chain_distance.
double distance_at(const Eigen::Matrix3Xd& P0, const Eigen::Matrix3Xd& P1, const Eigen::Matrix3Xd& Q0,
                   const Eigen::Matrix3Xd& Q1, double tau) {
  return chain_distance(Eigen::Matrix3Xd(P0 + tau * (P1 - P0)), Eigen::Matrix3Xd(Q0 + tau * (Q1 - Q0)));
}
}  // namespace

TEST_CASE("swept_contact: certified lower bound against dense sampling, known crossings, pruning", "[distance][swept]") {
  // A segment sweeping through another: minimum 0 at the crossing time.
  Eigen::Matrix3Xd P0(3, 2), Q0(3, 2), Q1(3, 2);
  P0 << -1, 1, 0, 0, 0, 0;
  Q0 << 0.2, 0.2, -1, -1, -1, 1;  // x = 0.2, y = -1, z in [-1, 1]
  Q1 = Q0;
  Q1.row(1).setConstant(3);  // y = 3: crosses y = 0 at tau = 0.25
  const auto cross = topocoords::swept_contact(P0, P0, Q0, Q1);
  CHECK(cross.min_distance <= 1e-9);
  CHECK(cross.lower_bound <= cross.min_distance);
  CHECK(cross.time == Approx(0.25).margin(1e-6));
  CHECK(cross.contact);
  // The same sweep beside the segment's end: it never gets closer than 0.5 (x = 1.5).
  Q0.row(0).setConstant(1.5);
  Q1.row(0).setConstant(1.5);
  const auto miss = topocoords::swept_contact(P0, P0, Q0, Q1, 0.4);
  CHECK(miss.min_distance == Approx(0.5).epsilon(1e-4));
  CHECK(miss.lower_bound <= 0.5 + 1e-12);
  CHECK(miss.lower_bound >= 0.5 * (1 - 2e-3));
  CHECK_FALSE(miss.contact);
  CHECK(topocoords::swept_contact(P0, P0, Q0, Q1, 0.6).contact);  // within a radius of 0.6
  // Random chains moving randomly: lower_bound <= every sampled distance, and the sampled
  // minimum minus the Lipschitz slack of the sampling step is <= lower_bound + tolerance.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0, 1);
  int close_calls = 0;
  for (int k = 0; k < 60; ++k) {
    const int n1 = 2 + k % 5, n2 = 2 + (k / 5) % 4;
    Eigen::Matrix3Xd A0(3, n1), A1(3, n1), B0(3, n2), B1(3, n2);
    for (int i = 0; i < n1; ++i) {
      A0.col(i) = V(0.3 * i, g(rng) * 0.2, g(rng) * 0.2);
      A1.col(i) = A0.col(i) + V(g(rng), g(rng), g(rng)) * 0.3;
    }
    for (int i = 0; i < n2; ++i) {
      B0.col(i) = V(g(rng) * 0.2, 0.3 * i - 0.3, 0.4 + g(rng) * 0.2);
      B1.col(i) = B0.col(i) + V(g(rng), g(rng), g(rng)) * 0.3;
    }
    const auto r = topocoords::swept_contact(A0, A1, B0, B1);
    double sampled = std::numeric_limits<double>::infinity();
    const int samples = 4000;
    for (int s = 0; s <= samples; ++s) sampled = std::min(sampled, distance_at(A0, A1, B0, B1, double(s) / samples));
    double speed = 0;
    for (int i = 0; i < n1; ++i) speed = std::max(speed, (A1.col(i) - A0.col(i)).norm());
    double speed_b = 0;
    for (int i = 0; i < n2; ++i) speed_b = std::max(speed_b, (B1.col(i) - B0.col(i)).norm());
    speed += speed_b;
    CAPTURE(k, r.min_distance, r.lower_bound, sampled);
    CHECK(r.lower_bound <= sampled + 1e-12);                         // certified: never above the truth
    CHECK(r.min_distance >= sampled - speed / samples - 1e-12);       // attained: sampling cannot beat it by more
    CHECK(r.min_distance - r.lower_bound <= 1e-3 * r.min_distance + 1e-9);
    CHECK(std::abs(distance_at(A0, A1, B0, B1, r.time) - r.min_distance) <= 1e-12);
    if (r.min_distance < 0.05) ++close_calls;
  }
  CHECK(close_calls > 0);  // some sweeps come close: the test covers near contacts
  // Points (chains of one point) and bad input.
  Eigen::Matrix3Xd p0(3, 1), p1(3, 1);
  p0 << 0, 1, 0;
  p1 << 0, -1, 0;
  const auto point = topocoords::swept_contact(p0, p1, P0, P0);
  CHECK(point.min_distance <= 1e-9);
  Eigen::Matrix3Xd bad = P0;
  bad(0, 0) = std::numeric_limits<double>::quiet_NaN();
  const auto nan = topocoords::swept_contact(bad, P0, P0, P0);
  CHECK(std::isnan(nan.min_distance));
  CHECK(nan.contact);
}
