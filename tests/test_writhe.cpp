// Tests for topocoords/writhe.hpp: writhe matrices against the scalar kernel (segment_gli) and
// the __float128 reference entry by entry, on every kind of pair; self-writhe structure; linking
// numbers and writhe invariants; bad input.
// gcc 12 with -march=native (AVX-512) reports a false -Wmaybe-uninitialized inside Eigen's
// packet reductions (_mm512_undefined_pd), used here by maxCoeff() in checks.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <unsupported/Eigen/AutoDiff>

#include <atomic>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <thread>
#include <vector>

#include "oracles/gli_reference.hpp"
#include "support/counting_new.hpp"
#include "support/test_counts.hpp"
#include "topocoords/detail/parallel.hpp"
#include "topocoords/kernel_target.hpp"
#include "topocoords/parallel.hpp"
#include "topocoords/writhe.hpp"

namespace {

using topocoords::segment_gli;
using topocoords::self_writhe_matrix;
using topocoords::writhe_matrix;
using Mat3X = Eigen::Matrix3Xd;

constexpr double kPi = 3.14159265358979323846;
constexpr double kEps = std::numeric_limits<double>::epsilon();
// The accuracy bar of the kernels in double (absolute), about 18 eps.
constexpr double kBar = 4e-15;
// Comparisons with the reference: its own error is ~1e-30 with __float128, but with the
// long double fallback (no libquadmath, e.g. clang) up to ~1e-17 at gaps of 1e-12.
constexpr double kRefBar = topocoords::test::kReferenceIsQuad ? kBar : 4 * kBar;

/// Reflected random walk of n steps in [-1, 1]^3 (chain-like input).
Mat3X random_walk(std::mt19937_64& rng, int n, double step) {
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(-1, 1);
  Mat3X P(3, n + 1);
  P.col(0) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
  for (int k = 1; k <= n; ++k) {
    Eigen::Vector3d q = P.col(k - 1) + step * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
    for (int c = 0; c < 3; ++c) {
      if (q(c) > 1) {
        q(c) = 2 - q(c);
      }
      if (q(c) < -1) {
        q(c) = -2 - q(c);
      }
    }
    P.col(k) = q;
  }
  return P;
}

/// Independent uniform points in [-1, 1]^3: long segments, dense crossings, many ill-conditioned
/// pairs (exercises the scalar recompute path of the batched kernel).
Mat3X random_points(std::mt19937_64& rng, int n_points) {
  std::uniform_real_distribution<double> ud(-1, 1);
  Mat3X P(3, n_points);
  for (int k = 0; k < n_points; ++k) {
    P.col(k) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
  }
  return P;
}

double reference(const Mat3X& P1, Eigen::Index i, const Mat3X& P2, Eigen::Index j) {
  return static_cast<double>(topocoords::test::reference_gli_ref(
      Eigen::Vector3d(P1.col(i)), Eigen::Vector3d(P1.col(i + 1)), Eigen::Vector3d(P2.col(j)),
      Eigen::Vector3d(P2.col(j + 1))));
}

struct Errors {
  double vs_ref = 0;   // max |T - reference|
  double vs_gli = 0;   // max |T - segment_gli|
  double rel_ref = 0;  // max |T - reference| / |reference|
};

/// Compares writhe_matrix(P1, P2) entry by entry; reports the worst entries through CAPTURE.
template <class DT>
Errors compare_entries(const Mat3X& P1, const Mat3X& P2, const Eigen::MatrixBase<DT>& T) {
  Errors e;
  REQUIRE(T.rows() == P1.cols() - 1);
  REQUIRE(T.cols() == P2.cols() - 1);
  for (Eigen::Index j = 0; j < T.cols(); ++j) {
    for (Eigen::Index i = 0; i < T.rows(); ++i) {
      const double g = segment_gli(P1.col(i), P1.col(i + 1), P2.col(j), P2.col(j + 1));
      const double r = reference(P1, i, P2, j);
      const double t = T(i, j);
      e.vs_ref = std::max(e.vs_ref, std::abs(t - r));
      e.vs_gli = std::max(e.vs_gli, std::abs(t - g));
      if (r != 0) {
        e.rel_ref = std::max(e.rel_ref, std::abs(t - r) / std::abs(r));
      }
      if (g == 0.0) {
        // Exact zeros of the scalar kernel (shared / coincident points, coplanar, parallel) are
        // exact or near-exact zeros here.
        CAPTURE(i, j, t);
        CHECK(std::abs(t) <= 16 * kEps);
      }
    }
  }
  return e;
}

/// Chain 2 built so that its segment j crosses segment i of chain 1 at parameters (s, t) with a
/// perpendicular gap `gap` (relative to the segment lengths, about 0.3).
void make_crossing(std::mt19937_64& rng, Mat3X& P1, Mat3X& P2, int i, int j, double s, double t,
                   double gap) {
  std::uniform_real_distribution<double> ud(-1, 1);
  const Eigen::Vector3d a = P1.col(i), b = P1.col(i + 1);
  const Eigen::Vector3d pt = a + s * (b - a);
  Eigen::Vector3d dir(ud(rng), ud(rng), ud(rng));
  dir = 0.3 * dir.normalized();
  const Eigen::Vector3d nrm = (b - a).cross(dir).normalized();
  const Eigen::Vector3d c = pt + gap * nrm - t * dir;
  const Eigen::Vector3d shift = c - P2.col(j);
  P2.col(j) += shift;
  P2.col(j + 1) = c + dir;
}

/// Smallest distance from an endpoint of one segment to the other segment.
double endpoint_distance(const Mat3X& P1, const Mat3X& P2) {
  auto point_segment = [](const Eigen::Vector3d& x, const Eigen::Vector3d& p,
                          const Eigen::Vector3d& q) {
    const Eigen::Vector3d e = q - p;
    double t = e.squaredNorm() > 0 ? (x - p).dot(e) / e.squaredNorm() : 0.0;
    t = std::min(1.0, std::max(0.0, t));
    return (x - (p + t * e)).norm();
  };
  const Eigen::Vector3d a = P1.col(0), b = P1.col(1), c = P2.col(0), d = P2.col(1);
  return std::min(std::min(point_segment(a, c, d), point_segment(b, c, d)),
                  std::min(point_segment(c, a, b), point_segment(d, a, b)));
}

}  // namespace

TEST_CASE("writhe_matrix: shape, and entries equal segment_gli on chain-like input", "[writhe]") {
  std::mt19937_64 rng(1);
  for (double step : {0.05, 0.2, 0.6}) {
    const Mat3X P1 = random_walk(rng, 70, step);
    const Mat3X P2 = random_walk(rng, 50, step);
    const Eigen::MatrixXd T = writhe_matrix(P1, P2);
    CHECK(T.rows() == 70);
    CHECK(T.cols() == 50);
    const Errors e = compare_entries(P1, P2, T);
    CAPTURE(step, e.vs_ref, e.vs_gli);
    CHECK(e.vs_ref <= kRefBar);
    CHECK(e.vs_gli <= kBar);
  }
}

TEST_CASE("writhe_matrix: dense random segments, both kernel paths exercised", "[writhe]") {
  std::mt19937_64 rng(2);
  const Mat3X P1 = random_points(rng, 61);
  const Mat3X P2 = random_points(rng, 71);
  topocoords::WritheWorkspace<double> ws;
  Eigen::MatrixXd T(60, 70);
  topocoords::writhe_matrix_into(P1, P2, T, ws);
  // Some lanes were ill-conditioned for the batched formula and went to its fallback tiers (the
  // other diagonal split, double-double), most were not.
  const std::ptrdiff_t fallback = ws.last_recomputed() + ws.last_alternate() + ws.last_precise();
  CHECK(ws.last_alternate() > 0);
  CHECK(ws.last_precise() > 0);
  CHECK(fallback < T.size() / 5);
  const Errors e = compare_entries(P1, P2, T);
  CAPTURE(e.vs_ref, e.vs_gli, ws.last_recomputed(), ws.last_alternate(), ws.last_precise());
  CHECK(e.vs_ref <= kRefBar);
  CHECK(e.vs_gli <= 2 * kBar);  // both are within kBar of the reference
  // The allocating and the workspace forms agree exactly.
  CHECK(writhe_matrix(P1, P2) == T);
}

TEST_CASE("writhe_matrix: near-touching crossings at s = t, s = 1 - t and the centres",
          "[writhe]") {
  std::mt19937_64 rng(3);
  const double params[][2] = {{0.3, 0.3}, {0.71, 0.71}, {0.25, 0.75},
                              {0.8, 0.2}, {0.5, 0.5},   {0.4, 0.55}};
  for (double gap : {1e-2, 1e-4, 1e-6, 1e-9, 1e-12, -1e-12, -1e-7}) {
    Mat3X P1 = random_walk(rng, 12, 0.3);
    Mat3X P2 = random_walk(rng, 12, 0.3);
    // Six crossings of segment pairs (2k, 2k+1) ... built one per column pair.
    int k = 0;
    for (const auto& st : params) {
      make_crossing(rng, P1, P2, 2 * k, 2 * k, st[0], st[1], gap);
      ++k;
    }
    const Eigen::MatrixXd T = writhe_matrix(P1, P2);
    const Errors e = compare_entries(P1, P2, T);
    CAPTURE(gap, e.vs_ref, e.vs_gli);
    CHECK(e.vs_ref <= kRefBar);
    CHECK(e.vs_gli <= kBar);
    // The crossing pairs are near +-1/2.
    for (int c = 0; c < 6; ++c) {
      CHECK(std::abs(T(2 * c, 2 * c)) > 0.2);
    }
  }
}

TEST_CASE("writhe_matrix: far chains keep relative accuracy", "[writhe]") {
  std::mt19937_64 rng(4);
  for (double dist : {1e2, 1e4, 1e6}) {
    const Mat3X P1 = random_walk(rng, 20, 0.2);
    Mat3X P2 = random_walk(rng, 20, 0.2);
    P2.row(0).array() += dist;
    P2.row(1).array() -= 0.5 * dist;
    const Eigen::MatrixXd T = writhe_matrix(P1, P2);
    const Errors e = compare_entries(P1, P2, T);
    CAPTURE(dist, e.rel_ref);
    CHECK(e.rel_ref <= 1e-12);
  }
}

TEST_CASE("writhe_matrix: near-coplanar, parallel and tiny segments", "[writhe]") {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> ud(-1, 1);
  // Near-coplanar: z coordinates of size 1e-9 .. 1e-13 on unit-size chains.
  for (double zs : {1e-9, 1e-13}) {
    Mat3X P1 = random_points(rng, 25), P2 = random_points(rng, 25);
    for (Eigen::Index k = 0; k < 25; ++k) {
      P1(2, k) = zs * ud(rng);
      P2(2, k) = zs * ud(rng);
    }
    const Errors e = compare_entries(P1, P2, writhe_matrix(P1, P2));
    CAPTURE(zs, e.vs_ref, e.vs_gli);
    CHECK(e.vs_ref <= kRefBar);
    CHECK(e.vs_gli <= 2 * kBar);
  }
  // Parallel: chain 2 is chain 1 translated (every pair of segments i, i is parallel).
  {
    const Mat3X P1 = random_walk(rng, 30, 0.3);
    Mat3X P2 = P1;
    P2.row(0).array() += 0.125;
    P2.row(2).array() += 0.0625;
    const Errors e = compare_entries(P1, P2, writhe_matrix(P1, P2));
    CHECK(e.vs_ref <= kRefBar);
  }
  // Tiny segments (1e-9 long) near ordinary ones.
  {
    const Mat3X P1 = random_walk(rng, 30, 1e-9);
    const Mat3X P2 = random_walk(rng, 30, 0.3);
    const Errors e = compare_entries(P1, P2, writhe_matrix(P1, P2));
    CAPTURE(e.vs_ref);
    CHECK(e.vs_ref <= kRefBar);
  }
}

TEST_CASE("writhe_matrix: uniform scaling 1e-150 .. 1e150", "[writhe]") {
  std::mt19937_64 rng(6);
  const Mat3X P1 = random_points(rng, 21), P2 = random_points(rng, 23);
  const Eigen::MatrixXd T = writhe_matrix(P1, P2);
  // Powers of two are exact: identical results.
  for (int e2 : {-490, -60, 60, 490}) {
    const double s = std::ldexp(1.0, e2);
    CAPTURE(e2);
    CHECK(writhe_matrix(Mat3X(s * P1), Mat3X(s * P2)) == T);
  }
  // Other factors round the inputs: compare with the reference on the scaled inputs.
  for (double s : {1e-150, 3e-77, 7e77, 1e150}) {
    const Mat3X Q1 = s * P1, Q2 = s * P2;
    const Errors e = compare_entries(Q1, Q2, writhe_matrix(Q1, Q2));
    CAPTURE(s, e.vs_ref, e.vs_gli);
    CHECK(e.vs_ref <= kRefBar);
    CHECK(e.vs_gli <= 2 * kBar);
  }
}

TEST_CASE("writhe_matrix: shared and coincident points give exact zeros", "[writhe]") {
  std::mt19937_64 rng(7);
  Mat3X P1 = random_walk(rng, 10, 0.3);
  Mat3X P2 = random_walk(rng, 10, 0.3);
  P2.col(0) = P1.col(0);  // two arms from one root
  P2.col(4) = P1.col(6);  // a vertex of each chain coincides
  const Eigen::MatrixXd T = writhe_matrix(P1, P2);
  CHECK(T(0, 0) == 0.0);
  for (Eigen::Index i : {5, 6}) {
    for (Eigen::Index j : {3, 4}) {
      CAPTURE(i, j);
      CHECK(T(i, j) == 0.0);
    }
  }
  const Errors e = compare_entries(P1, P2, T);
  CHECK(e.vs_ref <= kRefBar);
  // A chain against itself: the diagonal (a segment with itself) and neighbours are 0.
  const Eigen::MatrixXd S = writhe_matrix(P1, P1);
  for (Eigen::Index i = 0; i < 10; ++i) {
    CHECK(S(i, i) == 0.0);
    if (i + 1 < 10) {
      CHECK(S(i, i + 1) == 0.0);
      CHECK(S(i + 1, i) == 0.0);
    }
  }
}

TEST_CASE("writhe_matrix: non-finite points give NaN exactly on their segments", "[writhe]") {
  std::mt19937_64 rng(8);
  Mat3X P1 = random_walk(rng, 12, 0.3);
  Mat3X P2 = random_walk(rng, 9, 0.3);
  const Eigen::MatrixXd clean = writhe_matrix(P1, P2);
  P1(0, 4) = std::numeric_limits<double>::quiet_NaN();  // rows 3, 4
  P1(2, 12) = std::numeric_limits<double>::infinity();  // row 11 (last point)
  P2(1, 0) = -std::numeric_limits<double>::infinity();  // column 0
  P2(1, 6) = std::numeric_limits<double>::quiet_NaN();  // columns 5, 6
  P2(0, 6) = 1e300;                                     // huge but finite elsewhere in P2
  const Eigen::MatrixXd T = writhe_matrix(P1, P2);
  for (Eigen::Index j = 0; j < T.cols(); ++j) {
    for (Eigen::Index i = 0; i < T.rows(); ++i) {
      const bool bad = i == 3 || i == 4 || i == 11 || j == 0 || j == 5 || j == 6;
      CAPTURE(i, j, T(i, j));
      if (bad) {
        CHECK(std::isnan(T(i, j)));
      } else {
        CHECK(std::isfinite(T(i, j)));
        CHECK(std::abs(T(i, j) - clean(i, j)) <= kBar);
      }
    }
  }
  // Self-writhe: the NaN point's segments only.
  Mat3X P = random_walk(rng, 10, 0.3);
  P(1, 5) = std::numeric_limits<double>::quiet_NaN();
  const Eigen::MatrixXd S = self_writhe_matrix(P);
  for (Eigen::Index j = 0; j < 10; ++j) {
    for (Eigen::Index i = 0; i < 10; ++i) {
      const bool touches = i == 4 || i == 5 || j == 4 || j == 5;
      const bool structural_zero = std::abs(i - j) <= 1;
      CAPTURE(i, j, S(i, j));
      if (structural_zero) {
        CHECK(S(i, j) == 0.0);
      } else {
        CHECK(std::isnan(S(i, j)) == touches);
      }
    }
  }
}

TEST_CASE("writhe_matrix: empty and one-point chains, bad shapes are preconditions", "[writhe]") {
  std::mt19937_64 rng(9);
  const Mat3X P = random_walk(rng, 5, 0.3);
  const Mat3X one = P.leftCols(1);
  CHECK(writhe_matrix(one, P).rows() == 0);
  CHECK(writhe_matrix(one, P).cols() == 5);
  CHECK(writhe_matrix(P, one).rows() == 5);
  CHECK(writhe_matrix(P, one).cols() == 0);
  CHECK(self_writhe_matrix(one).size() == 0);
  CHECK(topocoords::writhe(one, P) == 0.0);
  CHECK(topocoords::self_writhe(one) == 0.0);
  const Mat3X none(3, 0);
  REQUIRE_THROWS_AS(writhe_matrix(none, P), topocoords::EnsureFailure);
  REQUIRE_THROWS_AS(writhe_matrix(P, none), topocoords::EnsureFailure);
  REQUIRE_THROWS_AS(self_writhe_matrix(none), topocoords::EnsureFailure);
  REQUIRE_THROWS_AS(topocoords::writhe(none, P), topocoords::EnsureFailure);
  const Eigen::MatrixXd two_rows = Eigen::MatrixXd::Zero(2, 4);
  REQUIRE_THROWS_AS(writhe_matrix(two_rows, two_rows), topocoords::EnsureFailure);
  topocoords::WritheWorkspace<double> ws;
  Eigen::MatrixXd wrong(4, 5);
  REQUIRE_THROWS_AS(topocoords::writhe_matrix_into(P, P, wrong, ws), topocoords::EnsureFailure);
  Eigen::MatrixXd big = Eigen::MatrixXd::Constant(8, 9, 7.0);
  // Into a block of a larger matrix: only the block is written.
  topocoords::writhe_matrix_into(P, P, big.block(1, 2, 5, 5), ws);
  CHECK(big.block(1, 2, 5, 5) == writhe_matrix(P, P));
  CHECK(big(0, 0) == 7.0);
  CHECK(big(6, 7) == 7.0);
}

TEST_CASE("self_writhe_matrix: symmetric, zero diagonal and neighbours, equals writhe_matrix",
          "[writhe]") {
  std::mt19937_64 rng(10);
  for (int n : {1, 2, 3, 4, 17, 64}) {
    const Mat3X P = random_walk(rng, n, 0.4);
    const Eigen::MatrixXd S = self_writhe_matrix(P);
    REQUIRE(S.rows() == n);
    REQUIRE(S.cols() == n);
    CHECK(S == S.transpose());
    const Eigen::MatrixXd W = writhe_matrix(P, P);
    for (Eigen::Index j = 0; j < n; ++j) {
      for (Eigen::Index i = 0; i < n; ++i) {
        CAPTURE(n, i, j);
        if (std::abs(i - j) <= 1) {
          CHECK(S(i, j) == 0.0);
        } else {
          CHECK(std::abs(S(i, j) - reference(P, std::min(i, j), P, std::max(i, j))) <= kBar);
          CHECK(std::abs(S(i, j) - W(i, j)) <= kBar);
        }
      }
    }
  }
  // Closed curve: the first and last segments share the repeated point: exactly 0.
  Mat3X C(3, 9);
  for (int k = 0; k < 8; ++k) {
    const double u = 2 * kPi * k / 8;
    C.col(k) = Eigen::Vector3d(std::cos(u), std::sin(u), 0.3 * std::sin(2 * u));
  }
  C.col(8) = C.col(0);
  REQUIRE(topocoords::is_closed_curve(C));
  const Eigen::MatrixXd S = self_writhe_matrix(C);
  CHECK(S(0, 7) == 0.0);
  CHECK(S(7, 0) == 0.0);
}

TEST_CASE("writhe_matrix: float fast path, long double and AutoDiff generic paths", "[writhe]") {
  std::mt19937_64 rng(11);
  const Mat3X P1 = random_points(rng, 31), P2 = random_walk(rng, 40, 0.2);
  // float: compared with the exact GLI of the float inputs.
  {
    const Eigen::Matrix3Xf F1 = P1.cast<float>(), F2 = P2.cast<float>();
    topocoords::WritheWorkspace<float> ws;
    Eigen::MatrixXf T(30, 40);
    topocoords::writhe_matrix_into(F1, F2, T, ws);
    CHECK(ws.last_alternate() > 0);
    CHECK(ws.last_precise() > 0);
    double worst = 0, worst_gli = 0;
    for (Eigen::Index j = 0; j < 40; ++j) {
      for (Eigen::Index i = 0; i < 30; ++i) {
        const double r = topocoords::test::reference_gli(
            Eigen::Vector3f(F1.col(i)), Eigen::Vector3f(F1.col(i + 1)), Eigen::Vector3f(F2.col(j)),
            Eigen::Vector3f(F2.col(j + 1)));
        const float g = segment_gli(F1.col(i), F1.col(i + 1), F2.col(j), F2.col(j + 1));
        worst = std::max(worst, std::abs(double(T(i, j)) - r));
        worst_gli = std::max(worst_gli, std::abs(double(T(i, j)) - double(g)));
      }
    }
    const double eps_f = std::numeric_limits<float>::epsilon();
    CAPTURE(worst, worst_gli);
    CHECK(worst <= 32 * eps_f);
    CHECK(worst_gli <= 64 * eps_f);
  }
  // long double: the generic path is segment_gli itself.
  {
    using MatL = Eigen::Matrix<long double, 3, Eigen::Dynamic>;
    const MatL L1 = P1.cast<long double>(), L2 = P2.cast<long double>();
    const Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic> T = writhe_matrix(L1, L2);
    long double worst = 0;
    for (Eigen::Index j = 0; j < 40; ++j) {
      for (Eigen::Index i = 0; i < 30; ++i) {
        CHECK(T(i, j) == segment_gli(L1.col(i), L1.col(i + 1), L2.col(j), L2.col(j + 1)));
        using VL = Eigen::Matrix<long double, 3, 1>;
        const long double r = topocoords::test::reference_gli(VL(L1.col(i)), VL(L1.col(i + 1)),
                                                              VL(L2.col(j)), VL(L2.col(j + 1)));
        worst = std::max(worst, std::abs(T(i, j) - r));
      }
    }
    CHECK(worst <= 32 * std::numeric_limits<long double>::epsilon());
  }
  // AutoDiff: values equal double's.
  {
    using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;
    using MatAD = Eigen::Matrix<AD, 3, Eigen::Dynamic>;
    const MatAD A1 = P1.leftCols(6).cast<AD>(), A2 = P2.leftCols(7).cast<AD>();
    const Eigen::Matrix<AD, Eigen::Dynamic, Eigen::Dynamic> T = writhe_matrix(A1, A2);
    const Eigen::MatrixXd Td = writhe_matrix(Mat3X(P1.leftCols(6)), Mat3X(P2.leftCols(7)));
    for (Eigen::Index j = 0; j < 6; ++j) {
      for (Eigen::Index i = 0; i < 5; ++i) {
        CHECK(std::abs(T(i, j).value() - Td(i, j)) <= kBar);
      }
    }
    const Eigen::Matrix<AD, Eigen::Dynamic, Eigen::Dynamic> S = self_writhe_matrix(A2);
    const Eigen::MatrixXd Sd = self_writhe_matrix(Mat3X(P2.leftCols(7)));
    for (Eigen::Index j = 0; j < 6; ++j) {
      for (Eigen::Index i = 0; i < 6; ++i) {
        CHECK(std::abs(S(i, j).value() - Sd(i, j)) <= kBar);
      }
    }
  }
}

namespace {
Mat3X circle(int m, const Eigen::Vector3d& centre, const Eigen::Vector3d& e1,
             const Eigen::Vector3d& e2, double radius) {
  Mat3X C(3, m + 1);
  for (int k = 0; k < m; ++k) {
    const double u = 2 * kPi * k / m;
    C.col(k) = centre + radius * (std::cos(u) * e1 + std::sin(u) * e2);
  }
  C.col(m) = C.col(0);
  return C;
}
/// Component c (0 or 1) of the (2, 2k) torus link on the torus R = 2, r = 1, m points.
Mat3X torus_component(int k, int c, int m) {
  Mat3X C(3, m + 1);
  for (int p = 0; p < m; ++p) {
    const double t = 2 * kPi * p / m;
    const double phi = k * t + kPi * c;
    const double rad = 2 + std::cos(phi);
    C.col(p) = Eigen::Vector3d(rad * std::cos(t), rad * std::sin(t), std::sin(phi));
  }
  C.col(m) = C.col(0);
  return C;
}
}  // namespace

TEST_CASE("linking numbers: Hopf link, torus links, a chain through a ring", "[writhe]") {
  const Eigen::Vector3d ex(1, 0, 0), ey(0, 1, 0), ez(0, 0, 1);
  // Right-handed Hopf link (gli.hpp): unit circle in z = 0 and the circle (1 + cos v, 0, -sin v).
  const Mat3X A = circle(64, Eigen::Vector3d::Zero(), ex, ey, 1.0);
  const Mat3X B = circle(48, ex, ex, -ez, 1.0);
  const double lk = topocoords::linking_number(A, B);
  CHECK(std::abs(lk - 1.0) <= 1e-12);
  CHECK(std::abs(topocoords::linking_number(B, A) - 1.0) <= 1e-12);
  // Reversing one curve flips the sign; reversing both keeps it.
  const Mat3X Br = B.rowwise().reverse();
  CHECK(std::abs(topocoords::linking_number(A, Br) + 1.0) <= 1e-12);
  CHECK(std::abs(topocoords::linking_number(Mat3X(A.rowwise().reverse()), Br) - 1.0) <= 1e-12);
  // Unlinked circles: 0.
  const Mat3X Far = circle(40, Eigen::Vector3d(3, 0, 0), ex, -ez, 1.0);
  CHECK(std::abs(topocoords::linking_number(A, Far)) <= 1e-12);
  // (2, 2k) torus links: |Lk| = k, with one sign for all k.
  double sign = 0;
  for (int k = 1; k <= 3; ++k) {
    const int m = 90 * k;
    const double l = topocoords::linking_number(torus_component(k, 0, m), torus_component(k, 1, m));
    CAPTURE(k, l);
    CHECK(std::abs(std::abs(l) - k) <= 1e-11);
    if (k == 1) {
      sign = l > 0 ? 1 : -1;
    }
    CHECK(l * sign > 0);
  }
  // A straight chain along the axis of a ring, from z = -L to z = L: the writhe tends to
  // L / sqrt(L^2 + 1) (the circle's value) as the ring is refined, with error O(1/m^2).
  const double L = 1.5;
  Mat3X axis(3, 7);
  for (int k = 0; k < 7; ++k) {
    axis.col(k) = Eigen::Vector3d(0, 0, -L + 2 * L * k / 6.0);
  }
  const double exact = L / std::sqrt(L * L + 1);
  double prev_err = 1;
  for (int m : {50, 100, 200, 400}) {
    const double w = topocoords::writhe(circle(m, Eigen::Vector3d::Zero(), ex, ey, 1.0), axis);
    const double err = std::abs(std::abs(w) - exact);
    CAPTURE(m, w, exact, err);
    CHECK(err < 2.5 / (double(m) * m));
    CHECK(err < prev_err / 3.5);
    prev_err = err;
  }
}

TEST_CASE("writhe invariants: planar curves, mirrors, reversal, rigid motions", "[writhe]") {
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> ud(0.5, 1.5);
  // A closed planar star-shaped curve in z = 0: every triple product is exactly 0, Wr = 0.
  Mat3X C(3, 41);
  for (int k = 0; k < 40; ++k) {
    const double u = 2 * kPi * k / 40;
    const double r = ud(rng);
    C.col(k) = Eigen::Vector3d(r * std::cos(u), r * std::sin(u), 0);
  }
  C.col(40) = C.col(0);
  CHECK(topocoords::self_writhe(C) == 0.0);
  // The same curve in a tilted plane: 0 up to rounding.
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Mat3X Ct = (R * C).colwise() + Eigen::Vector3d(0.3, -2, 5);
  CHECK(std::abs(topocoords::self_writhe(Ct)) <= 1e-13);
  // A non-planar chain: mirror image flips the sign, rigid motions keep it.
  const Mat3X P = random_walk(rng, 60, 0.4);
  const double wr = topocoords::self_writhe(P);
  Mat3X M = P;
  M.row(2) *= -1.0;
  CHECK(std::abs(topocoords::self_writhe(M) + wr) <= 1e-13);
  CHECK(std::abs(topocoords::self_writhe(Mat3X((R * P).colwise() + Eigen::Vector3d(1, 2, 3))) -
                 wr) <= 1e-13);
  // Reversing one chain flips the sign of the writhe of two chains and mirrors the rows.
  const Mat3X Q = random_walk(rng, 45, 0.4);
  const Eigen::MatrixXd T = writhe_matrix(P, Q);
  const Mat3X Pr = P.rowwise().reverse();
  const Eigen::MatrixXd Tr = writhe_matrix(Pr, Q);
  CHECK((Tr + T.colwise().reverse()).cwiseAbs().maxCoeff() <= kBar);
  CHECK(std::abs(topocoords::writhe(Pr, Q) + topocoords::writhe(P, Q)) <= 1e-13);
  // Symmetry: writhe_matrix(Q, P) is the transpose.
  CHECK((writhe_matrix(Q, P) - T.transpose()).cwiseAbs().maxCoeff() <= kBar);
}

TEST_CASE("writhe_matrix: randomised sweep of single near-crossing pairs", "[writhe]") {
  // 1 x 1 writhe matrices of segment pairs that cross at random (s, t) with gaps 1e-12 .. 1e-2
  // (both sides), plus generic random pairs: the batched formula against the reference.
  Catch::StringMaker<double>::precision = 17;
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> ud(-1, 1), u01(0, 1);
  double worst = 0, worst_gli = 0;
  std::ptrdiff_t recomputed = 0;
  topocoords::WritheWorkspace<double> ws;
  Eigen::MatrixXd T(1, 1);
  for (int p = 0; p < 4000; ++p) {
    Mat3X P1(3, 2), P2(3, 2);
    P1.col(0) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
    P1.col(1) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
    P2.col(0) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
    P2.col(1) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
    if (p % 4 != 0) {
      const double gap = (p % 2 ? 1 : -1) * std::pow(10.0, -2 - 10 * u01(rng));
      make_crossing(rng, P1, P2, 0, 0, u01(rng), u01(rng), gap);
    }
    topocoords::writhe_matrix_into(P1, P2, T, ws);
    recomputed += ws.last_recomputed() + ws.last_alternate() + ws.last_precise();
    const double r = reference(P1, 0, P2, 0);
    const double g = segment_gli(P1.col(0), P1.col(1), P2.col(0), P2.col(1));
    const double err = T(0, 0) - r, err_gli = g - r;
    // The one inherently ill-conditioned case (gli.hpp): an endpoint within a distance e of the
    // other segment, where rounding the corner differences alone moves T by ~eps * size / e.
    const double e = endpoint_distance(P1, P2);
    const double size = (P1.col(1) - P1.col(0)).norm() + (P2.col(1) - P2.col(0)).norm();
    const double tol = kRefBar + 4 * kEps * size / e;
    CAPTURE(p, P1, P2, T(0, 0), r, g, err, err_gli, ws.last_recomputed(), e);
    CHECK(std::abs(T(0, 0) - r) <= tol);
    CHECK(std::abs(T(0, 0) - g) <= kBar + tol);
    if (size / e < 10) {
      worst = std::max(worst, std::abs(T(0, 0) - r));
    }
    worst_gli = std::max(worst_gli, std::abs(T(0, 0) - g));
  }
  CAPTURE(worst, worst_gli, recomputed);
  CHECK(worst <= kRefBar);  // well-conditioned pairs (endpoint distance > size / 10)
  // Both the fast path and the fallback tiers were taken.
  CHECK(recomputed > 100);
  CHECK(recomputed < 3000);
}

TEST_CASE("writhe_matrix: exactly coplanar crossings follow segment_gli (0), not +-1/2",
          "[writhe]") {
  // A planar figure-eight with integer coordinates: the crossing pairs are exactly coplanar, so
  // the GLI is 0 (gli.hpp), while the two-triangle formula would see the origin inside the
  // parallelogram and give +-1/2 from the sign of a rounded zero.
  Mat3X P(3, 7);
  P << 0, 2, 2, 0, 0, -2, -2,  //
      0, 1, -1, 0, 0, 1, -1,   //
      0, 0, 0, 0, 0, 0, 0;
  P.col(4) = Eigen::Vector3d(1, 1, 0);  // an endpoint exactly on Q's second segment: touching
  // Q is the line x = 1: its segments cross P's segments 0 and 2 in their interiors.
  const Mat3X Q = (Mat3X(3, 3) << 1, 1, 1, -3, 0, 3, 0, 0, 0).finished();
  topocoords::WritheWorkspace<double> ws;
  Eigen::MatrixXd T(6, 2);
  topocoords::writhe_matrix_into(P, Q, T, ws);
  CHECK(ws.last_recomputed() >= 4);  // the crossings and touchings went to segment_gli
  for (Eigen::Index j = 0; j < T.cols(); ++j) {
    for (Eigen::Index i = 0; i < T.rows(); ++i) {
      CAPTURE(i, j, T(i, j));
      CHECK(T(i, j) == segment_gli(P.col(i), P.col(i + 1), Q.col(j), Q.col(j + 1)));
      CHECK(T(i, j) == 0.0);
    }
  }
  const Eigen::MatrixXd S = self_writhe_matrix(P);
  CHECK(S.cwiseAbs().maxCoeff() == 0.0);
  // The same scene rotated out of the axes: the triple products are rounding noise of either
  // sign; the crossing pairs are handed to segment_gli, whose value is taken as is.
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  const Mat3X Pr = R * P, Qr = R * Q;
  const Eigen::MatrixXd Tr = writhe_matrix(Pr, Qr);
  for (Eigen::Index j = 0; j < Tr.cols(); ++j) {
    for (Eigen::Index i = 0; i < Tr.rows(); ++i) {
      const double g = segment_gli(Pr.col(i), Pr.col(i + 1), Qr.col(j), Qr.col(j + 1));
      CAPTURE(i, j, Tr(i, j), g);
      CHECK(std::abs(Tr(i, j) - g) <= kBar);
    }
  }
}

TEST_CASE("writhe_matrix: any Eigen expression of shape 3 x N", "[writhe]") {
  std::mt19937_64 rng(14);
  const Mat3X P1 = random_walk(rng, 20, 0.3), P2 = random_walk(rng, 15, 0.3);
  const Eigen::MatrixXd T = writhe_matrix(P1, P2);
  // A block of a larger matrix, a row-major copy, a Map and a scaled expression.
  Eigen::MatrixXd big = Eigen::MatrixXd::Zero(5, 30);
  big.block(1, 3, 3, 21) = P1;
  const Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor> P2r = P2;
  const Eigen::Map<const Mat3X> P2m(P2.data(), 3, P2.cols());
  CHECK(writhe_matrix(big.block(1, 3, 3, 21), P2r) == T);
  CHECK(writhe_matrix(P1, P2m) == T);
  CHECK(writhe_matrix(P1 * 4.0, P2 * 4.0) == T);  // power of two: exact
  CHECK(self_writhe_matrix(big.block(1, 3, 3, 21)) == self_writhe_matrix(P1));
}

TEST_CASE("writhe_matrix: the same input gives bitwise the same matrix", "[writhe][determinism]") {
  // Fresh or reused workspace, an output that is a block of a larger matrix, chains given as
  // expressions: the same points give the same bits (single thread), also on the pairs that the
  // fast path hands to segment_gli.
  std::mt19937_64 rng(20261213);
  const Mat3X P1 = random_points(rng, 61), P2 = random_walk(rng, 47, 0.3);
  const Eigen::MatrixXd T = topocoords::writhe_matrix(P1, P2);
  topocoords::WritheWorkspace<double> ws;
  Eigen::MatrixXd big = Eigen::MatrixXd::Constant(T.rows() + 3, T.cols() + 5, -7.0);
  for (int run = 0; run < 3; ++run) {
    topocoords::writhe_matrix_into(P1, P2, big.block(2, 1, T.rows(), T.cols()), ws);
    CHECK((big.block(2, 1, T.rows(), T.cols()).array() == T.array()).all());
    // The check covers the fallback tiers too.
    CHECK(ws.last_alternate() > 0);
    CHECK(ws.last_precise() > 0);
  }
  CHECK(big(0, 0) == -7.0);
  CHECK(big(T.rows() + 2, T.cols() + 4) == -7.0);
  const Mat3X P1_copy = P1;
  CHECK((topocoords::writhe_matrix(P1_copy + Mat3X::Zero(3, P1.cols()), P2).array() == T.array())
            .all());
  const Eigen::MatrixXd S1 = topocoords::self_writhe_matrix(P1);
  CHECK((topocoords::self_writhe_matrix(P1_copy).array() == S1.array()).all());
}

// ----- the batched kernel's building blocks and paths (detail/writhe_kernel.hpp) -----------

TEST_CASE("writhe_matrix: every size 1..20 x 1..20 (vector tails, the register path)", "[writhe]") {
  // The kernel pads the last vector of a column instead of running a scalar loop, and chains of
  // at most one vector of points run in registers: every size against segment_gli and the
  // reference, on chain-like and on densely crossing input (all fallback tiers).
  std::mt19937_64 rng(30);
  double worst = 0;
  for (int n1 = 1; n1 <= 20; ++n1) {
    for (int n2 = 1; n2 <= 20; ++n2) {
      const Mat3X P1 = (n1 + n2) % 2 ? random_walk(rng, n1, 0.4) : random_points(rng, n1 + 1);
      const Mat3X P2 = (n1 * n2) % 3 ? random_walk(rng, n2, 0.4) : random_points(rng, n2 + 1);
      Eigen::MatrixXd big = Eigen::MatrixXd::Constant(n1 + 2, n2 + 1, -3.0);
      topocoords::WritheWorkspace<double> ws;
      topocoords::writhe_matrix_into(P1, P2, big.block(1, 0, n1, n2), ws);
      const Errors e = compare_entries(P1, P2, big.block(1, 0, n1, n2));
      CAPTURE(n1, n2, e.vs_ref, e.vs_gli);
      CHECK(e.vs_ref <= kRefBar);
      // Nothing outside the block is written (masked tail stores).
      CHECK((big.row(0).array() == -3.0).all());
      CHECK((big.row(n1 + 1).array() == -3.0).all());
      CHECK((big.col(n2).array() == -3.0).all());
      worst = std::max(worst, e.vs_ref);
    }
  }
  for (int n = 1; n <= 20; ++n) {
    const Mat3X P = n % 2 ? random_walk(rng, n, 0.5) : random_points(rng, n + 1);
    const Eigen::MatrixXd S = self_writhe_matrix(P);
    for (Eigen::Index j = 0; j < n; ++j) {
      for (Eigen::Index i = 0; i < n; ++i) {
        CAPTURE(n, i, j);
        if (std::abs(i - j) <= 1) {
          CHECK(S(i, j) == 0.0);
        } else {
          CHECK(std::abs(S(i, j) - reference(P, std::min(i, j), P, std::max(i, j))) <= kRefBar);
        }
      }
    }
  }
  WARN("sizes 1..20: max |T - reference| = " << worst);
}

TEST_CASE("writhe_matrix: endpoints near the other segment are accurate (double-double tier)",
          "[writhe]") {
  // An endpoint of one segment at a distance g of the other: ill-conditioned for the two-triangle
  // formula in double for either split (and segment_gli's error grows like eps / g); the kernel
  // evaluates these pairs in double-double and stays within 1e-15 of the reference down to
  // g ~ 1e-13 of the segment lengths (except the few that are also coplanar to rounding: those
  // follow segment_gli).
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> ud(-1, 1), u01(0, 1);
  double worst = 0, worst_gli = 0;
  std::ptrdiff_t precise = 0;
  int to_gli = 0;
  topocoords::WritheWorkspace<double> ws;
  Eigen::MatrixXd T(1, 1);
  for (int p = 0; p < 2000; ++p) {
    Mat3X P1(3, 2), P2(3, 2);
    P1.col(0) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
    P1.col(1) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
    // c near the point a + s (b - a), off the line by gap in a random perpendicular direction.
    const Eigen::Vector3d a = P1.col(0), b = P1.col(1);
    const double gap = std::pow(10.0, -1 - 11 * u01(rng));
    Eigen::Vector3d r(ud(rng), ud(rng), ud(rng));
    const Eigen::Vector3d perp = (b - a).cross(r).normalized();
    P2.col(0) = a + u01(rng) * (b - a) + gap * perp;
    P2.col(1) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
    topocoords::writhe_matrix_into(P1, P2, T, ws);
    precise += ws.last_precise();
    const double ref = reference(P1, 0, P2, 0);
    const double g = segment_gli(P1.col(0), P1.col(1), P2.col(0), P2.col(1));
    CAPTURE(p, gap, T(0, 0), ref, g, ws.last_recomputed(), ws.last_precise());
    if (ws.last_recomputed() == 0) {
      CHECK(std::abs(T(0, 0) - ref) <= kRefBar);
      worst = std::max(worst, std::abs(T(0, 0) - ref));
    } else {
      // Also nearly coplanar: a crossing whose side double rounding decides goes to segment_gli,
      // whose value is taken as is (its error here is the eps / gap of gli.hpp).
      CHECK(T(0, 0) == g);
      ++to_gli;
    }
    worst_gli = std::max(worst_gli, std::abs(g - ref));
  }
  CHECK(to_gli < 20);
  CHECK(precise > 1000);
  WARN("endpoint near a segment, gaps 1e-12 .. 1e-1: max |T - ref| = "
       << worst << " (segment_gli: " << worst_gli << "), " << precise << " of 2000 in the dd tier, "
       << to_gli << " to segment_gli");
}

TEST_CASE("writhe_matrix: lane tier fractions on dense random segments", "[writhe]") {
  // Chain-like input stays on the fast path; random segments use every tier but segment_gli
  // rarely. (The measured fractions are in docs/performance.md.)
  std::mt19937_64 rng(32);
  const Mat3X P1 = random_points(rng, 201), P2 = random_points(rng, 201);
  topocoords::WritheWorkspace<double> ws;
  Eigen::MatrixXd T(200, 200);
  topocoords::writhe_matrix_into(P1, P2, T, ws);
  const double pairs = 200.0 * 200.0;
  CAPTURE(ws.last_alternate(), ws.last_precise(), ws.last_recomputed());
  CHECK(static_cast<double>(ws.last_alternate()) / pairs > 0.002);
  CHECK(static_cast<double>(ws.last_precise()) / pairs > 0.002);
  CHECK(static_cast<double>(ws.last_recomputed()) / pairs < 0.001);
  const Mat3X W1 = random_walk(rng, 200, 0.14), W2 = random_walk(rng, 200, 0.14);
  topocoords::writhe_matrix_into(W1, W2, T, ws);
  CHECK(ws.last_alternate() + ws.last_precise() + ws.last_recomputed() < 40);
}

namespace {
/// A ParallelFor that runs the tasks on std::threads in reverse order and counts its calls.
struct ReverseHook {
  int calls = 0;
  std::ptrdiff_t last_tasks = 0;
  topocoords::ParallelFor make() {
    return [this](std::ptrdiff_t tasks, const std::function<void(std::ptrdiff_t)>& task) {
      ++calls;
      last_tasks = tasks;
      std::vector<std::thread> pool;
      for (std::ptrdiff_t t = tasks - 1; t >= 1; --t) {
        pool.emplace_back(task, t);
      }
      task(0);
      for (std::thread& th : pool) {
        th.join();
      }
    };
  }
};
}  // namespace

TEST_CASE("writhe_matrix: the parallel path is bit-identical to the serial one",
          "[writhe][determinism][parallel]") {
  std::mt19937_64 rng(33);
  // Densely crossing input: every tier fires, in several tasks; sizes that are not multiples of
  // a block or a vector.
  const Mat3X P1 = random_points(rng, 301), P2 = random_points(rng, 258);
  const Mat3X P = random_points(rng, 290);
  topocoords::WritheWorkspace<double> serial;
  Eigen::MatrixXd T0(300, 257), S0(289, 289);
  topocoords::writhe_matrix_into(P1, P2, T0, serial);
  const std::ptrdiff_t fallback0 =
      serial.last_recomputed() + serial.last_alternate() + serial.last_precise();
  topocoords::self_writhe_matrix_into(P, S0, serial);
  REQUIRE(fallback0 > 0);
  ReverseHook hook;
  // tasks_per_thread 1: one block per thread; 4: the default; 40 and 200: tasks of a few columns
  // and (257 columns, capped) one column each; 0 counts as 1. Run k takes threads[k % 4],
  // per[k % 5] and custom[(k + k / 20) % 2]: the 40 runs are every combination, and any first
  // 10 of them every value of each (TOPOCOORDS_TEST_PARALLEL_RUNS: the sanitizer build's count).
  const int thread_counts[] = {2, 3, 7, 0};
  const int tasks_per_thread[] = {1, 4, 40, 200, 0};
  const int runs = topocoords_test::env_count("TOPOCOORDS_TEST_PARALLEL_RUNS", 40, 10, 40);
  for (int k = 0; k < runs; ++k) {
    const int threads = thread_counts[k % 4];
    const int per = tasks_per_thread[k % 5];
    const bool custom = (k + k / 20) % 2 == 1;
    topocoords::ParallelSettings par;
    par.threads = threads;
    par.tasks_per_thread = per;
    par.min_pairs = 0;
    if (custom) {
      par.parallel_for = hook.make();
    }
    topocoords::WritheWorkspace<double> ws;
    ws.set_parallel(par);
    Eigen::MatrixXd T(300, 257), S(289, 289);
    hook.last_tasks = 0;
    topocoords::writhe_matrix_into(P1, P2, T, ws);
    CAPTURE(threads, per, custom);
    CHECK((T.array() == T0.array()).all());
    CHECK(ws.last_recomputed() + ws.last_alternate() + ws.last_precise() == fallback0);
    if (custom && threads > 1) {
      CHECK(hook.last_tasks == std::min<std::ptrdiff_t>(257, threads * std::max(per, 1)));
    }
    topocoords::self_writhe_matrix_into(P, S, ws);
    CHECK((S.array() == S0.array()).all());
  }
  CHECK(hook.calls >= 6);
  // Below min_pairs the hook is not called.
  topocoords::ParallelSettings par;
  par.threads = 4;
  par.parallel_for = hook.make();
  topocoords::WritheWorkspace<double> ws;
  ws.set_parallel(par);
  const int calls = hook.calls;
  Eigen::MatrixXd T(300, 257);
  topocoords::writhe_matrix_into(P1, P2, T, ws);
  CHECK(hook.calls == calls);
  CHECK((T.array() == T0.array()).all());
  // float too.
  const Eigen::Matrix3Xf F1 = P1.cast<float>(), F2 = P2.cast<float>();
  topocoords::WritheWorkspace<float> wf, wf2;
  Eigen::MatrixXf A(300, 257), B(300, 257);
  topocoords::writhe_matrix_into(F1, F2, A, wf);
  topocoords::ParallelSettings pf;
  pf.threads = 3;
  pf.min_pairs = 0;
  wf2.set_parallel(pf);
  topocoords::writhe_matrix_into(F1, F2, B, wf2);
  CHECK((A.array() == B.array()).all());
}

TEST_CASE("run_tasks: every task once, in a slot no other running task has",
          "[writhe][parallel]") {
  using topocoords::detail::run_tasks;
  using topocoords::detail::slot_count;
  using topocoords::detail::task_count;
  for (int threads : {1, 2, 3, 8}) {
    for (int per : {1, 3, 8}) {
      for (bool custom : {false, true}) {
        topocoords::ParallelSettings par;
        par.threads = threads;
        par.tasks_per_thread = per;
        par.min_pairs = 100;
        ReverseHook hook;
        if (custom) {
          par.parallel_for = hook.make();
        }
        CAPTURE(threads, per, custom);
        CHECK(task_count(par, 99, 1000) == 1);     // below min_pairs
        CHECK(task_count(par, 1000, 1) == 1);      // one column
        CHECK(task_count(par, 1000, 5) == std::min(5, threads == 1 ? 1 : threads * per));
        const std::ptrdiff_t tasks = task_count(par, 100000, 1000);
        CHECK(tasks == (threads == 1 ? 1 : threads * per));
        const std::ptrdiff_t slots = slot_count(par, tasks);
        CHECK(slots == (tasks == 1 ? 1 : (custom ? tasks : threads)));
        std::vector<std::atomic<int>> calls(static_cast<std::size_t>(tasks));
        std::vector<std::atomic<int>> busy(static_cast<std::size_t>(slots));
        std::atomic<int> bad_slot{0}, shared_slot{0};
        run_tasks(par, tasks, [&](std::ptrdiff_t t, std::ptrdiff_t slot) {
          if (slot < 0 || slot >= slots) {
            ++bad_slot;
            return;
          }
          if (busy[static_cast<std::size_t>(slot)].fetch_add(1) != 0) {
            ++shared_slot;
          }
          ++calls[static_cast<std::size_t>(t)];
          std::this_thread::yield();  // widen the window in which a shared slot would show
          --busy[static_cast<std::size_t>(slot)];
        });
        CHECK(bad_slot == 0);
        CHECK(shared_slot == 0);
        for (const auto& c : calls) {
          CHECK(c == 1);
        }
        CHECK(hook.calls == (custom && tasks > 1 ? 1 : 0));
      }
    }
  }
}

TEST_CASE("writhe_matrix_into: no allocation once the workspace is warm", "[writhe][alloc]") {
  std::mt19937_64 rng(34);
  const Mat3X P1 = random_points(rng, 300), P2 = random_walk(rng, 260, 0.2);
  const Mat3X A = random_walk(rng, 7, 0.3), B = random_walk(rng, 7, 0.3);
  topocoords::WritheWorkspace<double> ws;
  Eigen::MatrixXd T(299, 260), S(299, 299), t(7, 7);
  topocoords::writhe_matrix_into(P1, P2, T, ws);  // warm-up: the largest sizes
  topocoords::self_writhe_matrix_into(P1, S, ws);
  const long before = g_new_calls;
  for (int k = 0; k < 3; ++k) {
    topocoords::writhe_matrix_into(P1, P2, T, ws);
    topocoords::self_writhe_matrix_into(P1, S, ws);
    topocoords::writhe_matrix_into(A, B, t, ws);  // the register path
    topocoords::writhe_matrix_into(P2.leftCols(50), P1.leftCols(40), T.topLeftCorner(49, 39), ws);
  }
  CHECK(g_new_calls - before == 0);
  CHECK(ws.last_alternate() + ws.last_precise() + ws.last_recomputed() >= 0);
}

namespace {

/// Runs the kernels with target t while alive (then the target before it).
class TargetScope {
 public:
  explicit TargetScope(topocoords::KernelTarget t) : before_(topocoords::writhe_kernel_target()) {
    REQUIRE(topocoords::set_writhe_kernel_target(t));
  }
  ~TargetScope() { topocoords::set_writhe_kernel_target(before_); }
  TargetScope(const TargetScope&) = delete;
  TargetScope& operator=(const TargetScope&) = delete;

 private:
  topocoords::KernelTarget before_;
};

/// The targets this build has on this CPU.
std::vector<topocoords::KernelTarget> available_targets() {
  std::vector<topocoords::KernelTarget> out;
  for (auto t : {topocoords::KernelTarget::Build, topocoords::KernelTarget::Avx2Fma,
                 topocoords::KernelTarget::Avx512}) {
    if (topocoords::writhe_kernel_target_available(t)) {
      out.push_back(t);
    }
  }
  return out;
}

}  // namespace

TEST_CASE("kernel targets: choosing one, and what is available", "[writhe][targets]") {
  using topocoords::KernelTarget;
  CHECK(topocoords::writhe_kernel_target_available(KernelTarget::Build));
  // Avx2Fma exists where the build dispatches to it (gcc / clang on x86-64 without -mavx2 -mfma)
  // and the CPU has AVX2 and FMA; Avx512 likewise (without -mavx512f; AVX-512F).
  CHECK(topocoords::writhe_kernel_target_available(KernelTarget::Avx2Fma) ==
        (TOPOCOORDS_KERNEL_DISPATCH_AVX2 == 1 && topocoords::detail::cpu_has_avx2_fma()));
  CHECK(topocoords::writhe_kernel_target_available(KernelTarget::Avx512) ==
        (TOPOCOORDS_KERNEL_DISPATCH_AVX512 == 1 && topocoords::detail::cpu_has_avx512()));
  const KernelTarget before = topocoords::writhe_kernel_target();
  CHECK(topocoords::writhe_kernel_target_available(before));
  for (const auto t : {KernelTarget::Build, KernelTarget::Avx2Fma, KernelTarget::Avx512}) {
    CAPTURE(static_cast<int>(t));
    if (topocoords::writhe_kernel_target_available(t)) {
      TargetScope scope(t);
      CHECK(topocoords::writhe_kernel_target() == t);
    } else {
      // Not available: refused, nothing changed.
      CHECK_FALSE(topocoords::set_writhe_kernel_target(t));
      CHECK(topocoords::writhe_kernel_target() == before);
    }
    CHECK(topocoords::writhe_kernel_target() == before);
  }
  const std::size_t n = available_targets().size();
  if (n == 1) {
    WARN("only KernelTarget::Build in this build on this CPU: the per-target checks run it alone");
  }
}

TEST_CASE("kernel targets: every target meets the accuracy bar, the targets agree",
          "[writhe][targets]") {
  std::mt19937_64 rng(71);
  const Mat3X W1 = random_walk(rng, 130, 0.2);
  const Mat3X W2 = random_walk(rng, 97, 0.2);
  const Mat3X R1 = random_points(rng, 61);
  Mat3X R2 = random_points(rng, 43);
  Mat3X B = random_walk(rng, 40, 0.3);
  B(1, 17) = std::numeric_limits<double>::quiet_NaN();
  std::vector<Eigen::MatrixXd> chain, random, self, bad;
  std::vector<Eigen::MatrixXf> single;
  for (const auto t : available_targets()) {
    TargetScope scope(t);
    CAPTURE(static_cast<int>(t));
    topocoords::WritheWorkspace<double> ws;
    Eigen::MatrixXd T(130, 96);
    topocoords::writhe_matrix_into(W1, W2.leftCols(97), T, ws);
    Errors e = compare_entries(W1, W2.leftCols(97), T);
    CHECK(e.vs_ref <= kRefBar);
    CHECK(e.vs_gli <= kBar);
    chain.push_back(T);
    // Random segments go through every fallback tier.
    Eigen::MatrixXd Tr(60, 42);
    topocoords::writhe_matrix_into(R1, R2, Tr, ws);
    CHECK(ws.last_alternate() > 0);
    CHECK(ws.last_precise() > 0);
    e = compare_entries(R1, R2, Tr);
    CHECK(e.vs_ref <= kRefBar);
    CHECK(e.vs_gli <= 2 * kBar);
    random.push_back(Tr);
    const Eigen::MatrixXd S = self_writhe_matrix(W1);
    CHECK(S == S.transpose());
    self.push_back(S);
    // NaN exactly on the segments of the non-finite point (16, 17).
    const Eigen::MatrixXd Tb = writhe_matrix(B, W2);
    for (Eigen::Index i = 0; i < Tb.rows(); ++i) {
      for (Eigen::Index j = 0; j < Tb.cols(); ++j) {
        CHECK(std::isnan(Tb(i, j)) == (i == 16 || i == 17));
      }
    }
    bad.push_back(Tb);
    single.push_back(writhe_matrix(W1.cast<float>(), W2.cast<float>()));
    // Bitwise the same on a second call and with the parallel path.
    CHECK(writhe_matrix(R1, R2) == Tr);
    topocoords::WritheWorkspace<double> par;
    topocoords::ParallelSettings ps;
    ps.threads = 2;
    ps.min_pairs = 1;
    par.set_parallel(ps);
    Eigen::MatrixXd Tp(60, 42);
    topocoords::writhe_matrix_into(R1, R2, Tp, par);
    CHECK(Tp == Tr);
  }
  // Any two targets: within the bar of each other (they round differently: FMA, vector width).
  for (std::size_t k = 1; k < chain.size(); ++k) {
    CHECK((chain[k] - chain[0]).cwiseAbs().maxCoeff() <= 2 * kBar);
    CHECK((random[k] - random[0]).cwiseAbs().maxCoeff() <= 4 * kBar);
    CHECK((self[k] - self[0]).cwiseAbs().maxCoeff() <= 2 * kBar);
    CHECK((single[k] - single[0]).cwiseAbs().maxCoeff() <=
          64 * std::numeric_limits<float>::epsilon());
    const Eigen::Array<bool, Eigen::Dynamic, Eigen::Dynamic> nan0 = bad[0].array().isNaN();
    CHECK((bad[k].array().isNaN() == nan0).all());
  }
}

namespace {

/// What tests/support/kernel_lanes.inl measures at one target's width.
struct LaneSweep {
  int width = 0;
  double atan2_ulp_pi = 0;    // max |atan2_lanes - atan2| / (eps pi)
  double atan2_rel = 0;       // max relative error / eps where |atan2| < 0.5
  double lane_vs_scalar = 0;  // max |lane - scalar lane| / (eps pi)
  bool zeros_ok = true;       // atan2(+-0, +-0) == 0 in every lane
  bool two_prod_exact = true;
};

}  // namespace

#define TOPOCOORDS_TEST_LANES_NS lanes_build
#define TOPOCOORDS_TEST_LANES_KERNEL topocoords::detail
#include "support/kernel_lanes.inl"
#undef TOPOCOORDS_TEST_LANES_NS
#undef TOPOCOORDS_TEST_LANES_KERNEL
// The same checks compiled for each dispatched target, as detail/writhe_dispatch.hpp compiles
// the kernels; called only where the CPU has it.
#if TOPOCOORDS_KERNEL_DISPATCH_AVX2
TOPOCOORDS_DETAIL_PUSH_AVX2
#define TOPOCOORDS_TEST_LANES_NS lanes_avx2_fma
#define TOPOCOORDS_TEST_LANES_KERNEL topocoords::detail::avx2_fma
#include "support/kernel_lanes.inl"  // NOLINT(readability-duplicate-include)
#undef TOPOCOORDS_TEST_LANES_NS
#undef TOPOCOORDS_TEST_LANES_KERNEL
TOPOCOORDS_DETAIL_POP_TARGET
#endif
#if TOPOCOORDS_KERNEL_DISPATCH_AVX512
TOPOCOORDS_DETAIL_PUSH_AVX512
#define TOPOCOORDS_TEST_LANES_NS lanes_avx512
#define TOPOCOORDS_TEST_LANES_KERNEL topocoords::detail::avx512
#include "support/kernel_lanes.inl"  // NOLINT(readability-duplicate-include)
#undef TOPOCOORDS_TEST_LANES_NS
#undef TOPOCOORDS_TEST_LANES_KERNEL
TOPOCOORDS_DETAIL_POP_TARGET
#endif

TEST_CASE("kernel building blocks: atan2 on every SIMD width, pair arithmetic, power-of-two scale",
          "[writhe][kernel]") {
  std::mt19937_64 rng(35);
  std::uniform_real_distribution<double> ud(-1, 1), ue(-30, 30);
  using O = topocoords::detail::KernelOps<double>;
  using O1 = topocoords::detail::simd::Ops1<double>;
  constexpr int W = O::width;
  // atan2 at the full vector width of every target, against long double's, in units of the
  // double ulp of pi (the reduction's scale) and relative to |atan2| for small angles.
  for (const auto t : available_targets()) {
    CAPTURE(static_cast<int>(t));
    LaneSweep sweep = lanes_build::lane_sweep(35);
#if TOPOCOORDS_KERNEL_DISPATCH_AVX2
    if (t == topocoords::KernelTarget::Avx2Fma) {
      sweep = lanes_avx2_fma::lane_sweep(35);
    }
#endif
#if TOPOCOORDS_KERNEL_DISPATCH_AVX512
    if (t == topocoords::KernelTarget::Avx512) {
      sweep = lanes_avx512::lane_sweep(35);
    }
#endif
    CAPTURE(sweep.width, sweep.atan2_ulp_pi, sweep.atan2_rel, sweep.lane_vs_scalar);
    CHECK(sweep.atan2_ulp_pi <= 1.0);
    CHECK(sweep.atan2_rel <= 3.0);
    CHECK(sweep.lane_vs_scalar <= 2.0);  // the scalar lane, fused or not
    CHECK(sweep.zeros_ok);
    CHECK(sweep.two_prod_exact);
    WARN("atan2_lanes (width " << sweep.width << "): max error " << sweep.atan2_ulp_pi
                               << " ulp(pi), " << sweep.atan2_rel << " eps relative below 0.5");
  }
  // Pair arithmetic: TwoProduct and TwoSum are exact, the pair sqrt is accurate to ~eps^2.
  namespace dd = topocoords::detail::dd;
  for (int k = 0; k < 2000; ++k) {
    const double a = ud(rng) * std::pow(2.0, ue(rng)), b = ud(rng) * std::pow(2.0, ue(rng));
    const auto p = dd::two_prod<O1, double>(O1::set1(a), O1::set1(b));
    const auto s = dd::two_sum<O1>(O1::set1(a), O1::set1(b));
    const auto ps = dd::two_prod<O, double>(O::set1(a), O::set1(b));
    alignas(64) double hi[W], lo[W];
    O::store(hi, ps.hi);
    O::store(lo, ps.lo);
    const long double exact = static_cast<long double>(a) * static_cast<long double>(b);
    CHECK(static_cast<long double>(p.hi.v) + static_cast<long double>(p.lo.v) == exact);
    CHECK(static_cast<long double>(hi[0]) + static_cast<long double>(lo[0]) == exact);
    CHECK(static_cast<long double>(s.hi.v) + static_cast<long double>(s.lo.v) ==
          static_cast<long double>(a) + static_cast<long double>(b));
    const dd::Pair<O1> x{O1::set1(std::abs(a)), O1::set1(0.0)};
    const auto r = dd::sqrt<O1, double>(x);
    const long double root = std::sqrt(static_cast<long double>(std::abs(a)));
    CHECK(std::abs(static_cast<long double>(r.hi.v) + static_cast<long double>(r.lo.v) - root) <=
          4 * std::numeric_limits<long double>::epsilon() * root);
  }
  // power_of_two_scale == prescale_factor (gli_kernel.hpp), for normal and subnormal m.
  for (double m : {1.0, 0.75, 0.5, 0.4999, 3.0, 1e-300, 5e-324, 1e-310, 1e300, 1.7e308, 2.3e-308}) {
    CAPTURE(m);
    CHECK(topocoords::detail::power_of_two_scale(m) == topocoords::detail::prescale_factor(m));
  }
  for (float m : {1.0f, 0.3f, 1e-38f, 1e-44f, 3e38f, 7.0f}) {
    CAPTURE(m);
    CHECK(topocoords::detail::power_of_two_scale(m) == topocoords::detail::prescale_factor(m));
  }
}
