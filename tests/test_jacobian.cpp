// Tests for topocoords/jacobian.hpp: point Jacobians of writhe matrices against central
// differences and AutoDiff, their layout, the blocked and sparse forms, and the chain rule to
// generalised coordinates (independent and shared q).
// gcc 12 with -march=native (AVX-512) reports a false -Wmaybe-uninitialized inside Eigen's
// matrix-product kernels (_mm512_undefined_pd in its packet transposes), used here by the dense
// reference products.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <catch2/catch.hpp>

#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "support/counting_new.hpp"
#include "topocoords/jacobian.hpp"
#include "topocoords/kernel_target.hpp"
#include "topocoords/parallel.hpp"

namespace {

using Mat3X = Eigen::Matrix3Xd;
using MatX = Eigen::MatrixXd;
constexpr double kEps = std::numeric_limits<double>::epsilon();

Mat3X random_points(std::mt19937_64& rng, int n_points) {
  std::uniform_real_distribution<double> ud(-1, 1);
  Mat3X P(3, n_points);
  for (int k = 0; k < n_points; ++k) {
    P.col(k) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
  }
  return P;
}

Mat3X random_walk(std::mt19937_64& rng, int n, double step) {
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(-1, 1);
  Mat3X P(3, n + 1);
  P.col(0) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
  for (int k = 1; k <= n; ++k) {
    P.col(k) = P.col(k - 1) + step * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
  }
  return P;
}

/// vec(writhe_matrix) as a function of all coordinates x = [vec(P1); vec(P2)] (3 per point).
Eigen::VectorXd vec_writhe(const Mat3X& P1, const Mat3X& P2) {
  const MatX T = topocoords::writhe_matrix(P1, P2);
  return Eigen::Map<const Eigen::VectorXd>(T.data(), T.size());
}

/// Central differences of vec(T) with respect to every coordinate; the layout of the library.
MatX numeric_jacobian(const Mat3X& P1, const Mat3X& P2, double h) {
  const Eigen::Index N1 = P1.cols(), N2 = P2.cols();
  MatX J((N1 - 1) * (N2 - 1), 3 * (N1 + N2));
  for (Eigen::Index k = 0; k < N1 + N2; ++k) {
    for (int x = 0; x < 3; ++x) {
      Mat3X A1 = P1, B1 = P1, A2 = P2, B2 = P2;
      if (k < N1) {
        A1(x, k) += h;
        B1(x, k) -= h;
      } else {
        A2(x, k - N1) += h;
        B2(x, k - N1) -= h;
      }
      J.col(3 * k + x) = (vec_writhe(A1, A2) - vec_writhe(B1, B2)) / (2 * h);
    }
  }
  return J;
}

double max_abs(const MatX& A) { return A.size() == 0 ? 0.0 : A.cwiseAbs().maxCoeff(); }

}  // namespace

TEST_CASE("writhe_matrix_jacobian: layout, central differences", "[jacobian]") {
  std::mt19937_64 rng(21);
  const Mat3X P1 = random_walk(rng, 6, 0.5);
  const Mat3X P2 = random_walk(rng, 5, 0.5);
  const MatX J = topocoords::writhe_matrix_jacobian(P1, P2);
  REQUIRE(J.rows() == 6 * 5);
  REQUIRE(J.cols() == 3 * (7 + 6));
  // Row i + n1*j, columns 3k + xyz over P1's points then P2's: segment_gli_gradient (the
  // batched closed form agrees with it to rounding).
  for (Eigen::Index j = 0; j < 5; ++j) {
    for (Eigen::Index i = 0; i < 6; ++i) {
      const Eigen::Matrix<double, 12, 1> g =
          topocoords::segment_gli_gradient(P1.col(i), P1.col(i + 1), P2.col(j), P2.col(j + 1));
      const Eigen::Index r = i + 6 * j;
      const Eigen::Index pts[4] = {i, i + 1, 7 + j, 7 + j + 1};
      const double scale = g.cwiseAbs().maxCoeff();
      double others = 0;
      for (Eigen::Index c = 0; c < J.cols(); ++c) {
        const Eigen::Index k = c / 3;
        const int q = k == pts[0] ? 0 : k == pts[1] ? 1 : k == pts[2] ? 2 : k == pts[3] ? 3 : -1;
        if (q < 0) {
          others = std::max(others, std::abs(J(r, c)));
        } else {
          CAPTURE(i, j, c);
          CHECK(std::abs(J(r, c) - g(3 * q + static_cast<int>(c % 3))) <= 256 * kEps * scale);
        }
      }
      CHECK(others == 0.0);
    }
  }
  const MatX Jn = numeric_jacobian(P1, P2, 1e-6);
  const double err = max_abs(J - Jn);
  CAPTURE(err, max_abs(J));
  CHECK(err <= 1e-7 * std::max(1.0, max_abs(J)));
}

TEST_CASE("writhe_matrix_jacobian: equals AutoDiff through writhe_matrix", "[jacobian]") {
  std::mt19937_64 rng(22);
  const Mat3X P1 = random_walk(rng, 4, 0.6);
  const Mat3X P2 = random_walk(rng, 5, 0.6);
  using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;
  const Eigen::Index N1 = P1.cols(), N2 = P2.cols(), nx = 3 * (N1 + N2);
  Eigen::Matrix<AD, 3, Eigen::Dynamic> A1(3, N1), A2(3, N2);
  for (Eigen::Index k = 0; k < N1 + N2; ++k) {
    for (int x = 0; x < 3; ++x) {
      const double v = k < N1 ? P1(x, k) : P2(x, k - N1);
      AD a(v, static_cast<int>(nx), static_cast<int>(3 * k + x));
      if (k < N1) {
        A1(x, k) = a;
      } else {
        A2(x, k - N1) = a;
      }
    }
  }
  const Eigen::Matrix<AD, Eigen::Dynamic, Eigen::Dynamic> T = topocoords::writhe_matrix(A1, A2);
  const MatX J = topocoords::writhe_matrix_jacobian(P1, P2);
  double err = 0;
  for (Eigen::Index j = 0; j < T.cols(); ++j) {
    for (Eigen::Index i = 0; i < T.rows(); ++i) {
      const Eigen::Index r = i + T.rows() * j;
      err = std::max(err, (J.row(r).transpose() - T(i, j).derivatives()).cwiseAbs().maxCoeff());
    }
  }
  CAPTURE(err);
  CHECK(err <= 1e-12 * std::max(1.0, max_abs(J)));
  // And the AutoDiff-typed Jacobian function itself runs (generic path) and agrees.
  Eigen::Matrix<long double, 3, Eigen::Dynamic> L1 = P1.cast<long double>(),
                                                L2 = P2.cast<long double>();
  const auto JL = topocoords::writhe_matrix_jacobian(L1, L2);
  CHECK(max_abs((JL.cast<double>() - J).eval()) <= 1e-13 * std::max(1.0, max_abs(J)));
}

TEST_CASE("writhe gradients: blocked and sparse forms equal the dense Jacobian", "[jacobian]") {
  std::mt19937_64 rng(23);
  const Mat3X P1 = random_walk(rng, 9, 0.4);
  const Mat3X P2 = random_walk(rng, 7, 0.4);
  const topocoords::WritheGradients<double> G = topocoords::writhe_matrix_gradients(P1, P2);
  REQUIRE(G.n1 == 9);
  REQUIRE(G.n2 == 7);
  REQUIRE(G.rows() == 63);
  REQUIRE(G.g.rows() == 63);
  REQUIRE(G.second_offset == 10);
  REQUIRE(G.num_points == 18);
  CHECK(G.point_index(3 + 9 * 5, 0) == 3);
  CHECK(G.point_index(3 + 9 * 5, 1) == 4);
  CHECK(G.point_index(3 + 9 * 5, 2) == 15);
  CHECK(G.point_index(3 + 9 * 5, 3) == 16);
  const MatX J = topocoords::writhe_matrix_jacobian(P1, P2);
  CHECK(topocoords::to_dense_jacobian(G) == J);
  const Eigen::SparseMatrix<double, Eigen::RowMajor> S =
      topocoords::writhe_matrix_jacobian_sparse(P1, P2);
  CHECK(S.rows() == J.rows());
  CHECK(S.cols() == J.cols());
  CHECK(S.nonZeros() <= 12 * 63);
  CHECK(MatX(S) == J);
  // The _into form reuses the sparse storage.
  Eigen::SparseMatrix<double, Eigen::RowMajor> S2;
  topocoords::to_sparse_jacobian_into(G, S2);
  const double* values = S2.valuePtr();
  topocoords::to_sparse_jacobian_into(G, S2);
  CHECK(S2.valuePtr() == values);
  CHECK(MatX(S2) == J);
  // The _into form reuses the buffer.
  topocoords::WritheGradients<double> H;
  topocoords::writhe_matrix_gradients_into(P1, P2, H);
  const double* before = H.g.data();
  const Mat3X R1 = P1.rowwise().reverse(), R2 = P2.rowwise().reverse();
  topocoords::writhe_matrix_gradients_into(R1, R2, H);  // same sizes
  CHECK(H.g.data() == before);
  CHECK(H.n1 == 9);
  CHECK(H.n2 == 7);
}

TEST_CASE("writhe chain rule: independent and shared q equal the dense product", "[jacobian]") {
  std::mt19937_64 rng(24);
  std::normal_distribution<double> nd;
  const Mat3X P1 = random_walk(rng, 8, 0.4);
  const Mat3X P2 = random_walk(rng, 6, 0.4);
  const Eigen::Index N1 = 9, N2 = 7;
  const Eigen::Index nq1 = 5, nq2 = 4;
  MatX J1(3 * N1, nq1), J2(3 * N2, nq2);
  for (Eigen::Index c = 0; c < J1.size(); ++c) {
    J1.data()[c] = nd(rng);
  }
  for (Eigen::Index c = 0; c < J2.size(); ++c) {
    J2.data()[c] = nd(rng);
  }
  const MatX J = topocoords::writhe_matrix_jacobian(P1, P2);
  MatX blockdiag = MatX::Zero(3 * (N1 + N2), nq1 + nq2);
  blockdiag.topLeftCorner(3 * N1, nq1) = J1;
  blockdiag.bottomRightCorner(3 * N2, nq2) = J2;
  const MatX expected = J * blockdiag;
  const MatX got = topocoords::writhe_matrix_jacobian_q(P1, P2, J1, J2);
  REQUIRE(got.rows() == 48);
  REQUIRE(got.cols() == nq1 + nq2);
  CHECK(max_abs(got - expected) <= 1e-13 * std::max(1.0, max_abs(expected)));
  // Shared q (two arms of one body): dP1/dq and dP2/dq with the same nq.
  MatX K2(3 * N2, nq1);
  for (Eigen::Index c = 0; c < K2.size(); ++c) {
    K2.data()[c] = nd(rng);
  }
  MatX stacked(3 * (N1 + N2), nq1);
  stacked << J1, K2;
  const MatX shared = topocoords::writhe_matrix_jacobian_q_shared(P1, P2, J1, K2);
  CHECK(max_abs(shared - J * stacked) <= 1e-13 * std::max(1.0, max_abs(shared)));
  // From precomputed gradients into caller storage.
  const auto G = topocoords::writhe_matrix_gradients(P1, P2);
  MatX out(48, nq1 + nq2);
  topocoords::writhe_jacobian_q_into(G, J1, J2, out);
  CHECK(out == got);
  // Wrong shapes are preconditions.
  REQUIRE_THROWS_AS(topocoords::writhe_jacobian_q(G, J2, J1), topocoords::EnsureFailure);
  MatX bad(47, nq1 + nq2);
  REQUIRE_THROWS_AS(topocoords::writhe_jacobian_q_into(G, J1, J2, bad), topocoords::EnsureFailure);
  REQUIRE_THROWS_AS(topocoords::writhe_jacobian_q_shared(G, J1, J2), topocoords::EnsureFailure);
}

TEST_CASE("self-writhe Jacobian: differences, symmetry of blocks, shared chain rule",
          "[jacobian]") {
  std::mt19937_64 rng(25);
  std::normal_distribution<double> nd;
  Mat3X P = random_walk(rng, 7, 0.6);
  const Eigen::Index N = P.cols(), n = N - 1;
  const MatX J = topocoords::self_writhe_matrix_jacobian(P);
  REQUIRE(J.rows() == n * n);
  REQUIRE(J.cols() == 3 * N);
  const double h = 1e-6;
  MatX Jn(n * n, 3 * N);
  for (Eigen::Index k = 0; k < N; ++k) {
    for (int x = 0; x < 3; ++x) {
      Mat3X A = P, B = P;
      A(x, k) += h;
      B(x, k) -= h;
      const MatX d =
          (topocoords::self_writhe_matrix(A) - topocoords::self_writhe_matrix(B)) / (2 * h);
      Jn.col(3 * k + x) = Eigen::Map<const Eigen::VectorXd>(d.data(), d.size());
    }
  }
  CHECK(max_abs(J - Jn) <= 1e-7 * std::max(1.0, max_abs(J)));
  // The sparse form merges the coinciding points of neighbours.
  const auto Gs = topocoords::self_writhe_matrix_gradients(P);
  CHECK(MatX(topocoords::to_sparse_jacobian(Gs)) == J);
  // Rows of the diagonal and of neighbours are zero.
  for (Eigen::Index i = 0; i < n; ++i) {
    CHECK(J.row(i + n * i).cwiseAbs().maxCoeff() == 0.0);
    if (i + 1 < n) {
      CHECK(J.row(i + n * (i + 1)).cwiseAbs().maxCoeff() == 0.0);
    }
  }
  // Row (j, i) equals row (i, j).
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::Index i = 0; i < n; ++i) {
      CHECK(J.row(i + n * j) == J.row(j + n * i));
    }
  }
  const auto G = topocoords::self_writhe_matrix_gradients(P);
  CHECK(G.second_offset == 0);
  CHECK(G.num_points == N);
  MatX Jq(3 * N, 6);
  for (Eigen::Index c = 0; c < Jq.size(); ++c) {
    Jq.data()[c] = nd(rng);
  }
  const MatX viaq = topocoords::writhe_jacobian_q_shared(G, Jq, Jq);
  CHECK(max_abs(viaq - J * Jq) <= 1e-13 * std::max(1.0, max_abs(viaq)));
}

TEST_CASE("writhe gradients: non-finite points give NaN rows, bad input", "[jacobian]") {
  std::mt19937_64 rng(26);
  Mat3X P1 = random_walk(rng, 4, 0.5);
  const Mat3X P2 = random_walk(rng, 3, 0.5);
  P1(1, 2) = std::numeric_limits<double>::quiet_NaN();  // rows of segments 1, 2
  const auto G = topocoords::writhe_matrix_gradients(P1, P2);
  for (Eigen::Index j = 0; j < 3; ++j) {
    for (Eigen::Index i = 0; i < 4; ++i) {
      const bool bad = i == 1 || i == 2;
      CAPTURE(i, j);
      CHECK(G.g.row(i + 4 * j).array().isNaN().all() == bad);
      CHECK(G.g.row(i + 4 * j).array().isFinite().all() == !bad);
    }
  }
  // Self-writhe gradients: the NaN point's segments only (and the structural zeros).
  Mat3X Q = random_walk(rng, 8, 0.5);
  Q(0, 4) = std::numeric_limits<double>::infinity();  // segments 3 and 4
  const auto S = topocoords::self_writhe_matrix_gradients(Q);
  for (Eigen::Index j = 0; j < 8; ++j) {
    for (Eigen::Index i = 0; i < 8; ++i) {
      const bool structural_zero = std::abs(i - j) <= 1;
      const bool bad = !structural_zero && (i == 3 || i == 4 || j == 3 || j == 4);
      CAPTURE(i, j);
      CHECK(S.g.row(i + 8 * j).array().isNaN().all() == bad);
      if (!bad) {
        CHECK(S.g.row(i + 8 * j).array().isFinite().all());
      }
    }
  }
  const Mat3X none(3, 0);
  REQUIRE_THROWS_AS(topocoords::writhe_matrix_gradients(none, P2), topocoords::EnsureFailure);
  REQUIRE_THROWS_AS(topocoords::writhe_matrix_jacobian(P2, none), topocoords::EnsureFailure);
  REQUIRE_THROWS_AS(topocoords::self_writhe_matrix_jacobian(none), topocoords::EnsureFailure);
  // One-point chains: empty Jacobians with the right number of columns.
  const MatX E = topocoords::writhe_matrix_jacobian(Mat3X(P2.leftCols(1)), P2);
  CHECK(E.rows() == 0);
  CHECK(E.cols() == 3 * 5);
}

TEST_CASE("writhe gradients: batched kernel equals segment_gli_gradient (double, float)",
          "[jacobian]") {
  std::mt19937_64 rng(27);
  // Dense random segments (many near-touching edges: both kernel paths) and chains with shared
  // points (exact zero rows from the scalar path).
  Mat3X P1 = random_points(rng, 41), P2 = random_walk(rng, 50, 0.3);
  P2.col(7) = P1.col(3);
  topocoords::WritheWorkspace<double> ws;
  topocoords::WritheGradients<double> G;
  topocoords::writhe_matrix_gradients_into(P1, P2, G, ws);
  CHECK(ws.last_recomputed() > 0);
  CHECK(ws.last_recomputed() < G.rows() / 4);
  double worst = 0;
  for (Eigen::Index j = 0; j < 50; ++j) {
    for (Eigen::Index i = 0; i < 40; ++i) {
      const Eigen::Matrix<double, 12, 1> g =
          topocoords::segment_gli_gradient(P1.col(i), P1.col(i + 1), P2.col(j), P2.col(j + 1));
      const Eigen::Matrix<double, 12, 1> b = G.g.row(i + 40 * j).transpose();
      const double rel = (b - g).cwiseAbs().maxCoeff() / std::max(1e-300, g.cwiseAbs().maxCoeff());
      CAPTURE(i, j, rel);
      if (g.cwiseAbs().maxCoeff() == 0) {
        CHECK(b.cwiseAbs().maxCoeff() == 0.0);
      } else {
        CHECK(rel <= 1e-12);
      }
      worst = std::max(worst, g.cwiseAbs().maxCoeff() == 0 ? 0.0 : rel);
    }
  }
  CAPTURE(worst);
  CHECK(worst <= 1e-12);
  // Float: relative to the double gradient of the same (float) inputs.
  const Eigen::Matrix3Xf F1 = P1.cast<float>(), F2 = P2.cast<float>();
  const auto Gf = topocoords::writhe_matrix_gradients(F1, F2);
  const auto Gd =
      topocoords::writhe_matrix_gradients(Mat3X(F1.cast<double>()), Mat3X(F2.cast<double>()));
  double worst_f = 0;
  for (Eigen::Index r = 0; r < Gd.rows(); ++r) {
    const double m = Gd.g.row(r).cwiseAbs().maxCoeff();
    if (m == 0) {
      continue;
    }
    worst_f =
        std::max(worst_f, (Gf.g.row(r).cast<double>() - Gd.g.row(r)).cwiseAbs().maxCoeff() / m);
  }
  CAPTURE(worst_f);
  CHECK(worst_f <= 1e3 * std::numeric_limits<float>::epsilon());
  // Scale invariance: T is homogeneous of degree 0, so dT/dx scales by 1/s (exactly for 2^k).
  const auto Gs = topocoords::writhe_matrix_gradients(Mat3X(std::ldexp(1.0, 300) * P1),
                                                      Mat3X(std::ldexp(1.0, 300) * P2));
  CHECK(Gs.g == std::ldexp(1.0, -300) * G.g);
}

TEST_CASE("writhe gradients: every kernel target equals segment_gli_gradient, targets agree",
          "[jacobian][targets]") {
  using topocoords::KernelTarget;
  std::mt19937_64 rng(81);
  Mat3X P1 = random_points(rng, 37), P2 = random_walk(rng, 45, 0.3);
  P2.col(9) = P1.col(5);  // a shared point: exact zero rows
  const Mat3X S = random_walk(rng, 60, 0.25);
  const KernelTarget before = topocoords::writhe_kernel_target();
  std::vector<MatX> pair, self;
  for (const auto t : {KernelTarget::Build, KernelTarget::Avx2Fma, KernelTarget::Avx512}) {
    if (!topocoords::set_writhe_kernel_target(t)) {
      continue;  // not in this build or not on this CPU (test_writhe reports which)
    }
    CAPTURE(static_cast<int>(t));
    const auto G = topocoords::writhe_matrix_gradients(P1, P2);
    double worst = 0;
    for (Eigen::Index j = 0; j < P2.cols() - 1; ++j) {
      for (Eigen::Index i = 0; i < P1.cols() - 1; ++i) {
        const Eigen::Matrix<double, 12, 1> g =
            topocoords::segment_gli_gradient(P1.col(i), P1.col(i + 1), P2.col(j), P2.col(j + 1));
        const Eigen::Matrix<double, 12, 1> b = G.g.row(i + (P1.cols() - 1) * j).transpose();
        const double m = g.cwiseAbs().maxCoeff();
        if (m == 0) {
          CHECK(b.cwiseAbs().maxCoeff() == 0.0);
        } else {
          worst = std::max(worst, (b - g).cwiseAbs().maxCoeff() / m);
        }
      }
    }
    CAPTURE(worst);
    CHECK(worst <= 1e-12);
    pair.push_back(G.g);
    self.push_back(topocoords::self_writhe_matrix_gradients(S).g);
  }
  topocoords::set_writhe_kernel_target(before);
  REQUIRE(!pair.empty());
  for (std::size_t k = 1; k < pair.size(); ++k) {
    for (const auto* v : {&pair, &self}) {
      const MatX& a = (*v)[0];
      const MatX& b = (*v)[k];
      for (Eigen::Index r = 0; r < a.rows(); ++r) {
        const double m = a.row(r).cwiseAbs().maxCoeff();
        CAPTURE(r, m);
        CHECK((b.row(r) - a.row(r)).cwiseAbs().maxCoeff() <= 1e-12 * m);
      }
    }
  }
}

TEST_CASE("writhe gradients: every size 1..14 x 1..14 equals segment_gli_gradient", "[jacobian]") {
  // Vector tails are padded lanes with masked stores: every size, and nothing written outside.
  std::mt19937_64 rng(28);
  double worst = 0;
  for (int n1 = 1; n1 <= 14; ++n1) {
    for (int n2 = 1; n2 <= 14; ++n2) {
      const Mat3X P1 = (n1 + n2) % 2 ? random_walk(rng, n1, 0.4) : random_points(rng, n1 + 1);
      const Mat3X P2 = random_walk(rng, n2, 0.4);
      topocoords::WritheWorkspace<double> ws;
      topocoords::WritheGradients<double> G;
      topocoords::writhe_matrix_gradients_into(P1, P2, G, ws);
      REQUIRE(G.rows() == n1 * n2);
      for (Eigen::Index j = 0; j < n2; ++j) {
        for (Eigen::Index i = 0; i < n1; ++i) {
          const Eigen::Matrix<double, 12, 1> g =
              topocoords::segment_gli_gradient(P1.col(i), P1.col(i + 1), P2.col(j), P2.col(j + 1));
          const Eigen::Matrix<double, 12, 1> b = G.g.row(i + n1 * j).transpose();
          const double scale = std::max(1e-300, g.cwiseAbs().maxCoeff());
          const double rel = (b - g).cwiseAbs().maxCoeff() / scale;
          CAPTURE(n1, n2, i, j, rel);
          CHECK(rel <= 1e-12);
          worst = std::max(worst, rel);
        }
      }
    }
  }
  WARN("gradients, sizes 1..14: max relative difference to segment_gli_gradient " << worst);
}

TEST_CASE("writhe gradients: the parallel path is bit-identical to the serial one",
          "[jacobian][determinism][parallel]") {
  std::mt19937_64 rng(29);
  const Mat3X P1 = random_points(rng, 171), P2 = random_points(rng, 151);
  const Mat3X P = random_points(rng, 160);
  topocoords::WritheWorkspace<double> serial;
  topocoords::WritheGradients<double> G0, S0;
  topocoords::writhe_matrix_gradients_into(P1, P2, G0, serial);
  REQUIRE(serial.last_recomputed() > 0);
  topocoords::self_writhe_matrix_gradients_into(P, S0, serial);
  for (int threads : {2, 3, 5}) {
    for (int per : {1, 4, 60}) {  // 60: tasks of one to three columns
      topocoords::ParallelSettings par;
      par.threads = threads;
      par.tasks_per_thread = per;
      par.min_pairs = 0;
      topocoords::WritheWorkspace<double> ws;
      ws.set_parallel(par);
      topocoords::WritheGradients<double> G, S;
      topocoords::writhe_matrix_gradients_into(P1, P2, G, ws);
      topocoords::self_writhe_matrix_gradients_into(P, S, ws);
      CAPTURE(threads, per);
      CHECK((G.g.array() == G0.g.array()).all());
      CHECK((S.g.array() == S0.g.array()).all());
      CHECK(ws.last_recomputed() == serial.last_recomputed());
    }
  }
}

TEST_CASE("writhe gradients: no allocation once G and the workspace are warm", "[jacobian][alloc]") {
  std::mt19937_64 rng(30);
  const Mat3X P1 = random_points(rng, 60), P2 = random_walk(rng, 50, 0.3);
  topocoords::WritheWorkspace<double> ws;
  topocoords::WritheGradients<double> G, S;
  topocoords::writhe_matrix_gradients_into(P1, P2, G, ws);
  topocoords::self_writhe_matrix_gradients_into(P1, S, ws);
  const long before = g_new_calls;
  for (int k = 0; k < 3; ++k) {
    topocoords::writhe_matrix_gradients_into(P1, P2, G, ws);
    topocoords::self_writhe_matrix_gradients_into(P1, S, ws);
  }
  CHECK(g_new_calls - before == 0);
}

// The two chain-rule kernels (detail::accumulate_chain, column-major out, and
// detail::chain_rule_rows, row-major out, the step's) against the dense product
// d vec(T)/d(points) * dP/dq, per scalar type: independent chains (one constant), a shared q, a
// self-writhe matrix, and chains longer than one staged block of accumulate_chain (64 points)
// and than one block of columns of T.
TEMPLATE_TEST_CASE("chain rule kernels match the dense product", "[jacobian][chain_rule]", float,
                   double, long double) {
  using S = TestType;
  using M = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
  using RowM = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using P3 = Eigen::Matrix<S, 3, Eigen::Dynamic>;
  const S eps = std::numeric_limits<S>::epsilon();
  std::mt19937_64 rng(31);
  std::normal_distribution<double> nd;
  auto random_matrix = [&](Eigen::Index r, Eigen::Index c) {
    M A(r, c);
    for (Eigen::Index k = 0; k < A.size(); ++k) A.data()[k] = static_cast<S>(nd(rng));
    return A;
  };
  auto largest = [](const M& A) { return A.size() == 0 ? S(0) : A.cwiseAbs().maxCoeff(); };
  struct Shape {
    int N1, N2, nq1, nq2;
  };
  for (const Shape sh : {Shape{2, 2, 1, 1}, Shape{13, 13, 36, 36}, Shape{9, 5, 7, 0},
                         Shape{70, 11, 5, 9}, Shape{4, 90, 3, 4}}) {
    CAPTURE(sh.N1, sh.N2, sh.nq1, sh.nq2);
    const P3 P1 = random_walk(rng, sh.N1 - 1, 0.4).template cast<S>();
    const P3 P2 = (random_walk(rng, sh.N2 - 1, 0.4).colwise() + Eigen::Vector3d(0.3, 0.1, 0)).template cast<S>();
    const auto G = topocoords::writhe_matrix_gradients(P1, P2);
    const M D = topocoords::to_dense_jacobian(G);
    const M J1 = random_matrix(3 * sh.N1, sh.nq1), J2 = random_matrix(3 * sh.N2, sh.nq2);
    M blockdiag = M::Zero(3 * (sh.N1 + sh.N2), sh.nq1 + sh.nq2);
    blockdiag.topLeftCorner(3 * sh.N1, sh.nq1) = J1;
    blockdiag.bottomRightCorner(3 * sh.N2, sh.nq2) = J2;
    const M expected = D * blockdiag;
    // rounding of 12-term sums, in the kernels and in the reference
    const S scale = 12 * largest(D) * std::max(largest(J1), largest(J2));
    const S tol = 64 * eps * std::max(S(1), scale);
    // accumulate_chain, written (overwrite) and added to what out holds
    M out = M::Constant(G.rows(), sh.nq1 + sh.nq2, S(7));
    topocoords::detail::accumulate_chain(G, 0, J1, out, 0, true);
    topocoords::detail::accumulate_chain(G, 1, J2, out, sh.nq1, true);
    CHECK(largest(out - expected) <= tol);
    M added = M::Constant(G.rows(), sh.nq1 + sh.nq2, S(1));
    topocoords::detail::accumulate_chain(G, 0, J1, added, 0);
    topocoords::detail::accumulate_chain(G, 1, J2, added, sh.nq1);
    CHECK(largest(added - (expected.array() + S(1)).matrix()) <= tol + 4 * eps);
    // chain_rule_rows into a row-major out (every entry written), from row-major J
    const RowM R1 = J1, R2 = J2;
    RowM rows = RowM::Constant(G.rows(), sh.nq1 + sh.nq2, S(7));
    topocoords::detail::chain_rule_rows(G, R1, R2, false, rows);
    CHECK(largest(M(rows) - expected) <= tol);
    // the two kernels sum each entry's terms in the same order
    CHECK(largest(M(rows) - out) <= 4 * eps * std::max(S(1), scale));
    // a shared q: both chains' terms in the same columns
    const M K2 = random_matrix(3 * sh.N2, sh.nq1);
    M stacked(3 * (sh.N1 + sh.N2), sh.nq1);
    stacked << J1, K2;
    const M expected_shared = D * stacked;
    const S shared_tol = 64 * eps * std::max(S(1), 12 * largest(D) * std::max(largest(J1), largest(K2)));
    const RowM RK2 = K2;
    RowM shared = RowM::Constant(G.rows(), sh.nq1, S(7));
    topocoords::detail::chain_rule_rows(G, R1, RK2, true, shared);
    CHECK(largest(M(shared) - expected_shared) <= shared_tol);
    M shared_columns = topocoords::writhe_jacobian_q_shared(G, J1, K2);
    CHECK(largest(shared_columns - expected_shared) <= shared_tol);
  }
  // a self-writhe matrix (one chain, both segments move with its J)
  const P3 P = random_walk(rng, 74, 0.4).template cast<S>();
  const auto Gs = topocoords::self_writhe_matrix_gradients(P);
  const M J = random_matrix(3 * P.cols(), 6);
  const M Ds = topocoords::to_dense_jacobian(Gs);
  const M expected = Ds * J;
  const S self_tol = 64 * eps * std::max(S(1), 12 * largest(Ds) * largest(J));
  const RowM R = J;
  RowM rows = RowM::Constant(Gs.rows(), 6, S(7));
  topocoords::detail::chain_rule_rows(Gs, R, R, true, rows);
  CHECK(largest(M(rows) - expected) <= self_tol);
  CHECK(largest(topocoords::writhe_jacobian_q_shared(Gs, J, J) - expected) <= self_tol);
}
