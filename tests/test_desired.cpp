// Tests for topocoords/desired.hpp: the base matrix I, the operators R (rotate_density),
// Tr (translate_center), S (scale_writhe), the desired writhe matrix of eq. (4), the
// mass-conserving resampling underneath, and the bad-input outcomes.
// gcc 12 with -march=native (AVX-512) reports a false -Wmaybe-uninitialized inside Eigen's
// packet reductions (_mm512_undefined_pd), used here by sum() / maxCoeff() in checks.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>

#include <Eigen/Core>

#include "topocoords/coordinates.hpp"
#include "topocoords/desired.hpp"
#include "topocoords/writhe.hpp"

namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::Vector2d;
using topocoords::base_writhe_matrix;
using topocoords::density_difference;
using topocoords::desired_writhe_matrix;
using topocoords::rotate_density;
using topocoords::scale_writhe;
using topocoords::topology_coordinates;
using topocoords::TopologyCoordinates;
using topocoords::translate_center;

const double kPi = 3.14159265358979323846;
const double kEps = std::numeric_limits<double>::epsilon();

// The accuracy the issue asks for.
const double kWritheRel = 1e-12;
const double kDensityTol = 0.01;
const double kCenterTol = 0.05;

struct Errors {
  double writhe = 0, density = 0, center = 0;
  void add(const TopologyCoordinates<double>& got, double w, double d, const Vector2d& c) {
    writhe = std::max(writhe, std::abs(got.writhe - w) / std::abs(w));
    density = std::max(density, std::abs(density_difference(got.density, d)));
    center = std::max(center, (got.center - c).cwiseAbs().maxCoeff());
  }
};

// A target in the region the issue fixes: w in [-3, 3] away from 0, any density, centres with
// |c_k| <= 0.15 (n_k - 1).
TopologyCoordinates<double> random_target(std::mt19937_64& rng, Index n1, Index n2) {
  std::uniform_real_distribution<double> U(-1, 1);
  const double w = (U(rng) < 0 ? -1 : 1) * (0.1 + 2.9 * std::abs(U(rng)));
  return {w, kPi / 2 * U(rng),
          Vector2d(0.15 * double(n1 - 1) * U(rng), 0.15 * double(n2 - 1) * U(rng))};
}

bool all_finite(const MatrixXd& M) { return M.allFinite(); }

int g_ensure_calls = 0;
void returning_handler(const char*, const char*, const char*, int) { ++g_ensure_calls; }

}  // namespace

// ---- the base matrix I ----------------------------------------------------------------------

TEST_CASE("desired: base matrix I has the printed shape and coordinates (1, -pi/4, 0)",
          "[desired][base]") {
  for (Index n1 = 1; n1 <= 17; ++n1) {
    for (Index n2 = 1; n2 <= 17; ++n2) {
      const MatrixXd I = base_writhe_matrix(n1, n2);
      CAPTURE(n1, n2);
      REQUIRE(I.rows() == n1);
      REQUIRE(I.cols() == n2);
      if (n2 % 2 == 1) {
        CHECK(I.col(n2 / 2).isConstant(1.0 / double(n1), 0));
        CHECK(I.cwiseAbs().sum() == Approx(1.0).epsilon(4 * double(n1) * kEps));
        CHECK((I.array() != 0).count() == n1);
      } else {
        CHECK(I.col(n2 / 2 - 1).isConstant(1.0 / (2.0 * double(n1)), 0));
        CHECK(I.col(n2 / 2).isConstant(1.0 / (2.0 * double(n1)), 0));
        CHECK((I.array() != 0).count() == 2 * n1);
      }
      const auto tc = topology_coordinates(I);
      CHECK(std::abs(tc.writhe - 1.0) <= 4 * double(n1) * kEps);
      // Where the two middle columns are the whole width (n2 == 2, n1 >= 3) or side by side in
      // a single row (n1 == 1, n2 even), I is wider than tall in the square: d = +pi/4.
      const bool wide = (n2 == 2 && n1 >= 3) || (n1 == 1 && n2 % 2 == 0);
      CHECK(tc.density == Approx(wide ? kPi / 4 : -kPi / 4).margin(4 * kEps));
      CHECK(tc.center.cwiseAbs().maxCoeff() <= 8 * double(n1 + n2) * kEps);
    }
  }
  CHECK(base_writhe_matrix(0, 5).size() == 0);
  CHECK(base_writhe_matrix(5, 0).rows() == 5);
  CHECK(base_writhe_matrix<float>(4, 4).cols() == 4);
  REQUIRE_THROWS_AS(base_writhe_matrix(-1, 3), topocoords::EnsureFailure);
}

// ---- the resampling -------------------------------------------------------------------------

TEST_CASE("desired: bilinear resampling preserves each sign's total and the mean position",
          "[desired][resample]") {
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int rep = 0; rep < 200; ++rep) {
    const Index n1 = 2 + rep % 15, n2 = 2 + (rep / 15) % 13;
    MatrixXd src(n1, n2);
    for (Index j = 0; j < n2; ++j)
      for (Index i = 0; i < n1; ++i) src(i, j) = U(rng);
    const double pos_src = src.cwiseMax(0.0).sum(), neg_src = src.cwiseMin(0.0).sum();
    MatrixXd pos, neg;
    CAPTURE(rep, n1, n2);
    // A rotation never moves weight out of the square: both totals are kept to rounding.
    const double a = kPi * U(rng);
    topocoords::detail::placement::resample_parts(src, a, Vector2d(0, 0), pos, neg);
    CHECK(pos.sum() == Approx(pos_src).epsilon(16 * double(src.size()) * kEps));
    CHECK(neg.sum() == Approx(neg_src).epsilon(16 * double(src.size()) * kEps));
    CHECK((pos.array() >= 0).all());
    CHECK((neg.array() <= 0).all());
    // A shift of a matrix whose weight is away from the border: the totals are kept and the
    // weighted mean position moves by exactly the shift (bilinear weights reproduce linear
    // functions).
    MatrixXd inner = MatrixXd::Zero(n1 + 4, n2 + 4);
    inner.block(2, 2, n1, n2) = src.cwiseAbs();
    const Vector2d t(1.9 * U(rng), 1.9 * U(rng));
    topocoords::detail::placement::resample_parts(inner, 0.0, t, pos, neg);
    CHECK(neg.isZero(0));
    CHECK(pos.sum() == Approx(inner.sum()).epsilon(16 * double(inner.size()) * kEps));
    const auto before = topology_coordinates(inner), after = topology_coordinates(pos);
    CHECK((after.center - before.center - t).cwiseAbs().maxCoeff() <= 1e-12);
    // Integer shifts are exact moves; zero rotation and shift is the identity.
    topocoords::detail::placement::resample_parts(inner, 0.0, Vector2d(1, -2), pos, neg);
    CHECK(pos.block(3, 0, n1, n2) == inner.block(2, 2, n1, n2));
    topocoords::detail::placement::resample_parts(src, 0.0, Vector2d(0, 0), pos, neg);
    CHECK(pos + neg == src);
  }
}

TEST_CASE("desired: the line splat keeps the mass, puts the mean at the midpoint, is continuous",
          "[desired][resample]") {
  namespace pl = topocoords::detail::placement;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> U(0, 1);
  for (int rep = 0; rep < 300; ++rep) {
    const Index n1 = 1 + rep % 13, n2 = 1 + (rep / 13) % 11;
    const Vector2d P(U(rng) * double(n1 - 1), U(rng) * double(n2 - 1));
    const Vector2d Q =
        rep % 17 == 0 ? P : Vector2d(U(rng) * double(n1 - 1), U(rng) * double(n2 - 1));
    MatrixXd out = MatrixXd::Zero(n1, n2);
    topocoords::detail::desired_line::line_splat(out, P, Q, 2.5);
    CAPTURE(rep, n1, n2, P.transpose(), Q.transpose());
    CHECK(out.sum() == Approx(2.5).epsilon(1e-14));
    CHECK((out.array() >= 0).all());
    CHECK((topology_coordinates(out).center -
           ((P + Q) / 2 - Vector2d(double(n1 - 1), double(n2 - 1)) / 2))
              .cwiseAbs()
              .maxCoeff() <= 1e-12);
    // Continuity: moving an end by 1e-9 changes the entries by O(1e-9).
    MatrixXd moved = MatrixXd::Zero(n1, n2);
    const Vector2d Qm = (Q + Vector2d(1e-9, -1e-9))
                            .cwiseMax(0.0)
                            .cwiseMin(Vector2d(double(n1 - 1), double(n2 - 1)));
    topocoords::detail::desired_line::line_splat(moved, P, Qm, 2.5);
    CHECK((moved - out).cwiseAbs().maxCoeff() <= 1e-8);
  }
  // A column through the middle of every row is one unit per interior row, half at the ends.
  MatrixXd col = MatrixXd::Zero(5, 3);
  topocoords::detail::desired_line::line_splat(col, Vector2d(0, 1), Vector2d(4, 1), 4.0);
  CHECK(col.col(1).isApprox(Eigen::Vector<double, 5>(0.5, 1, 1, 1, 0.5)));
  CHECK(col.col(0).isZero(0));
}

TEST_CASE("desired: the square-disc rotation keeps the inf-norm radius and turns the ray",
          "[desired][resample]") {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> U(-kPi, kPi);
  for (int rep = 0; rep < 100; ++rep) {
    const Index n1 = 2 + rep % 11, n2 = 2 + rep % 7;
    const double a = U(rng);
    for (Index j = 0; j < n2; ++j) {
      for (Index i = 0; i < n1; ++i) {
        double x = 0, y = 0;
        topocoords::detail::placement::rotated_position(i, j, n1, n2, std::cos(a), std::sin(a), x,
                                                        y);
        const double u = 2.0 * double(i) / double(n1 - 1) - 1,
                     v = 2.0 * double(j) / double(n2 - 1) - 1;
        const double ur = 2.0 * x / double(n1 - 1) - 1, vr = 2.0 * y / double(n2 - 1) - 1;
        CAPTURE(rep, n1, n2, i, j, a);
        CHECK(std::max(std::abs(ur), std::abs(vr)) ==
              Approx(std::max(std::abs(u), std::abs(v))).margin(1e-14));
        if (std::max(std::abs(u), std::abs(v)) > 0) {
          const double turn = std::remainder(std::atan2(vr, ur) - std::atan2(v, u) - a, 2 * kPi);
          CHECK(std::abs(turn) <= 1e-13);
        }
      }
    }
  }
}

// ---- S --------------------------------------------------------------------------------------

TEST_CASE("desired: S scales to the writhe and leaves density and centre", "[desired][S]") {
  std::mt19937_64 rng(12);
  for (int rep = 0; rep < 40; ++rep) {
    const Index n1 = 6 + rep % 11, n2 = 6 + (rep * 7) % 11;
    const auto G = random_target(rng, n1, n2);
    const MatrixXd T = desired_writhe_matrix(n1, n2, G);
    const double w = (rep % 2 ? 1 : -1) * (0.5 + rep * 0.05);
    const MatrixXd S = scale_writhe(T, w);
    const auto before = topology_coordinates(T), after = topology_coordinates(S);
    CAPTURE(rep, n1, n2, w);
    CHECK(std::abs(after.writhe - w) <= kWritheRel * std::abs(w));
    CHECK(std::abs(density_difference(after.density, before.density)) <= 1e-12);
    CHECK((after.center - before.center).cwiseAbs().maxCoeff() <= 1e-12);
  }
  const MatrixXd I = base_writhe_matrix(5, 5);
  CHECK(scale_writhe(I, 0.0).isZero(0));
  // No scaling reaches w from a matrix of writhe 0: returned unchanged.
  MatrixXd Z(2, 2);
  Z << 0.1, -0.1, 0.2, -0.2;
  CHECK(scale_writhe(Z, 1.5) == Z);
  CHECK(scale_writhe(MatrixXd::Zero(3, 4), 2.0).isZero(0));
  CHECK(scale_writhe(MatrixXd(0, 3), 2.0).size() == 0);
}

// ---- the round trip (the accuracy) -------------------------------------------------

TEST_CASE("desired: round trip over n1, n2 in 6..16, every density, |c_k| <= 0.15 (n_k - 1)",
          "[desired][roundtrip]") {
  // Every size pair, 24 densities spanning (-pi/2, pi/2] (including pi/2 itself), the four
  // corners of the centre box and its centre, and random interior centres.
  Errors err;
  int cases = 0;
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> U(-1, 1);
  for (Index n1 = 6; n1 <= 16; ++n1) {
    for (Index n2 = 6; n2 <= 16; ++n2) {
      const double b1 = 0.15 * double(n1 - 1), b2 = 0.15 * double(n2 - 1);
      const Vector2d centres[] = {{0, 0},     {b1, b2}, {-b1, b2}, {b1, -b2},
                                  {-b1, -b2}, {b1, 0},  {0, -b2},  {b1 * U(rng), b2 * U(rng)}};
      for (int kd = 1; kd <= 24; ++kd) {
        const double d = -kPi / 2 + kPi * kd / 24;
        for (const Vector2d& c : centres) {
          const double w = (kd % 2 ? 1 : -1) * (0.1 + 2.9 * std::abs(U(rng)));
          const TopologyCoordinates<double> G{w, d, c};
          const MatrixXd T = desired_writhe_matrix(n1, n2, G);
          const auto tc = topology_coordinates(T);
          CAPTURE(n1, n2, w, d, c.transpose(), tc.writhe, tc.density, tc.center.transpose());
          REQUIRE(T.rows() == n1);
          REQUIRE(T.cols() == n2);
          CHECK(std::abs(tc.writhe - w) <= kWritheRel * std::abs(w));
          CHECK(std::abs(density_difference(tc.density, d)) <= kDensityTol);
          CHECK((tc.center - c).cwiseAbs().maxCoeff() <= kCenterTol);
          // Single-signed, as a writhe matrix of one twist is.
          CHECK((w > 0 ? (T.array() >= 0).all() : (T.array() <= 0).all()));
          err.add(tc, w, d, c);
          ++cases;
        }
      }
    }
  }
  WARN("round trip, " << cases << " targets: max writhe rel. error " << err.writhe
                      << ", max density error " << err.density << " rad, max centre error "
                      << err.center << " segments");
}

TEST_CASE("desired: the round trip holds out to |c_k| = 0.3 (n_k - 1) (docs' region)",
          "[desired][roundtrip][reachable]") {
  Errors err;
  for (Index n1 = 6; n1 <= 16; ++n1) {
    for (Index n2 = 6; n2 <= 16; ++n2) {
      const double b1 = 0.3 * double(n1 - 1), b2 = 0.3 * double(n2 - 1);
      const Vector2d centres[] = {{b1, 0},   {0, b2},  {b1, b2}, {b1, -b2},
                                  {-b1, b2}, {-b1, 0}, {0, -b2}, {-b1, -b2}};
      for (int kd = 1; kd <= 12; ++kd) {
        const double d = -kPi / 2 + kPi * kd / 12;
        for (const Vector2d& c : centres) {
          const TopologyCoordinates<double> G{-1.5, d, c};
          const auto tc = topology_coordinates(desired_writhe_matrix(n1, n2, G));
          CAPTURE(n1, n2, d, c.transpose(), tc.density, tc.center.transpose());
          CHECK(std::abs(tc.writhe + 1.5) <= kWritheRel * 1.5);
          CHECK(std::abs(density_difference(tc.density, d)) <= kDensityTol);
          CHECK((tc.center - c).cwiseAbs().maxCoeff() <= kCenterTol);
          err.add(tc, -1.5, d, c);
        }
      }
    }
  }
  WARN("round trip at |c_k| = 0.3 (n_k - 1): max density error "
       << err.density << " rad, max centre error " << err.center);
}

TEST_CASE("desired: the exact targets: I itself, a column, a row, the diagonals",
          "[desired][roundtrip]") {
  for (Index n : {6, 7, 10, 16}) {
    CAPTURE(n);
    // d = -pi/4 at the centre with w = 1 is I (the rotation by d + pi/4 = 0, nothing to trim).
    const MatrixXd I =
        desired_writhe_matrix(n, n, TopologyCoordinates<double>{1.0, -kPi / 4, {0, 0}});
    CHECK((I - base_writhe_matrix(n, n)).cwiseAbs().maxCoeff() <= 4 * kEps);
    for (double d : {-kPi / 4, 0.0, kPi / 4, kPi / 2, -kPi / 2}) {
      const MatrixXd T =
          desired_writhe_matrix(n, n + 3, TopologyCoordinates<double>{2.0, d, {0, 0}});
      const auto tc = topology_coordinates(T);
      CAPTURE(d);
      CHECK(std::abs(density_difference(tc.density, d)) <= 1e-4);
      CHECK(tc.center.cwiseAbs().maxCoeff() <= 1e-4);
      CHECK(tc.writhe == Approx(2.0).epsilon(kWritheRel));
    }
  }
}

TEMPLATE_TEST_CASE("desired: round trip in float and long double", "[desired][roundtrip]", float,
                   long double) {
  using S = TestType;
  std::mt19937_64 rng(5);
  for (int rep = 0; rep < 300; ++rep) {
    const Index n1 = 6 + rep % 11, n2 = 6 + (rep / 11) % 11;
    const auto Gd = random_target(rng, n1, n2);
    const TopologyCoordinates<S> G{S(Gd.writhe), S(Gd.density), Gd.center.cast<S>()};
    const auto T = desired_writhe_matrix(n1, n2, G);
    const auto tc = topology_coordinates(T);
    CAPTURE(rep, n1, n2, double(G.writhe), double(G.density), Gd.center.transpose());
    const S eps = std::numeric_limits<S>::epsilon();
    CHECK(std::abs(tc.writhe - G.writhe) <= S(64) * S(n1 * n2) * eps * std::abs(G.writhe));
    CHECK(std::abs(double(density_difference(tc.density, G.density))) <= kDensityTol);
    CHECK(double((tc.center - G.center).cwiseAbs().maxCoeff()) <= kCenterTol);
  }
}

// ---- each operator alone --------------------------------------------------------------------

TEST_CASE("desired: R reaches d + phi and keeps w and c, Tr reaches c and keeps w and d",
          "[desired][operators]") {
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> U(-1, 1);
  Errors er, et;
  for (int rep = 0; rep < 600; ++rep) {
    const Index n1 = 6 + rep % 11, n2 = 6 + (rep / 11) % 11;
    const auto G = random_target(rng, n1, n2);
    const MatrixXd T = desired_writhe_matrix(n1, n2, G);
    const auto g = topology_coordinates(T);
    const double phi = kPi / 2 * U(rng);
    const Vector2d c(0.15 * double(n1 - 1) * U(rng), 0.15 * double(n2 - 1) * U(rng));
    CAPTURE(rep, n1, n2, g.writhe, g.density, g.center.transpose(), phi, c.transpose());
    const auto r = topology_coordinates(rotate_density(T, phi));
    CHECK(std::abs(r.writhe - g.writhe) <= kWritheRel * std::abs(g.writhe));
    CHECK(std::abs(density_difference(r.density, g.density + phi)) <= kDensityTol);
    CHECK((r.center - g.center).cwiseAbs().maxCoeff() <= kCenterTol);
    er.add(r, g.writhe, g.density + phi, g.center);
    const auto t = topology_coordinates(translate_center(T, c));
    CHECK(std::abs(t.writhe - g.writhe) <= kWritheRel * std::abs(g.writhe));
    CHECK(std::abs(density_difference(t.density, g.density)) <= kDensityTol);
    CHECK((t.center - c).cwiseAbs().maxCoeff() <= kCenterTol);
    et.add(t, g.writhe, g.density, c);
  }
  WARN("R alone: max errors w " << er.writhe << ", d " << er.density << ", c " << er.center
                                << "; Tr alone: w " << et.writhe << ", d " << et.density << ", c "
                                << et.center);
}

TEST_CASE("desired: R and Tr on real (dense, mixed-sign) writhe matrices",
          "[desired][operators][chains]") {
  // Two wavy chains crossing: a dense writhe matrix with entries of both signs.
  const int N1 = 13, N2 = 11;
  Eigen::Matrix3Xd P1(3, N1), P2(3, N2);
  for (int k = 0; k < N1; ++k) {
    const double s = double(k) / (N1 - 1);
    P1.col(k) << 6 * s - 3, 0.6 * std::sin(5 * s), 0.4 * std::cos(7 * s);
  }
  for (int k = 0; k < N2; ++k) {
    const double s = double(k) / (N2 - 1);
    P2.col(k) << 0.5 * std::cos(4 * s), 5 * s - 2.5, 0.8 + 0.3 * std::sin(6 * s) - 1.6 * s;
  }
  const MatrixXd T = topocoords::writhe_matrix(P1, P2);
  REQUIRE(T.rows() == N1 - 1);
  REQUIRE(T.cols() == N2 - 1);
  REQUIRE((T.array() > 0).any());
  REQUIRE((T.array() < 0).any());
  const auto g = topology_coordinates(T);
  for (double phi : {-1.0, -0.3, 0.2, 0.7}) {
    const MatrixXd R = rotate_density(T, phi);
    const auto r = topology_coordinates(R);
    CAPTURE(phi, g.density, r.density, g.center.transpose(), r.center.transpose());
    CHECK(std::abs(r.writhe - g.writhe) <= 1e-12 * T.cwiseAbs().sum());
    CHECK(std::abs(density_difference(r.density, g.density + phi)) <= kDensityTol);
    CHECK((r.center - g.center).cwiseAbs().maxCoeff() <= kCenterTol);
  }
  for (const Vector2d& c : {Vector2d(1.0, -0.5), Vector2d(-1.2, 0.8)}) {
    const MatrixXd Tr = translate_center(T, c);
    const auto t = topology_coordinates(Tr);
    CAPTURE(c.transpose(), t.center.transpose(), g.density, t.density);
    CHECK(std::abs(t.writhe - g.writhe) <= 1e-12 * T.cwiseAbs().sum());
    CHECK(std::abs(density_difference(t.density, g.density)) <= kDensityTol);
    CHECK((t.center - c).cwiseAbs().maxCoeff() <= kCenterTol);
  }
}

TEST_CASE("desired: R and Tr are scale-invariant, also for huge and subnormal entries",
          "[desired][operators][bad]") {
  const MatrixXd T =
      desired_writhe_matrix(9, 7, TopologyCoordinates<double>{1.5, 0.3, {0.5, -0.4}});
  const MatrixXd R = rotate_density(T, 0.5), Tr = translate_center(T, Vector2d(-0.8, 0.6));
  for (double s : {0x1p1000, 0x1p-1000, 0x1p-1040}) {
    CAPTURE(s);
    const MatrixXd Rs = rotate_density(MatrixXd(s * T), 0.5);
    const MatrixXd Ts = translate_center(MatrixXd(s * T), Vector2d(-0.8, 0.6));
    REQUIRE(Rs.allFinite());
    REQUIRE(Ts.allFinite());
    // Exact powers of two; subnormal results keep |entry| ~ 2^-1040 * 0.2, i.e. ~40 bits.
    const double tol = s < 1e-300 ? 1e-10 : 0.0;
    CHECK((Rs / s - R).cwiseAbs().maxCoeff() <= tol);
    CHECK((Ts / s - Tr).cwiseAbs().maxCoeff() <= tol);
  }
}

// ---- outside the reachable region and bad input --------------------------------------------

TEST_CASE("desired: unreachable targets give the closest reachable matrix, never NaN",
          "[desired][reachable][bad]") {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int rep = 0; rep < 200; ++rep) {
    const Index n1 = 2 + rep % 15, n2 = 2 + (rep / 15) % 15;
    // Centres up to twice the matrix (clamped to its edge), anti-diagonal-ish densities.
    const TopologyCoordinates<double> G{2.5 * U(rng) + (U(rng) < 0 ? -0.1 : 0.1),
                                        kPi / 2 + 0.3 * U(rng),
                                        Vector2d(double(n1) * U(rng), double(n2) * U(rng))};
    const MatrixXd T = desired_writhe_matrix(n1, n2, G);
    const auto tc = topology_coordinates(T);
    CAPTURE(rep, n1, n2, G.writhe, G.density, G.center.transpose());
    REQUIRE(all_finite(T));
    CHECK(std::abs(tc.writhe - G.writhe) <= kWritheRel * std::abs(G.writhe));
    CHECK((G.writhe > 0 ? (T.array() >= 0).all() : (T.array() <= 0).all()));
    // The closest reachable by the merit max(|e_d| / 0.01, |e_c| / 0.05): never worse than the
    // first drawn angle (theta = d + pi/4, no correction for the blur).
    namespace pl = topocoords::detail::placement;
    pl::PlacementTarget<double> target;
    target.density = density_difference(G.density, 0.0);
    target.center = G.center;
    target.control_density = n1 >= 2 && n2 >= 2;
    pl::PlacementSettings<double> one;
    one.max_evaluations = 1;
    const auto start = topocoords::detail::desired_line::place_line(n1, n2, target, one);
    const auto full = topocoords::detail::desired_line::place_line(n1, n2, target);
    CHECK(full.merit <= start.merit);
    CHECK(T == scale_writhe(full.matrix, G.writhe));
    // The centre is exact (clamped to the matrix); only the density may be out of reach.
    const Vector2d half(double(n1 - 1) / 2, double(n2 - 1) / 2);
    CHECK((tc.center - G.center.cwiseMax(-half).cwiseMin(half)).cwiseAbs().maxCoeff() <= 1e-12);
  }
  // A far corner with an anti-diagonal density on a 6 x 6 grid.
  const MatrixXd T =
      desired_writhe_matrix(6, 6, TopologyCoordinates<double>{1.0, kPi / 2, {2.4, 2.4}});
  REQUIRE(all_finite(T));
  const auto tc = topology_coordinates(T);
  CHECK(tc.center(0) > 1.5);
  CHECK(tc.center(1) > 1.5);
}

TEST_CASE("desired: bad input", "[desired][bad]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  // w = 0 is the zero matrix.
  CHECK(desired_writhe_matrix(7, 9, TopologyCoordinates<double>{0.0, 0.3, {0.5, -1}}).isZero(0));
  // Non-finite targets propagate NaN.
  for (const TopologyCoordinates<double>& G :
       {TopologyCoordinates<double>{nan, 0, {0, 0}}, TopologyCoordinates<double>{1, inf, {0, 0}},
        TopologyCoordinates<double>{1, 0, {nan, 0}},
        TopologyCoordinates<double>{1, 0, {0, -inf}}}) {
    const MatrixXd T = desired_writhe_matrix(5, 6, G);
    CHECK(T.rows() == 5);
    CHECK(T.cols() == 6);
    CHECK(T.array().isNaN().all());
  }
  // Non-finite matrix entries or arguments in R, Tr, S give NaN matrices of the same shape.
  MatrixXd M = base_writhe_matrix(6, 6);
  CHECK(rotate_density(M, nan).array().isNaN().all());
  CHECK(translate_center(M, Vector2d(inf, 0)).array().isNaN().all());
  CHECK(scale_writhe(M, nan).array().isNaN().all());
  M(2, 2) = nan;
  CHECK(rotate_density(M, 0.1).array().isNaN().all());
  CHECK(translate_center(M, Vector2d(0, 0)).array().isNaN().all());
  CHECK(scale_writhe(M, 1.0).array().isNaN().all());
  // Empty sizes give empty matrices; negative sizes are a precondition failure.
  CHECK(desired_writhe_matrix(0, 5, TopologyCoordinates<double>{1, 0, {0, 0}}).size() == 0);
  CHECK(desired_writhe_matrix(4, 0, TopologyCoordinates<double>{1, 0, {0, 0}}).rows() == 4);
  CHECK(rotate_density(MatrixXd(0, 3), 0.5).size() == 0);
  CHECK(translate_center(MatrixXd(3, 0), Vector2d(1, 1)).size() == 0);
  REQUIRE_THROWS_AS(desired_writhe_matrix(-2, 5, TopologyCoordinates<double>{1, 0, {0, 0}}),
                    topocoords::EnsureFailure);
  // With a handler that returns, a failed precondition still gives an empty matrix, no UB.
  const auto previous = topocoords::set_ensure_handler(&returning_handler);
  g_ensure_calls = 0;
  CHECK(desired_writhe_matrix(-1, 4, TopologyCoordinates<double>{1, 0, {0, 0}}).size() == 0);
  CHECK(base_writhe_matrix(3, -4).size() == 0);
  CHECK(g_ensure_calls == 2);
  topocoords::set_ensure_handler(previous);
  // A zero matrix stays zero under R and Tr.
  CHECK(rotate_density(MatrixXd::Zero(5, 5), 0.4).isZero(0));
  CHECK(translate_center(MatrixXd::Zero(5, 5), Vector2d(1, 1)).isZero(0));
}

TEST_CASE("desired: 1 x n and n x 1 sizes", "[desired][bad]") {
  for (Index n : {1, 2, 5, 12}) {
    CAPTURE(n);
    // n x 1: one column; the density is -pi/4 whatever the target, the centre moves along it.
    const double b = 0.15 * double(n - 1);
    const MatrixXd C = desired_writhe_matrix(n, 1, TopologyCoordinates<double>{1.5, 0.3, {b, 4}});
    REQUIRE(C.rows() == n);
    REQUIRE(C.cols() == 1);
    const auto tc = topology_coordinates(C);
    CHECK(tc.writhe == Approx(1.5).epsilon(kWritheRel));
    CHECK(tc.density == -kPi / 4);
    CHECK(std::abs(tc.center(0) - b) <= kCenterTol);
    CHECK(tc.center(1) == 0);
    // 1 x n: I is a single entry (odd n) or two (even n); only the centre along the row moves.
    const MatrixXd R = desired_writhe_matrix(1, n, TopologyCoordinates<double>{-2.0, 0.3, {3, -b}});
    REQUIRE(R.rows() == 1);
    const auto tr = topology_coordinates(R);
    CHECK(tr.writhe == Approx(-2.0).epsilon(kWritheRel));
    CHECK(std::abs(tr.center(1) + b) <= kCenterTol);
    CHECK(tr.center(0) == 0);
    // R on a single row or column only restores the centre.
    const auto rr = topology_coordinates(rotate_density(R, 0.7));
    CHECK(rr.writhe == Approx(-2.0).epsilon(kWritheRel));
    CHECK(std::abs(rr.center(1) - tr.center(1)) <= kCenterTol);
  }
}
