// Benchmarks of writhe-matrix derivatives: per-pair gradient blocks (writhe_matrix_gradients),
// the dense and sparse point Jacobians, and the chain rule to generalised coordinates from the
// blocks (writhe_jacobian_q_into), against the dense route J * blockdiag(dP1/dq1, dP2/dq2).
// Counter: pairs/s (entries of T per second). Run:
//   bench_jacobian --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// gcc 12 with -march=native (AVX-512) reports a false -Wmaybe-uninitialized inside Eigen's
// matrix-product kernels (_mm512_undefined_pd in its packet transposes), used here by the dense
// reference products.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <benchmark/benchmark.h>

#include <Eigen/Core>

#include <cmath>
#include <random>
#include <string>

#include "topocoords/jacobian.hpp"
#include "build_label.hpp"

namespace {

Eigen::Matrix3Xd random_walk(std::uint64_t seed, int n) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(-1, 1);
  const double step = 2.0 / std::sqrt(double(n));
  Eigen::Matrix3Xd P(3, n + 1);
  P.col(0) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
  for (int k = 1; k <= n; ++k) {
    Eigen::Vector3d q = P.col(k - 1) + step * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
    for (int c = 0; c < 3; ++c) {
      if (q(c) > 1) q(c) = 2 - q(c);
      if (q(c) < -1) q(c) = -2 - q(c);
    }
    P.col(k) = q;
  }
  return P;
}

Eigen::MatrixXd random_matrix(std::uint64_t seed, Eigen::Index rows, Eigen::Index cols) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd;
  Eigen::MatrixXd M(rows, cols);
  for (Eigen::Index k = 0; k < M.size(); ++k) M.data()[k] = nd(rng);
  return M;
}


void set_pair_rate(benchmark::State& state, double pairs_per_iteration) {
  state.counters["pairs/s"] = benchmark::Counter(
      pairs_per_iteration * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(topocoords_bench::build_label());
}

void BM_writhe_matrix_gradients(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto P1 = random_walk(1, n), P2 = random_walk(2, n);
  topocoords::WritheWorkspace<double> ws;
  topocoords::WritheGradients<double> G;
  for (auto _ : state) {
    topocoords::writhe_matrix_gradients_into(P1, P2, G, ws);
    benchmark::DoNotOptimize(G.g.data());
  }
  set_pair_rate(state, double(n) * n);
}
BENCHMARK(BM_writhe_matrix_gradients)
    ->Arg(8)
    ->Arg(16)
    ->Arg(64)
    ->Arg(256)
    ->Unit(benchmark::kMicrosecond);

/// Self-writhe gradients (the upper triangle computed, the rest mirrored); n*n entries per call.
void BM_self_writhe_matrix_gradients(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto P = random_walk(5, n);
  topocoords::WritheWorkspace<double> ws;
  topocoords::WritheGradients<double> G;
  for (auto _ : state) {
    topocoords::self_writhe_matrix_gradients_into(P, G, ws);
    benchmark::DoNotOptimize(G.g.data());
  }
  set_pair_rate(state, double(n) * n);
}
BENCHMARK(BM_self_writhe_matrix_gradients)->Arg(64)->Arg(256)->Unit(benchmark::kMicrosecond);

void BM_writhe_matrix_jacobian_dense(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto P1 = random_walk(1, n), P2 = random_walk(2, n);
  for (auto _ : state) {
    Eigen::MatrixXd J = topocoords::writhe_matrix_jacobian(P1, P2);
    benchmark::DoNotOptimize(J.data());
  }
  set_pair_rate(state, double(n) * n);
}
BENCHMARK(BM_writhe_matrix_jacobian_dense)->Arg(16)->Arg(64)->Unit(benchmark::kMicrosecond);

void BM_writhe_matrix_jacobian_sparse(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto P1 = random_walk(1, n), P2 = random_walk(2, n);
  topocoords::WritheWorkspace<double> ws;
  topocoords::WritheGradients<double> G;
  Eigen::SparseMatrix<double, Eigen::RowMajor> J;
  for (auto _ : state) {
    topocoords::writhe_matrix_gradients_into(P1, P2, G, ws);
    topocoords::to_sparse_jacobian_into(G, J);
    benchmark::DoNotOptimize(J.valuePtr());
  }
  set_pair_rate(state, double(n) * n);
}
BENCHMARK(BM_writhe_matrix_jacobian_sparse)
    ->Arg(16)
    ->Arg(64)
    ->Arg(256)
    ->Unit(benchmark::kMicrosecond);

/// Chain rule from precomputed blocks, nq = range(1) coordinates per chain (independent q).
void BM_chain_rule_blocks(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const Eigen::Index nq = state.range(1);
  const auto P1 = random_walk(1, n), P2 = random_walk(2, n);
  const auto G = topocoords::writhe_matrix_gradients(P1, P2);
  const Eigen::MatrixXd J1 = random_matrix(3, 3 * (n + 1), nq);
  const Eigen::MatrixXd J2 = random_matrix(4, 3 * (n + 1), nq);
  Eigen::MatrixXd out(G.rows(), 2 * nq);
  for (auto _ : state) {
    topocoords::writhe_jacobian_q_into(G, J1, J2, out);
    benchmark::DoNotOptimize(out.data());
  }
  set_pair_rate(state, double(n) * n);
}
BENCHMARK(BM_chain_rule_blocks)
    ->Args({16, 20})
    ->Args({64, 20})
    ->Args({256, 20})
    ->Unit(benchmark::kMicrosecond);

/// The dense route for comparison: J (n^2 x 6(n+1)) times blockdiag(J1, J2).
void BM_chain_rule_dense_product(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const Eigen::Index nq = state.range(1);
  const auto P1 = random_walk(1, n), P2 = random_walk(2, n);
  const Eigen::MatrixXd J = topocoords::writhe_matrix_jacobian(P1, P2);
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(6 * (n + 1), 2 * nq);
  B.topLeftCorner(3 * (n + 1), nq) = random_matrix(3, 3 * (n + 1), nq);
  B.bottomRightCorner(3 * (n + 1), nq) = random_matrix(4, 3 * (n + 1), nq);
  Eigen::MatrixXd out(J.rows(), 2 * nq);
  for (auto _ : state) {
    out.noalias() = J * B;
    benchmark::DoNotOptimize(out.data());
  }
  set_pair_rate(state, double(n) * n);
}
BENCHMARK(BM_chain_rule_dense_product)
    ->Args({16, 20})
    ->Args({64, 20})
    ->Unit(benchmark::kMicrosecond);

/// Gradients plus chain rule, shared q (one body): what a per-frame step does.
void BM_writhe_jacobian_q_shared(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const Eigen::Index nq = state.range(1);
  const auto P1 = random_walk(1, n), P2 = random_walk(2, n);
  const Eigen::MatrixXd J1 = random_matrix(3, 3 * (n + 1), nq);
  const Eigen::MatrixXd J2 = random_matrix(4, 3 * (n + 1), nq);
  topocoords::WritheWorkspace<double> ws;
  topocoords::WritheGradients<double> G;
  Eigen::MatrixXd out(n * n, nq);
  for (auto _ : state) {
    topocoords::writhe_matrix_gradients_into(P1, P2, G, ws);
    topocoords::writhe_jacobian_q_shared_into(G, J1, J2, out);
    benchmark::DoNotOptimize(out.data());
  }
  set_pair_rate(state, double(n) * n);
}
BENCHMARK(BM_writhe_jacobian_q_shared)
    ->Args({16, 40})
    ->Args({64, 40})
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
