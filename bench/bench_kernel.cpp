// Benchmarks of the writhe kernels: segment_gli (scalar) and its gradient, writhe_matrix and
// self_writhe_matrix (batched, float and double), and two baselines in this same binary: the
// textbook 4-arcsin Klenin–Langowski formula over Eigen vectors looped over all pairs, and the
// same formula as a plain scalar per-pair loop over raw arrays (the way published linking-number
// codes are written), used for the character-sized matrices. Counters: pairs/s (segment pairs
// per second) and, for the batched kernel, risky = the fraction of pairs recomputed by the
// scalar segment_gli, alt = the fraction evaluated with the other diagonal split, dd = the
// fraction evaluated in double-double. Every row is
// labelled with the compiler, instruction set and preset that built it (the kernel is compiled
// with the user's flags: docs/performance.md has a table per flag set). Run:
//   bench_kernel --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <random>
#include <string>
#include <vector>

#include "topocoords/gli.hpp"
#include "topocoords/writhe.hpp"
#include "build_label.hpp"

#if __has_include("topocoords/parallel.hpp")
#define TOPOCOORDS_BENCH_HAVE_PARALLEL 1
#include "topocoords/parallel.hpp"
#else
#define TOPOCOORDS_BENCH_HAVE_PARALLEL 0
#endif

#if __has_include("topocoords/kernel_target.hpp")
#define TOPOCOORDS_BENCH_HAVE_TARGETS 1
#include "topocoords/kernel_target.hpp"
#else
#define TOPOCOORDS_BENCH_HAVE_TARGETS 0
#endif

namespace {

constexpr double kPi = 3.14159265358979323846;


/// Reflected random walk of n steps in [-1, 1]^3 with step `step` (chain-like input; two such
/// chains are intertwined in the same box).
template <class S>
Eigen::Matrix<S, 3, Eigen::Dynamic> random_walk(std::uint64_t seed, int n, double step) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(-1, 1);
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
  return P.cast<S>();
}

/// Independent uniform points: long, densely crossing segments (worst case for the risky path).
template <class S>
Eigen::Matrix<S, 3, Eigen::Dynamic> random_points(std::uint64_t seed, int n_points) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ud(-1, 1);
  Eigen::Matrix3Xd P(3, n_points);
  for (int k = 0; k < n_points; ++k) P.col(k) = Eigen::Vector3d(ud(rng), ud(rng), ud(rng));
  return P.cast<S>();
}

/// Step 2 / sqrt(n): the walk's extent is about the box whatever n, so the two chains are
/// intertwined (polymer-like); larger n are finer chains in the same volume.
double chain_step(int n) { return 2.0 / std::sqrt(double(n)); }

/// The textbook formula (Klenin & Langowski, Biopolymers 54 (2000) 307, eq. (14)-(15)):
/// Omega* = sum of four arcsines of the normalised face normals of the tetrahedron, signed by
/// ((d-c) x (b-a)) . (c-a); T = Omega / (4 pi).
double textbook_gli(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                    const Eigen::Vector3d& d) {
  const Eigen::Vector3d r13 = c - a, r14 = d - a, r23 = c - b, r24 = d - b;
  const Eigen::Vector3d n1 = r13.cross(r14).normalized();
  const Eigen::Vector3d n2 = r14.cross(r24).normalized();
  const Eigen::Vector3d n3 = r24.cross(r23).normalized();
  const Eigen::Vector3d n4 = r23.cross(r13).normalized();
  auto as = [](double x) { return std::asin(std::max(-1.0, std::min(1.0, x))); };
  const double omega = as(n1.dot(n2)) + as(n2.dot(n3)) + as(n3.dot(n4)) + as(n4.dot(n1));
  const double s = ((d - c).cross(b - a)).dot(r13);
  return (s > 0 ? omega : -omega) / (4 * kPi);
}

Eigen::MatrixXd textbook_writhe_matrix(const Eigen::Matrix3Xd& P1, const Eigen::Matrix3Xd& P2) {
  Eigen::MatrixXd T(P1.cols() - 1, P2.cols() - 1);
  for (Eigen::Index j = 0; j + 1 < P2.cols(); ++j) {
    for (Eigen::Index i = 0; i + 1 < P1.cols(); ++i) {
      T(i, j) = textbook_gli(P1.col(i), P1.col(i + 1), P2.col(j), P2.col(j + 1));
    }
  }
  return T;
}

/// The same formula as a plain C-style per-pair function on raw xyz arrays (how published
/// linking-number codes write it: no vector library, one pair per call).
void plain_cross(const double* p, const double* q, double* r) {
  r[0] = p[1] * q[2] - p[2] * q[1];
  r[1] = p[2] * q[0] - p[0] * q[2];
  r[2] = p[0] * q[1] - p[1] * q[0];
}
void plain_normalise(double* v) {
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (n > 0) {
    v[0] /= n;
    v[1] /= n;
    v[2] /= n;
  }
}
double plain_dot(const double* p, const double* q) { return p[0] * q[0] + p[1] * q[1] + p[2] * q[2]; }
double plain_asin(double x) { return std::asin(x < -1 ? -1 : (x > 1 ? 1 : x)); }
double plain_gli(const double* a, const double* b, const double* c, const double* d) {
  double r13[3], r14[3], r23[3], r24[3], n1[3], n2[3], n3[3], n4[3], u[3], v[3], w[3];
  for (int k = 0; k < 3; ++k) {
    r13[k] = c[k] - a[k];
    r14[k] = d[k] - a[k];
    r23[k] = c[k] - b[k];
    r24[k] = d[k] - b[k];
    u[k] = d[k] - c[k];
    v[k] = b[k] - a[k];
  }
  plain_cross(r13, r14, n1);
  plain_cross(r14, r24, n2);
  plain_cross(r24, r23, n3);
  plain_cross(r23, r13, n4);
  plain_normalise(n1);
  plain_normalise(n2);
  plain_normalise(n3);
  plain_normalise(n4);
  const double omega = plain_asin(plain_dot(n1, n2)) + plain_asin(plain_dot(n2, n3)) +
                       plain_asin(plain_dot(n3, n4)) + plain_asin(plain_dot(n4, n1));
  plain_cross(u, v, w);
  return (plain_dot(w, r13) > 0 ? omega : -omega) / (4 * kPi);
}

void set_pair_rate(benchmark::State& state, double pairs_per_iteration) {
  state.counters["pairs/s"] = benchmark::Counter(
      pairs_per_iteration * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(topocoords_bench::build_label());
}

template <class S>
void set_lane_counters(benchmark::State& state, const topocoords::WritheWorkspace<S>& ws,
                       double pairs) {
  state.counters["risky"] = double(ws.last_recomputed()) / pairs;
#if TOPOCOORDS_BENCH_HAVE_PARALLEL
  state.counters["alt"] = double(ws.last_alternate()) / pairs;
  state.counters["dd"] = double(ws.last_precise()) / pairs;
#endif
}

/// Times writhe_matrix_into(P1, P2) (n x n segments, one workspace and result reused) with the
/// pair rate and the lane counters.
template <class S>
void time_writhe_matrix_into(benchmark::State& state,
                             const Eigen::Matrix<S, 3, Eigen::Dynamic>& P1,
                             const Eigen::Matrix<S, 3, Eigen::Dynamic>& P2) {
  const Eigen::Index n1 = P1.cols() - 1, n2 = P2.cols() - 1;
  topocoords::WritheWorkspace<S> ws;
  // Touched before timing: first-touch page faults of a large T are not the kernel's cost.
  Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> T =
      Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>::Zero(n1, n2);
  for (auto _ : state) {
    topocoords::writhe_matrix_into(P1, P2, T, ws);
    benchmark::DoNotOptimize(T.data());
  }
  set_pair_rate(state, double(n1) * double(n2));
  set_lane_counters(state, ws, double(n1) * double(n2));
}

// ---------------------------------------------------------------------------------------------

void BM_segment_gli(benchmark::State& state) {
  const auto P = random_walk<double>(1, 1024, 0.3);
  const auto Q = random_walk<double>(2, 1024, 0.3);
  for (auto _ : state) {
    double acc = 0;
    for (Eigen::Index k = 0; k < 1024; ++k) {
      acc += topocoords::segment_gli(P.col(k), P.col(k + 1), Q.col(k), Q.col(k + 1));
    }
    benchmark::DoNotOptimize(acc);
  }
  set_pair_rate(state, 1024);
}
BENCHMARK(BM_segment_gli);

void BM_segment_gli_gradient(benchmark::State& state) {
  const auto P = random_walk<double>(1, 1024, 0.3);
  const auto Q = random_walk<double>(2, 1024, 0.3);
  for (auto _ : state) {
    double acc = 0;
    for (Eigen::Index k = 0; k < 1024; ++k) {
      acc += topocoords::segment_gli_gradient(P.col(k), P.col(k + 1), Q.col(k), Q.col(k + 1))(4);
    }
    benchmark::DoNotOptimize(acc);
  }
  set_pair_rate(state, 1024);
}
BENCHMARK(BM_segment_gli_gradient);

void BM_textbook_baseline(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto P1 = random_walk<double>(3, n, chain_step(n));
  const auto P2 = random_walk<double>(4, n, chain_step(n));
  for (auto _ : state) {
    Eigen::MatrixXd T = textbook_writhe_matrix(P1, P2);
    benchmark::DoNotOptimize(T.data());
  }
  set_pair_rate(state, double(n) * n);
}
BENCHMARK(BM_textbook_baseline)->Arg(64)->Arg(256)->Arg(1000)->Unit(benchmark::kMicrosecond);

template <class S>
void BM_writhe_matrix(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto P1 = random_walk<S>(3, n, chain_step(n));
  const auto P2 = random_walk<S>(4, n, chain_step(n));
  time_writhe_matrix_into(state, P1, P2);
}
BENCHMARK_TEMPLATE(BM_writhe_matrix, double)
    ->Arg(8)
    ->Arg(16)
    ->Arg(64)
    ->Arg(256)
    ->Arg(1000)
    ->Arg(1024)
    ->Arg(4096)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_writhe_matrix, float)
    ->Arg(8)
    ->Arg(16)
    ->Arg(64)
    ->Arg(256)
    ->Arg(1000)
    ->Arg(1024)
    ->Arg(4096)
    ->Unit(benchmark::kMicrosecond);

/// The allocating form (a fresh matrix and scratch per call). At 4000 x 4000 the result is
/// 128 MB: every call maps fresh pages (glibc serves blocks this large with mmap), so this row
/// measures first-touch page faults as much as the kernel (docs/performance.md).
void BM_writhe_matrix_alloc(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto P1 = random_walk<double>(3, n, chain_step(n));
  const auto P2 = random_walk<double>(4, n, chain_step(n));
  for (auto _ : state) {
    Eigen::MatrixXd T = topocoords::writhe_matrix(P1, P2);
    benchmark::DoNotOptimize(T.data());
  }
  set_pair_rate(state, double(n) * n);
}
BENCHMARK(BM_writhe_matrix_alloc)->Arg(16)->Arg(1000)->Arg(4000)->Unit(benchmark::kMillisecond);

/// writhe_matrix_into at the same size for the alloc row (a reused result).
void BM_writhe_matrix_into_large(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto P1 = random_walk<double>(3, n, chain_step(n));
  const auto P2 = random_walk<double>(4, n, chain_step(n));
  topocoords::WritheWorkspace<double> ws;
  Eigen::MatrixXd T = Eigen::MatrixXd::Zero(n, n);
  for (auto _ : state) {
    topocoords::writhe_matrix_into(P1, P2, T, ws);
    benchmark::DoNotOptimize(T.data());
  }
  set_pair_rate(state, double(n) * n);
}
BENCHMARK(BM_writhe_matrix_into_large)->Arg(4000)->Unit(benchmark::kMillisecond);

/// Worst case for the risky path: independent random points (every segment crosses the box).
template <class S>
void BM_writhe_matrix_random_segments(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto P1 = random_points<S>(5, n + 1);
  const auto P2 = random_points<S>(6, n + 1);
  time_writhe_matrix_into(state, P1, P2);
}
BENCHMARK_TEMPLATE(BM_writhe_matrix_random_segments, double)
    ->Arg(1000)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_writhe_matrix_random_segments, float)
    ->Arg(1000)
    ->Unit(benchmark::kMicrosecond);

/// Scalar reference loop: segment_gli for every pair (what the batched kernel replaces).
void BM_writhe_matrix_scalar_loop(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto P1 = random_walk<double>(3, n, chain_step(n));
  const auto P2 = random_walk<double>(4, n, chain_step(n));
  Eigen::MatrixXd T = Eigen::MatrixXd::Zero(n, n);
  for (auto _ : state) {
    for (Eigen::Index j = 0; j < n; ++j) {
      for (Eigen::Index i = 0; i < n; ++i) {
        T(i, j) = topocoords::segment_gli(P1.col(i), P1.col(i + 1), P2.col(j), P2.col(j + 1));
      }
    }
    benchmark::DoNotOptimize(T.data());
  }
  set_pair_rate(state, double(n) * n);
}
BENCHMARK(BM_writhe_matrix_scalar_loop)->Arg(1000)->Unit(benchmark::kMicrosecond);

// ----- character-sized matrices: an arm of N points against a torso of N points, 256 frames --

constexpr std::size_t kFrames = 256;

/// 256 different (arm, torso) pairs of N points each: short walks of step 0.3 in the unit box.
std::vector<Eigen::Matrix3Xd> small_chains(std::uint64_t seed, int points) {
  std::vector<Eigen::Matrix3Xd> out;
  for (std::size_t f = 0; f < 2 * kFrames; ++f) {
    out.push_back(random_walk<double>(seed + 17 * static_cast<std::uint64_t>(f), points - 1, 0.3));
  }
  return out;
}

/// writhe_matrix_into of every frame (one workspace, one result matrix, both reused).
/// Times writhe_matrix_into over the 256 frames of N-point chains (as S).
template <class S>
void time_small_frames(benchmark::State& state, int N) {
  std::vector<Eigen::Matrix<S, 3, Eigen::Dynamic>> chains;
  for (const auto& m : small_chains(100, N)) {
    chains.push_back(m.template cast<S>());
  }
  topocoords::WritheWorkspace<S> ws;
  Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> T =
      Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>::Zero(N - 1, N - 1);
  for (auto _ : state) {
    S acc = 0;
    for (std::size_t f = 0; f < kFrames; ++f) {
      topocoords::writhe_matrix_into(chains[2 * f], chains[2 * f + 1], T, ws);
      acc += T(0, 0);
    }
    benchmark::DoNotOptimize(acc);
  }
  set_pair_rate(state, static_cast<double>(kFrames) * (N - 1) * (N - 1));
}

void BM_small_writhe_matrix(benchmark::State& state) {
  time_small_frames<double>(state, static_cast<int>(state.range(0)));
}
BENCHMARK(BM_small_writhe_matrix)->Arg(4)->Arg(8)->Arg(16)->Unit(benchmark::kMicrosecond);

/// The plain scalar per-pair loop (Klenin–Langowski on raw arrays) over the same frames.
void BM_small_plain_loop(benchmark::State& state) {
  const int N = static_cast<int>(state.range(0));
  const auto chains = small_chains(100, N);
  Eigen::MatrixXd T = Eigen::MatrixXd::Zero(N - 1, N - 1);
  for (auto _ : state) {
    double acc = 0;
    for (std::size_t f = 0; f < kFrames; ++f) {
      const double* p = chains[2 * f].data();
      const double* q = chains[2 * f + 1].data();
      for (int j = 0; j + 1 < N; ++j) {
        for (int i = 0; i + 1 < N; ++i) {
          T(i, j) = plain_gli(p + 3 * i, p + 3 * i + 3, q + 3 * j, q + 3 * j + 3);
        }
      }
      acc += T(0, 0);
    }
    benchmark::DoNotOptimize(acc);
  }
  set_pair_rate(state, static_cast<double>(kFrames) * (N - 1) * (N - 1));
}
BENCHMARK(BM_small_plain_loop)->Arg(4)->Arg(8)->Arg(16)->Unit(benchmark::kMicrosecond);

#if TOPOCOORDS_BENCH_HAVE_TARGETS
// ----- each kernel target of the build in one binary (topocoords/kernel_target.hpp) -----------

/// Runs the kernels with one target for the row's duration (then back to the automatic choice).
class TargetScope {
 public:
  explicit TargetScope(topocoords::KernelTarget t)
      : before_(topocoords::writhe_kernel_target()), ok_(topocoords::set_writhe_kernel_target(t)) {}
  ~TargetScope() { topocoords::set_writhe_kernel_target(before_); }
  TargetScope(const TargetScope&) = delete;
  TargetScope& operator=(const TargetScope&) = delete;
  bool ok() const { return ok_; }

 private:
  topocoords::KernelTarget before_;
  bool ok_;
};

/// writhe_matrix_into at n x n with target 0 (Build: the translation unit's flags), 1 (Avx2Fma)
/// or 2 (Avx512), on chain-like (random = 0) or random-segment (random = 1) input; n = 8 is the
/// character-sized case (256 frames of 8 x 8 points, as BM_small_writhe_matrix). A target the
/// build or the CPU does not have is reported as an error row.
template <class S>
void BM_writhe_matrix_target(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const bool random = state.range(1) != 0;
  TargetScope scope(static_cast<topocoords::KernelTarget>(state.range(2)));
  if (!scope.ok()) {
    state.SkipWithError("target not available in this build or on this CPU");
    return;
  }
  if (n <= 16) {
    time_small_frames<S>(state, n);
    return;
  }
  time_writhe_matrix_into<S>(
      state, random ? random_points<S>(5, n + 1) : random_walk<S>(3, n, chain_step(n)),
      random ? random_points<S>(6, n + 1) : random_walk<S>(4, n, chain_step(n)));
}
BENCHMARK_TEMPLATE(BM_writhe_matrix_target, double)
    ->ArgNames({"n", "random", "target"})
    ->ArgsProduct({{1000}, {0, 1}, {0, 1, 2}})
    ->ArgsProduct({{8}, {0}, {0, 1, 2}})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_writhe_matrix_target, float)
    ->ArgNames({"n", "random", "target"})
    ->ArgsProduct({{1000}, {0, 1}, {0, 1, 2}})
    ->Unit(benchmark::kMicrosecond);
#endif

/// segment_gli per pair over the same frames (the library's scalar kernel).
void BM_small_segment_gli_loop(benchmark::State& state) {
  const int N = static_cast<int>(state.range(0));
  const auto chains = small_chains(100, N);
  Eigen::MatrixXd T = Eigen::MatrixXd::Zero(N - 1, N - 1);
  for (auto _ : state) {
    double acc = 0;
    for (std::size_t f = 0; f < kFrames; ++f) {
      const Eigen::Matrix3Xd& P = chains[2 * f];
      const Eigen::Matrix3Xd& Q = chains[2 * f + 1];
      for (int j = 0; j + 1 < N; ++j) {
        for (int i = 0; i + 1 < N; ++i) {
          T(i, j) = topocoords::segment_gli(P.col(i), P.col(i + 1), Q.col(j), Q.col(j + 1));
        }
      }
      acc += T(0, 0);
    }
    benchmark::DoNotOptimize(acc);
  }
  set_pair_rate(state, static_cast<double>(kFrames) * (N - 1) * (N - 1));
}
BENCHMARK(BM_small_segment_gli_loop)->Arg(8)->Unit(benchmark::kMicrosecond);

// ----- self-writhe --------------------------------------------------------------------------

template <class S>
void BM_self_writhe_matrix(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto P = random_walk<S>(7, n, chain_step(n));
  topocoords::WritheWorkspace<S> ws;
  // Touched before timing: first-touch page faults of a large T are not the kernel's cost.
  Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> T =
      Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>::Zero(n, n);
  for (auto _ : state) {
    topocoords::self_writhe_matrix_into(P, T, ws);
    benchmark::DoNotOptimize(T.data());
  }
  // Counted as n*n entries of the result (half of them are computed, half mirrored).
  set_pair_rate(state, double(n) * n);
  set_lane_counters(state, ws, double(n) * n / 2);
}
BENCHMARK_TEMPLATE(BM_self_writhe_matrix, double)
    ->Arg(16)
    ->Arg(64)
    ->Arg(256)
    ->Arg(1000)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_self_writhe_matrix, float)->Arg(1000)->Unit(benchmark::kMicrosecond);

// ----- threads ------------------------------------------------------------------------------

#if TOPOCOORDS_BENCH_HAVE_PARALLEL
/// writhe_matrix_into with ParallelSettings{threads = range(1), tasks_per_thread = range(3)}
/// (std::thread, the default hook); wall time. range(2) = 1: random segments, 0: chain-like.
void BM_writhe_matrix_threads(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const bool random = state.range(2) != 0;
  const auto P1 = random ? random_points<double>(5, n + 1) : random_walk<double>(3, n, chain_step(n));
  const auto P2 = random ? random_points<double>(6, n + 1) : random_walk<double>(4, n, chain_step(n));
  topocoords::WritheWorkspace<double> ws;
  topocoords::ParallelSettings par;
  par.threads = static_cast<int>(state.range(1));
  par.tasks_per_thread = static_cast<int>(state.range(3));
  ws.set_parallel(par);
  Eigen::MatrixXd T = Eigen::MatrixXd::Zero(n, n);
  for (auto _ : state) {
    topocoords::writhe_matrix_into(P1, P2, T, ws);
    benchmark::DoNotOptimize(T.data());
  }
  set_pair_rate(state, double(n) * n);
}
// Args: n, threads, random (0: chain-like walks), tasks_per_thread (1: one block of columns per
// thread, as before tasks were claimed in turn; 8: the default).
BENCHMARK(BM_writhe_matrix_threads)
    ->ArgNames({"n", "threads", "random", "per"})
    ->Args({2000, 1, 0, 1})
    ->Args({2000, 2, 0, 1})
    ->Args({2000, 2, 0, 8})
    ->Args({2000, 1, 1, 1})
    ->Args({2000, 2, 1, 1})
    ->Args({2000, 2, 1, 8})
    ->Args({256, 1, 0, 1})
    ->Args({256, 2, 0, 8})
    ->Args({512, 1, 0, 1})
    ->Args({512, 2, 0, 8})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
#endif

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) {
    return 1;
  }
  benchmark::AddCustomContext("topocoords_build", topocoords_bench::build_label());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
