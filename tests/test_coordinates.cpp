// Tests for topocoords/coordinates.hpp: topology coordinates (w, d, c) of a writhe matrix
// (eq. 2, eq. 3, the density of section 2.2), their Jacobian, and the bad-input outcomes.
// Oracles: the definitions evaluated in high precision (__float128 where available), central
// finite differences, AutoDiff, exact symmetric cases. Real chains (helix around a line, two
// twisted strands) go through writhe_matrix (writhe.hpp).
// gcc 12 with -march=native (AVX-512) reports a false -Wmaybe-uninitialized inside Eigen's
// packet reductions (_mm512_undefined_pd), used here by sum() / maxCoeff() in checks.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>
#include <tuple>
#include <utility>

#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

#include "topocoords/coordinates.hpp"
#include "topocoords/writhe.hpp"

#if defined(TOPOCOORDS_TEST_HAVE_QUADMATH) && TOPOCOORDS_TEST_HAVE_QUADMATH
#include <quadmath.h>
#endif

namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::Vector2d;
using topocoords::density_difference;
using topocoords::topology_coordinates;
using topocoords::topology_coordinates_jacobian;
using topocoords::TopologyCoordinates;

const double kPi = 3.14159265358979323846;
const double kEps = std::numeric_limits<double>::epsilon();

// ---- high-precision oracle: the definitions, literally ------------------------------------
#if defined(TOPOCOORDS_TEST_HAVE_QUADMATH) && TOPOCOORDS_TEST_HAVE_QUADMATH
using Ref = __float128;
Ref ref_abs(Ref x) { return fabsq(x); }
Ref ref_atan2(Ref y, Ref x) { return atan2q(y, x); }
Ref ref_pi() { return acosq(Ref(-1)); }
#else
using Ref = long double;
Ref ref_abs(Ref x) { return std::fabs(x); }
Ref ref_atan2(Ref y, Ref x) { return std::atan2(y, x); }
Ref ref_pi() { return 3.141592653589793238462643383279502884L; }
#endif

struct RefCoords {
  double w, d, c1, c2;
};

// W_ij = |T_ij| / sum|T|; c = (sum W i - (n1-1)/2, sum W j - (n2-1)/2); u, v on the square;
// weighted covariance about the weighted mean; theta = atan2(2 C_uv, C_uu - C_vv)/2;
// d = theta - pi/4 wrapped into (-pi/2, pi/2]. Assumes a nonzero, anisotropic matrix.
RefCoords reference_coordinates(const MatrixXd& T) {
  const Index n1 = T.rows(), n2 = T.cols();
  Ref w = 0, A = 0;
  for (Index j = 0; j < n2; ++j)
    for (Index i = 0; i < n1; ++i) {
      w += Ref(T(i, j));
      A += ref_abs(Ref(T(i, j)));
    }
  auto u = [&](Index i) { return n1 > 1 ? Ref(2) * Ref(i) / Ref(n1 - 1) - 1 : Ref(0); };
  auto v = [&](Index j) { return n2 > 1 ? Ref(2) * Ref(j) / Ref(n2 - 1) - 1 : Ref(0); };
  Ref mi = 0, mj = 0, mu = 0, mv = 0;
  for (Index j = 0; j < n2; ++j)
    for (Index i = 0; i < n1; ++i) {
      const Ref W = ref_abs(Ref(T(i, j))) / A;
      mi += W * Ref(i);
      mj += W * Ref(j);
      mu += W * u(i);
      mv += W * v(j);
    }
  Ref cuu = 0, cvv = 0, cuv = 0;
  for (Index j = 0; j < n2; ++j)
    for (Index i = 0; i < n1; ++i) {
      const Ref W = ref_abs(Ref(T(i, j))) / A;
      cuu += W * (u(i) - mu) * (u(i) - mu);
      cvv += W * (v(j) - mv) * (v(j) - mv);
      cuv += W * (u(i) - mu) * (v(j) - mv);
    }
  Ref d = ref_atan2(2 * cuv, cuu - cvv) / 2 - ref_pi() / 4;
  if (d <= -ref_pi() / 2) d += ref_pi();
  return {double(w), double(d), double(mi - Ref(n1 - 1) / 2), double(mj - Ref(n2 - 1) / 2)};
}

MatrixXd random_matrix(std::mt19937_64& rng, Index n1, Index n2, bool mixed_signs) {
  std::uniform_real_distribution<double> U(0.05, 0.45);
  std::bernoulli_distribution negative(mixed_signs ? 0.3 : 0.0);
  MatrixXd T(n1, n2);
  for (Index j = 0; j < n2; ++j)
    for (Index i = 0; i < n1; ++i) T(i, j) = (negative(rng) ? -1.0 : 1.0) * U(rng);
  return T;
}

// ---- chains for the real-chain tests ------------------------------------------------------

// A right-handed helix of `turns` turns, radius r, total height h, around the z axis, centred
// at z = 0, with `per_turn` segments per turn: 3 x (turns * per_turn + 1).
Eigen::Matrix3Xd helix(double turns, int per_turn, double r, double h, double phase = 0) {
  const int n = static_cast<int>(turns * per_turn);
  Eigen::Matrix3Xd P(3, n + 1);
  for (int k = 0; k <= n; ++k) {
    const double s = double(k) / double(n);
    const double t = 2 * kPi * turns * s + phase;
    P.col(k) << r * std::cos(t), r * std::sin(t), h * (s - 0.5);
  }
  return P;
}

// The z axis from -L/2 to L/2, n segments: 3 x (n + 1).
Eigen::Matrix3Xd line(double L, int n) {
  Eigen::Matrix3Xd P(3, n + 1);
  for (int k = 0; k <= n; ++k) P.col(k) << 0, 0, L * (double(k) / n - 0.5);
  return P;
}

}  // namespace

// ---- exact cases ----------------------------------------------------------------------------

TEST_CASE("coordinates: writhe is the sum (eq. 2), for any sign pattern", "[coordinates]") {
  std::mt19937_64 rng(11);
  for (int rep = 0; rep < 20; ++rep) {
    const MatrixXd T = random_matrix(rng, 3 + rep % 7, 2 + rep % 5, true);
    CAPTURE(rep);
    CHECK(topology_coordinates(T).writhe == Approx(T.sum()).epsilon(10 * kEps));
  }
}

TEST_CASE("coordinates: density of a column, a row, the diagonal, the anti-diagonal",
          "[coordinates]") {
  for (Index n1 : {2, 3, 6, 9}) {
    for (Index n2 : {2, 4, 7}) {
      CAPTURE(n1, n2);
      for (Index col = 0; col < n2; ++col) {
        MatrixXd T = MatrixXd::Zero(n1, n2);
        T.col(col).setConstant(0.1);
        const auto tc = topology_coordinates(T);
        CHECK(tc.density == -kPi / 4);  // exact: C_uv = C_vv = 0, atan2(0, +) = 0
        CHECK(tc.center(1) == Approx(double(col) - double(n2 - 1) / 2).margin(8 * kEps));
      }
      for (Index row = 0; row < n1; ++row) {
        MatrixXd T = MatrixXd::Zero(n1, n2);
        T.row(row).setConstant(-0.2);
        const auto tc = topology_coordinates(T);
        CHECK(tc.density == kPi / 4);  // exact: atan2(0, -) = pi
        CHECK(tc.center(0) == Approx(double(row) - double(n1 - 1) / 2).margin(8 * kEps));
      }
    }
  }
  // A diagonal in the square's coordinates: i/(n1-1) = j/(n2-1); 5 x 9 has j = 2i.
  for (auto [n1, n2, step] : {std::tuple<Index, Index, Index>{6, 6, 1}, {5, 9, 2}, {4, 10, 3}}) {
    CAPTURE(n1, n2);
    MatrixXd D = MatrixXd::Zero(n1, n2), A = MatrixXd::Zero(n1, n2);
    for (Index i = 0; i < n1; ++i) {
      D(i, step * i) = 0.3;
      A(i, n2 - 1 - step * i) = 0.3;
    }
    CHECK(std::abs(topology_coordinates(D).density) <= 4 * kEps);
    CHECK(topology_coordinates(A).density == Approx(kPi / 2).margin(4 * kEps));
    CHECK(topology_coordinates(D).center.norm() <= 16 * kEps);
  }
}

TEST_CASE("coordinates: a single entry has its index as centre and d = -pi/4 (isotropic)",
          "[coordinates]") {
  for (Index n1 : {1, 2, 5}) {
    for (Index n2 : {1, 3, 8}) {
      for (Index i = 0; i < n1; ++i) {
        for (Index j = 0; j < n2; ++j) {
          MatrixXd T = MatrixXd::Zero(n1, n2);
          T(i, j) = (i + j) % 2 ? 0.37 : -1e-3;
          const auto tc = topology_coordinates(T);
          CAPTURE(n1, n2, i, j);
          CHECK(tc.writhe == T(i, j));
          CHECK(tc.center(0) ==
                Approx(double(i) - double(n1 - 1) / 2).margin(4 * double(n1) * kEps));
          CHECK(tc.center(1) ==
                Approx(double(j) - double(n2 - 1) / 2).margin(4 * double(n2) * kEps));
          CHECK(tc.density == -kPi / 4);
        }
      }
    }
  }
}

TEST_CASE("coordinates: isotropic distributions give d = -pi/4", "[coordinates]") {
  // A uniform square block and a centred plus sign on a square grid: C_uu = C_vv, C_uv = 0.
  MatrixXd block = MatrixXd::Zero(9, 9);
  block.block(2, 2, 4, 4).setConstant(0.01);
  CHECK(topology_coordinates(block).density == -kPi / 4);
  MatrixXd plus = MatrixXd::Zero(7, 7);
  plus.row(3).setConstant(0.05);
  plus.col(3).setConstant(0.05);
  CHECK(topology_coordinates(plus).density == -kPi / 4);
  // Non-square grid: the square's coordinates make a uniform full matrix isotropic too.
  CHECK(topology_coordinates(MatrixXd::Constant(4, 11, 0.02)).density == -kPi / 4);
}

TEST_CASE("coordinates: against the definitions in high precision", "[coordinates]") {
  std::mt19937_64 rng(2024);
  double max_w = 0, max_d = 0, max_c = 0;
  for (int rep = 0; rep < 300; ++rep) {
    const Index n1 = 1 + rep % 17, n2 = 1 + (rep / 17) % 19;
    const MatrixXd T = random_matrix(rng, n1, n2, rep % 3 == 0);
    const auto tc = topology_coordinates(T);
    const RefCoords ref = reference_coordinates(T);
    CAPTURE(rep, n1, n2);
    const double n = double(n1 * n2);
    max_w = std::max(max_w, std::abs(tc.writhe - ref.w));
    max_c =
        std::max(max_c, std::max(std::abs(tc.center(0) - ref.c1), std::abs(tc.center(1) - ref.c2)));
    CHECK(std::abs(tc.writhe - ref.w) <= 4 * n * kEps * T.cwiseAbs().sum() + 1e-300);
    CHECK(std::abs(tc.center(0) - ref.c1) <= 8 * n * kEps * double(n1));
    CHECK(std::abs(tc.center(1) - ref.c2) <= 8 * n * kEps * double(n2));
    if (n1 > 1 || n2 > 1) {
      // The density's conditioning is 1 / |(C_uu - C_vv, 2 C_uv)|: compare in those units.
      const auto J = topology_coordinates_jacobian(T);
      const double cond = std::max(1.0, J.row(1).cwiseAbs().maxCoeff() * T.cwiseAbs().sum());
      max_d = std::max(max_d, std::abs(density_difference(tc.density, ref.d)) / cond);
      CHECK(std::abs(density_difference(tc.density, ref.d)) <= 64 * n * kEps * cond);
    }
  }
  WARN("max |w - ref| " << max_w << ", max |c - ref| " << max_c << ", max |d - ref| / conditioning "
                        << max_d);
}

TEST_CASE("coordinates: symmetries (negation, scaling, transpose, reversed chains)",
          "[coordinates]") {
  std::mt19937_64 rng(5);
  for (int rep = 0; rep < 50; ++rep) {
    const Index n1 = 2 + rep % 9, n2 = 2 + rep % 6;
    const MatrixXd T = random_matrix(rng, n1, n2, rep % 2 == 0);
    const auto tc = topology_coordinates(T);
    CAPTURE(rep, n1, n2);
    const double tol = 1e-12;
    // Negation flips w only: the weights use |T|.
    const auto neg = topology_coordinates(MatrixXd(-T));
    CHECK(neg.writhe == -tc.writhe);
    CHECK(neg.density == tc.density);
    CHECK(neg.center == tc.center);
    // Scaling by a power of two changes nothing but w.
    const auto big = topology_coordinates(MatrixXd(T * 1024.0));
    CHECK(big.writhe == 1024.0 * tc.writhe);
    CHECK(std::abs(density_difference(big.density, tc.density)) <= tol);
    CHECK((big.center - tc.center).norm() <= tol);
    // Swapping the chains (transpose): c swaps, the axis mirrors about the diagonal, d -> -d.
    const auto tr = topology_coordinates(MatrixXd(T.transpose()));
    CHECK(tr.center(0) == Approx(tc.center(1)).margin(tol));
    CHECK(tr.center(1) == Approx(tc.center(0)).margin(tol));
    CHECK(std::abs(density_difference(tr.density, -tc.density)) <= 1e-9);
    // Reversing chain 1 (rows flipped): c1 -> -c1, u -> -u, so d -> pi/2 - d (mod pi).
    const auto rev = topology_coordinates(MatrixXd(T.colwise().reverse()));
    CHECK(rev.center(0) == Approx(-tc.center(0)).margin(tol));
    CHECK(rev.center(1) == Approx(tc.center(1)).margin(tol));
    CHECK(std::abs(density_difference(rev.density, kPi / 2 - tc.density)) <= 1e-9);
  }
}

// ---- bad input ------------------------------------------------------------------------------

TEST_CASE("coordinates: zero and empty matrices give (0, 0, (0, 0))", "[coordinates][bad]") {
  for (auto [n1, n2] :
       {std::pair<Index, Index>{5, 7}, {1, 1}, {1, 6}, {6, 1}, {0, 4}, {4, 0}, {0, 0}}) {
    CAPTURE(n1, n2);
    const auto tc = topology_coordinates(MatrixXd::Zero(n1, n2));
    CHECK(tc.writhe == 0);
    CHECK(tc.density == 0);
    CHECK(tc.center == Vector2d::Zero());
    const auto J = topology_coordinates_jacobian(MatrixXd::Zero(n1, n2));
    CHECK(J.rows() == 4);
    CHECK(J.cols() == n1 * n2);
    CHECK(J.row(0).isOnes());
    if (J.cols() > 0) CHECK(J.bottomRows(3).isZero(0));  // no block of an empty matrix's null data
  }
}

TEST_CASE("coordinates: NaN entries propagate to w, non-finite entries give NaN d and c",
          "[coordinates][bad]") {
  MatrixXd T = MatrixXd::Constant(4, 5, 0.1);
  T(2, 3) = std::numeric_limits<double>::quiet_NaN();
  auto tc = topology_coordinates(T);
  CHECK(std::isnan(tc.writhe));
  CHECK(std::isnan(tc.density));
  CHECK(std::isnan(tc.center(0)));
  CHECK(std::isnan(tc.center(1)));
  CHECK(topology_coordinates_jacobian(T).bottomRows(3).array().isNaN().all());
  T(2, 3) = std::numeric_limits<double>::infinity();
  tc = topology_coordinates(T);
  CHECK(tc.writhe == std::numeric_limits<double>::infinity());
  CHECK(std::isnan(tc.density));
  CHECK(std::isnan(tc.center(0)));
}

TEST_CASE("coordinates: finite input gives finite coordinates at any magnitude",
          "[coordinates][bad]") {
  std::mt19937_64 rng(99);
  for (int rep = 0; rep < 20; ++rep) {
    const MatrixXd T = random_matrix(rng, 3 + rep % 13, 2 + rep % 11, rep % 2 == 1);
    const auto tc = topology_coordinates(T);
    CAPTURE(rep);
    // Huge entries: sum|T| would overflow without the prescaling by max|T|; denormals: the
    // weights would lose every digit without it. d and c are scale-invariant.
    for (double s : {0x1p1020, 0x1p-1060, 0x1p-1070}) {
      const MatrixXd S = T * s;
      const auto ts = topology_coordinates(S);
      CAPTURE(s);
      REQUIRE(std::isfinite(ts.density));
      REQUIRE(std::isfinite(ts.center(0)));
      REQUIRE(std::isfinite(ts.center(1)));
      // Denormal entries keep only a few digits of T: compare loosely there.
      const double tol = s < 1e-300 ? 0.5 : 1e-12;
      CHECK((ts.center - tc.center).norm() <= tol * double(T.rows() + T.cols()));
      if (s > 1e-300) CHECK(std::abs(density_difference(ts.density, tc.density)) <= 1e-9);
    }
  }
  // The largest finite entries: the writhe overflows as the sum does, d and c stay finite.
  const MatrixXd H = MatrixXd::Constant(3, 3, std::numeric_limits<double>::max());
  const auto th = topology_coordinates(H);
  CHECK(th.writhe == std::numeric_limits<double>::infinity());
  CHECK(th.density == -kPi / 4);
  CHECK(th.center.norm() <= 1e-15);
}

// ---- scalar types ---------------------------------------------------------------------------

TEMPLATE_TEST_CASE("coordinates: float, double and long double agree", "[coordinates]", float,
                   double, long double) {
  using S = TestType;
  using MatS = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
  std::mt19937_64 rng(3);
  for (int rep = 0; rep < 30; ++rep) {
    const MatrixXd T = random_matrix(rng, 2 + rep % 10, 2 + rep % 7, rep % 3 == 0);
    const MatS Ts = T.cast<S>();
    const auto ts = topology_coordinates(Ts);
    const RefCoords ref = reference_coordinates(Ts.template cast<double>());
    const auto J = topology_coordinates_jacobian(T);
    const double cond = std::max(1.0, J.row(1).cwiseAbs().maxCoeff() * T.cwiseAbs().sum());
    const double eps = double(std::numeric_limits<S>::epsilon());
    const double n = double(T.size());
    CAPTURE(rep);
    CHECK(std::abs(double(ts.writhe) - ref.w) <= 4 * n * eps * T.cwiseAbs().sum() + 1e-15);
    CHECK(std::abs(double(ts.center(0)) - ref.c1) <= 8 * n * eps * double(T.rows()) + 1e-15);
    CHECK(std::abs(double(ts.center(1)) - ref.c2) <= 8 * n * eps * double(T.cols()) + 1e-15);
    CHECK(std::abs(density_difference(double(ts.density), ref.d)) <= 64 * n * eps * cond + 1e-15);
  }
}

TEST_CASE("coordinates: AutoDiff scalars give the analytic Jacobian", "[coordinates][autodiff]") {
  using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;
  std::mt19937_64 rng(8);
  for (int rep = 0; rep < 20; ++rep) {
    const Index n1 = 1 + rep % 6, n2 = 2 + rep % 5;
    const MatrixXd T = random_matrix(rng, n1, n2, rep % 2 == 0);
    Eigen::Matrix<AD, Eigen::Dynamic, Eigen::Dynamic> Ta(n1, n2);
    for (Index j = 0; j < n2; ++j)
      for (Index i = 0; i < n1; ++i)
        Ta(i, j) = AD(T(i, j), Eigen::VectorXd::Unit(n1 * n2, i + n1 * j));
    const TopologyCoordinates<AD> ta = topology_coordinates(Ta);
    const auto td = topology_coordinates(T);
    const auto J = topology_coordinates_jacobian(T);
    CAPTURE(rep, n1, n2);
    // Equal up to rounding (with -march=native the two paths contract to FMA differently).
    CHECK(ta.writhe.value() == Approx(td.writhe).margin(1e-14));
    CHECK(ta.density.value() == Approx(td.density).margin(1e-13));
    CHECK(ta.center(0).value() == Approx(td.center(0)).margin(1e-13));
    CHECK(ta.center(1).value() == Approx(td.center(1)).margin(1e-13));
    const double tol = 1e-12 * std::max(1.0, J.cwiseAbs().maxCoeff());
    CHECK((ta.writhe.derivatives().transpose() - J.row(0)).cwiseAbs().maxCoeff() <= tol);
    CHECK((ta.density.derivatives().transpose() - J.row(1)).cwiseAbs().maxCoeff() <= tol);
    CHECK((ta.center(0).derivatives().transpose() - J.row(2)).cwiseAbs().maxCoeff() <= tol);
    CHECK((ta.center(1).derivatives().transpose() - J.row(3)).cwiseAbs().maxCoeff() <= tol);
  }
}

// ---- Jacobian -------------------------------------------------------------------------------

TEST_CASE("coordinates: Jacobian against central differences", "[coordinates][jacobian]") {
  std::mt19937_64 rng(17);
  double worst = 0;
  for (int rep = 0; rep < 40; ++rep) {
    const Index n1 = 1 + rep % 8, n2 = 1 + (rep / 8) % 7 + rep % 2;
    // Entries bounded away from 0 (|T| has a kink there), mixed signs.
    const MatrixXd T = random_matrix(rng, n1, n2, true);
    const auto J = topology_coordinates_jacobian(T);
    REQUIRE(J.rows() == 4);
    REQUIRE(J.cols() == n1 * n2);
    const double h = 1e-6;
    for (Index j = 0; j < n2; ++j) {
      for (Index i = 0; i < n1; ++i) {
        MatrixXd Tp = T, Tm = T;
        Tp(i, j) += h;
        Tm(i, j) -= h;
        const auto p = topology_coordinates(Tp), m = topology_coordinates(Tm);
        Eigen::Vector4d fd(
            (p.writhe - m.writhe) / (2 * h), density_difference(p.density, m.density) / (2 * h),
            (p.center(0) - m.center(0)) / (2 * h), (p.center(1) - m.center(1)) / (2 * h));
        const Eigen::Vector4d an = J.col(i + n1 * j);
        CAPTURE(rep, n1, n2, i, j, fd.transpose(), an.transpose());
        const double scale = std::max(1.0, an.cwiseAbs().maxCoeff());
        worst = std::max(worst, (fd - an).cwiseAbs().maxCoeff() / scale);
        CHECK((fd - an).cwiseAbs().maxCoeff() <= 1e-6 * scale);
      }
    }
  }
  WARN("Jacobian vs central differences: max relative difference " << worst);
}

TEST_CASE("coordinates: Jacobian conventions where it is not differentiable",
          "[coordinates][jacobian][bad]") {
  // T_ij = 0: the mean of the one-sided derivatives, 0 in the d and c rows.
  MatrixXd T(3, 3);
  T << 0.1, 0.0, 0.2, -0.3, 0.25, 0.05, 0.15, 0.1, 0.0;
  const auto J = topology_coordinates_jacobian(T);
  CHECK(J.col(0 + 3 * 1).tail<3>().isZero(0));
  CHECK(J.col(2 + 3 * 2).tail<3>().isZero(0));
  CHECK(J(0, 3) == 1);
  // Isotropic covariance (a centred square block): the density row is 0, the centre rows are
  // not.
  MatrixXd S = MatrixXd::Zero(5, 5);
  S.block(1, 1, 3, 3).setConstant(0.3);
  const auto Js = topology_coordinates_jacobian(S);
  CHECK(Js.row(1).isZero(0));
  CHECK(Js(2, 1 + 5 * 1) == Approx(-1.0 / 2.7));
  // Across the wrap (anti-diagonal, d = pi/2) the row is the unwrapped angle's derivative:
  // the one-sided differences agree once wrapped.
  MatrixXd A = MatrixXd::Zero(5, 5);
  for (Index i = 0; i < 5; ++i) A(i, 4 - i) = 0.2 + 0.01 * double(i);
  A(0, 0) = 0.01;
  const auto Ja = topology_coordinates_jacobian(A);
  const double h = 1e-7;
  MatrixXd Ap = A, Am = A;
  Ap(1, 3) += h;
  Am(1, 3) -= h;
  const double dp = topology_coordinates(Ap).density, dm = topology_coordinates(Am).density;
  CHECK(std::abs(std::abs(topology_coordinates(A).density) - kPi / 2) < 0.05);
  const double fd = density_difference(dp, dm) / (2 * h);
  CHECK(Ja(1, 1 + 5 * 3) != 0);
  CHECK(fd == Approx(Ja(1, 1 + 5 * 3)).epsilon(1e-5));
}

// ---- real chains (Fig. 4 and 6 of the paper) ------------------------------------------------

TEST_CASE("coordinates: a right-handed helix of 3 turns around a straight chain",
          "[coordinates][chains]") {
  // A tight helix (height 1.5, radius 1) around the middle of a long line (length 40): chain 1
  // twists around one place of chain 2, the paper's I.
  const Eigen::Matrix3Xd H = helix(3, 16, 1.0, 1.5);
  const Eigen::Matrix3Xd L = line(40, 40);
  const MatrixXd T = topocoords::writhe_matrix(H, L);
  REQUIRE(T.rows() == 48);
  REQUIRE(T.cols() == 40);
  const auto tc = topology_coordinates(T);
  CHECK(tc.writhe == Approx(3.0).margin(0.1));
  CHECK(std::abs(density_difference(tc.density, -kPi / 4)) < 0.1);
  CHECK(tc.center.norm() < 0.5);
  // Swapped roles: chain 1 is the line, chain 2 the helix.
  const auto ts = topology_coordinates(topocoords::writhe_matrix(L, H));
  CHECK(ts.writhe == Approx(tc.writhe).epsilon(1e-12));
  CHECK(std::abs(density_difference(ts.density, kPi / 4)) < 0.1);
  // The mirror image (left-handed helix) has the opposite writhe.
  Eigen::Matrix3Xd Hm = H;
  Hm.row(1) *= -1;
  CHECK(topology_coordinates(topocoords::writhe_matrix(Hm, L)).writhe ==
        Approx(-tc.writhe).epsilon(1e-12));
  // Moving the helix up along the line moves the centre along chain 2 (columns), segment units.
  Eigen::Matrix3Xd Hu = H;
  Hu.row(2).array() += 8.0;
  const auto tu = topology_coordinates(topocoords::writhe_matrix(Hu, L));
  CHECK(tu.center(1) == Approx(tc.center(1) + 8.0).margin(0.3));
}

TEST_CASE("coordinates: two strands twisted around each other", "[coordinates][chains]") {
  // A double helix: both strands of radius 1 and height 12, half a turn apart in phase, 3 turns.
  const Eigen::Matrix3Xd A = helix(3, 16, 1.0, 12.0, 0.0);
  const Eigen::Matrix3Xd B = helix(3, 16, 1.0, 12.0, kPi);
  const MatrixXd T = topocoords::writhe_matrix(A, B);
  const auto tc = topology_coordinates(T);
  CHECK(std::abs(tc.density) < 0.1);
  CHECK(tc.writhe > 1.5);
  CHECK(tc.center.norm() < 0.5);
}
