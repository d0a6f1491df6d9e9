// Benchmarks of the built-in QP solver on problems shaped like the step's QP (eq. (9) of Ho &
// Komura 2009): n joint-angle increments dq, m writhe rows |T + J dq| <= s (two-sided rows
// C = J, l = -s - T, u = s - T) of which a few are near their bound, a few equality rows for
// kinematic constraints (A dq = 0), and H = I + J'J from tracking the writhe matrix.
//
//   bench_qp --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
// The suites of the speed issue (#17), each QP counted once per "us_per_qp" (time per QP):
//   Random/n150_m300        8 random strictly convex problems (H = M M'/n + 0.1 I, unit-norm
//                           two-sided rows |c_i x| <= b_i, b_i ~ U(0.5, 1.5)); warm: each
//                           problem with g and the bounds perturbed by 1 %, seeded by the
//                           unperturbed problem's answer
//   Eq9/n42_k6_m64, Eq9/n84_k12_m104, Eq9/n288_k32_m400 (3/4 of the rows free): sequences of
//                           frames of eq. (9): H = I + J'J (DiagonalPlusGram, k tracking rows),
//                           m writhe rows |T + W dq| <= max(0.2, |T|), hard kinematic rows, the
//                           trust region |dq| <= 0.1 and joint limits; each frame moves J, W, T,
//                           the target and the joints a little; warm: frame f seeded by the
//                           answer of frame f - 1
// Baselines measured in the same run:
//   Baseline/GoldfarbIdnani  a textbook dense dual active-set solver (Goldfarb & Idnani 1983 in
//                            the form of quadprog / eiquadprog: J = L^-T Q kept as an n x n
//                            matrix, Givens rotations on J at every addition and removal)
//   Baseline/Cholesky        LLT of H only                   (what no dense method can avoid)
//   Baseline/CholeskyInverse LLT of H and J = L^-T             (the set-up of the textbook form)
//   Ipopt/...                IpoptQpSolver (topocoords/qp/ipopt.hpp) on the same problems, when
//                            built with Ipopt (TOPOCOORDS_BENCH_HAVE_IPOPT): polished, "Raw" without
//                            the polish; "Lifted" / "GramDense" choose how H = I + J'J is passed
//   Ipopt/Cold/<suite>       the same on the suites above (cold: no warm start)
// Counters: iterations (active-set changes; for Ipopt its interior-point iterations), active
// (size of the final active set), solves (per second, kIsRate).
// GCC 12 with -march=native (AVX-512) reports -Wmaybe-uninitialized inside its own
// avx512fintrin.h when inlining Eigen's packet code (GCC bug 105593, fixed in GCC 13): a false
// positive in system headers that -Werror would turn into a build failure.
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ == 12
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <benchmark/benchmark.h>

#include <Eigen/Cholesky>
#include <Eigen/Jacobi>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "topocoords/qp.hpp"
#include "topocoords/qp/dual_active_set.hpp"
#if defined(TOPOCOORDS_BENCH_HAVE_IPOPT)
#include "topocoords/qp/ipopt.hpp"
#endif

namespace {

using topocoords::DualActiveSetSolver;
using topocoords::QpHessianForm;
using topocoords::QpProblem;
using topocoords::QpResult;
using topocoords::QpSettings;
using topocoords::QpStart;
using topocoords::QpStatus;
using Matrix = Eigen::MatrixXd;
using Vector = Eigen::VectorXd;
using Index = Eigen::Index;

// ---------------------------------------------------------------------------------------------
// Problems.

struct Shape {
  int n;          // degrees of freedom
  int m;          // writhe rows
  int me;         // kinematic equality rows
  int k_track;    // rows of the tracking Jacobian: -1 = the writhe rows themselves (k = m)
  bool bounds;    // joint-limit bounds |dq_i| <= 0.05
};

struct Frames {
  QpProblem<double> previous, current;  // two consecutive frames (same sizes)
  Matrix Jt;                            // tracking Jacobian: H = I + Jt'Jt
};

// Writhe Jacobian entries ~ N(0, 0.05^2) (GLI derivatives per radian); writhe values in
// (-0.18, 0.18) with one row in ten within 0.03 of the bound s = 0.2; desired change of the
// tracked quantities ~ N(0, 0.1^2), so the unconstrained step pushes a few rows past the bound.
Frames make_frames(const Shape& shape, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> unit(0, 1);
  const Index n = shape.n, m = shape.m;
  const double s = 0.2;
  Matrix Jw(m, n);
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < m; ++i) Jw(i, j) = 0.05 * gauss(rng);
  Vector T(m);
  for (Index i = 0; i < m; ++i) {
    T(i) = (unit(rng) < 0.1) ? (unit(rng) < 0.5 ? -1 : 1) * (0.17 + 0.03 * unit(rng)) : 0.36 * (unit(rng) - 0.5);
  }
  const Index k = shape.k_track < 0 ? m : shape.k_track;
  Matrix Jt(k, n);
  if (shape.k_track < 0) {
    Jt = Jw;
  } else {
    for (Index j = 0; j < n; ++j)
      for (Index i = 0; i < k; ++i) Jt(i, j) = 0.05 * gauss(rng);
  }
  Vector delta(k);
  for (Index i = 0; i < k; ++i) delta(i) = 0.1 * gauss(rng);
  Matrix A(shape.me, n);
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < shape.me; ++i) A(i, j) = gauss(rng);

  auto frame = [&](const Vector& Tf, const Vector& deltaf) {
    QpProblem<double> p;
    p.H = Matrix::Identity(n, n);
    p.H.selfadjointView<Eigen::Lower>().rankUpdate(Jt.transpose());
    p.H.triangularView<Eigen::StrictlyUpper>() = p.H.transpose();
    p.g = -Jt.transpose() * deltaf;  // minimise 1/2 |dq|^2 + 1/2 |Jt dq - delta|^2
    p.A = A;
    p.b = Vector::Zero(shape.me);
    p.C = Jw;
    p.l = Vector::Constant(m, -s) - Tf;
    p.u = Vector::Constant(m, s) - Tf;
    if (shape.bounds) {
      p.lb = Vector::Constant(n, -0.05);
      p.ub = Vector::Constant(n, 0.05);
    }
    return p;
  };
  Frames f;
  f.Jt = Jt;
  f.previous = frame(T, delta);
  // the next frame: the writhe moved a little, the target too
  Vector T2 = T, delta2 = delta;
  for (Index i = 0; i < m; ++i) T2(i) += 0.002 * gauss(rng);
  for (Index i = 0; i < k; ++i) delta2(i) += 0.005 * gauss(rng);
  f.current = frame(T2, delta2);
  return f;
}

// The same problem with H passed as I + Jt'Jt (the tracking Jacobian) instead of densely.
QpProblem<double> as_structured(QpProblem<double> p, const Matrix& Jt) {
  p.hessian_form = QpHessianForm::DiagonalPlusGram;
  p.d = Vector::Ones(p.g.size());
  p.J = Jt;
  if ((topocoords::dense_hessian(p) - p.H).lpNorm<Eigen::Infinity>() > 1e-12) {
    std::fprintf(stderr, "bench_qp: structured Hessian does not match\n");
    std::abort();
  }
  p.H.resize(0, 0);
  return p;
}

QpProblem<double> bounds_as_rows(QpProblem<double> p) {
  const Index n = p.g.size(), m = p.C.rows();
  p.C.conservativeResize(m + n, Eigen::NoChange);
  p.C.bottomRows(n) = Matrix::Identity(n, n);
  p.l.conservativeResize(m + n);
  p.u.conservativeResize(m + n);
  p.l.tail(n) = p.lb;
  p.u.tail(n) = p.ub;
  p.lb.resize(0);
  p.ub.resize(0);
  return p;
}

// ---------------------------------------------------------------------------------------------
// The textbook baseline: Goldfarb–Idnani as in quadprog / eiquadprog (J = L^-T Q, n x n).
// Two-sided rows are scanned on both sides (no doubling); equality rows first.

class TextbookGoldfarbIdnani {
 public:
  int iterations = 0;
  Index active = 0;

  // Returns false when infeasible. x receives the solution.
  bool solve(const QpProblem<double>& p, Vector& x) {
    const Index n = p.g.size(), me = p.A.rows(), mi = p.C.rows();
    const double inf = std::numeric_limits<double>::infinity();
    L_ = p.H;
    Eigen::LLT<Eigen::Ref<Matrix>> llt(L_);
    if (llt.info() != Eigen::Success) return false;
    // J = L^-T
    J_.setIdentity(n, n);
    L_.triangularView<Eigen::Lower>().transpose().solveInPlace(J_);
    R_.resize(n, n);
    d_.resize(n);
    z_.resize(n);
    r_.resize(n);
    u_.resize(n);
    np_.resize(n);
    ids_.assign(static_cast<std::size_t>(n), 0);
    signs_.assign(static_cast<std::size_t>(n), 0.0);
    is_active_.assign(static_cast<std::size_t>(mi), 0);
    x = -(J_ * (J_.transpose() * p.g));
    q_ = 0;
    iterations = 0;
    const double eps = std::numeric_limits<double>::epsilon();
    auto step = [&](Index id, double sign, double rhs, bool equality) -> int {  // 0 ok, 1 infeasible
      np_ = sign * (id < me ? Vector(p.A.row(id).transpose()) : Vector(p.C.row(id - me).transpose()));
      double up = 0;
      for (;;) {
        d_.noalias() = J_.transpose() * np_;
        z_.noalias() = J_.rightCols(n - q_) * d_.tail(n - q_);
        if (q_ > 0) {
          r_.head(q_) = d_.head(q_);
          R_.topLeftCorner(q_, q_).triangularView<Eigen::Upper>().solveInPlace(r_.head(q_));
        }
        double t1 = inf;
        Index l = -1;
        for (Index k = 0; k < q_; ++k)
          if (ids_[static_cast<std::size_t>(k)] >= me && r_(k) > 0 && u_(k) / r_(k) < t1) {
            t1 = u_(k) / r_(k);
            l = k;
          }
        const double zn = z_.dot(np_);
        const double s = np_.dot(x) - rhs;
        const double t2 = std::abs(zn) > eps * np_.squaredNorm() ? -s / zn : inf;
        if (equality) t1 = inf;
        const double t = std::min(t1, t2);
        if (t == inf) return 1;
        if (t2 < inf) x += t * z_;
        if (q_ > 0) u_.head(q_) -= t * r_.head(q_);
        up += t;
        ++iterations;
        if (t == t2) {  // add: rotate d(q..n) onto d(q), apply to J
          for (Index j = n - 1; j > q_; --j) {
            Eigen::JacobiRotation<double> G;
            G.makeGivens(d_(j - 1), d_(j));
            d_.applyOnTheLeft(j - 1, j, G.adjoint());
            J_.applyOnTheRight(j - 1, j, G);
          }
          R_.col(q_).head(q_ + 1) = d_.head(q_ + 1);
          ids_[static_cast<std::size_t>(q_)] = id;
          signs_[static_cast<std::size_t>(q_)] = sign;
          u_(q_) = up;
          if (id >= me) is_active_[static_cast<std::size_t>(id - me)] = 1;
          ++q_;
          return 0;
        }
        // drop l
        if (ids_[static_cast<std::size_t>(l)] >= me) is_active_[static_cast<std::size_t>(ids_[static_cast<std::size_t>(l)] - me)] = 0;
        for (Index j = l; j + 1 < q_; ++j) {
          R_.col(j).head(j + 2) = R_.col(j + 1).head(j + 2);
          ids_[static_cast<std::size_t>(j)] = ids_[static_cast<std::size_t>(j + 1)];
          signs_[static_cast<std::size_t>(j)] = signs_[static_cast<std::size_t>(j + 1)];
          u_(j) = u_(j + 1);
        }
        for (Index j = l; j + 1 < q_; ++j) {
          Eigen::JacobiRotation<double> G;
          G.makeGivens(R_(j, j), R_(j + 1, j));
          R_.middleCols(j, q_ - 1 - j).applyOnTheLeft(j, j + 1, G.adjoint());
          R_(j + 1, j) = 0;
          J_.applyOnTheRight(j, j + 1, G);
        }
        --q_;
      }
    };
    for (Index i = 0; i < me; ++i) {
      const double s = p.A.row(i).dot(x) - p.b(i);
      const double sign = s > 0 ? -1 : 1;
      if (step(i, sign, sign * p.b(i), true) != 0) return false;
    }
    for (;;) {
      Index best = -1;
      double best_v = 0, best_sign = 1;
      cx_.noalias() = p.C * x;
      for (Index i = 0; i < mi; ++i) {
        if (is_active_[static_cast<std::size_t>(i)]) continue;
        const double below = p.l(i) - cx_(i), above = cx_(i) - p.u(i);
        const double tol = 1e-11 * (1 + std::abs(p.l(i)) + std::abs(p.u(i)));
        if (below > tol && below > best_v) { best_v = below; best = i; best_sign = 1; }
        if (above > tol && above > best_v) { best_v = above; best = i; best_sign = -1; }
      }
      if (best < 0) break;
      const double rhs = best_sign > 0 ? p.l(best) : -p.u(best);
      if (step(me + best, best_sign, rhs, false) != 0) return false;
    }
    active = q_;
    return true;
  }

 private:
  Matrix L_, J_, R_;
  Vector d_, z_, r_, u_, np_, cx_;
  std::vector<Index> ids_;
  std::vector<double> signs_;
  std::vector<char> is_active_;
  Index q_ = 0;
};

// ---------------------------------------------------------------------------------------------

const Shape kSmall{42, 64, 3, -1, false};
const Shape kLarge{288, 400, 6, -1, false};
const Shape kSmallCoord{42, 64, 3, 6, false};
const Shape kLargeCoord{288, 400, 6, 32, false};
const Shape kLargeCoordCrossover{288, 400, 6, 96, false};  // 3k = n: where the low-rank path stops
const Shape kLargeBounds{288, 400, 6, -1, true};
constexpr std::uint64_t kSeed = 20090330;

void report(benchmark::State& state, const QpResult<double>& r) {
  if (r.status != QpStatus::Solved) {
    state.SkipWithError(topocoords::to_string(r.status));
    return;
  }
  state.counters["iterations"] = r.iterations;
  state.counters["active"] = static_cast<double>(r.active_set.size());
  state.counters["solves"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void check_same(const QpResult<double>& a, const QpResult<double>& b) {
  if (a.status != QpStatus::Solved || b.status != QpStatus::Solved ||
      (a.x - b.x).lpNorm<Eigen::Infinity>() > 1e-8 * (1 + a.x.norm())) {
    std::fprintf(stderr, "bench_qp: solvers disagree\n");
    std::abort();
  }
}

void BM_Cold(benchmark::State& state, Shape shape, bool structured, bool rows_for_bounds) {
  Frames f = make_frames(shape, kSeed);
  QpProblem<double> p = f.current;
  if (structured) p = as_structured(p, f.Jt);
  if (rows_for_bounds) p = bounds_as_rows(p);
  DualActiveSetSolver<double> solver;
  QpResult<double> result;
  QpSettings<double> settings;
  solver.solve_into(p, settings, result);
  check_same(result, DualActiveSetSolver<double>().solve(f.current));
  for (auto _ : state) {
    solver.solve_into(p, settings, result, QpStart::Cold);
    benchmark::DoNotOptimize(result.x.data());
  }
  report(state, result);
}

void BM_Warm(benchmark::State& state, Shape shape, bool structured) {
  Frames f = make_frames(shape, kSeed);
  QpProblem<double> prev = f.previous, cur = f.current;
  if (structured) {
    prev = as_structured(prev, f.Jt);
    cur = as_structured(cur, f.Jt);
  }
  DualActiveSetSolver<double> solver;
  QpSettings<double> settings;
  const QpResult<double> previous = solver.solve(prev, settings);
  QpResult<double> result = previous;
  solver.solve_into(cur, settings, result, QpStart::Warm);
  check_same(result, solver.solve(cur, settings));
  for (auto _ : state) {
    result.active_set = previous.active_set;  // the previous frame's answer (no allocation)
    solver.solve_into(cur, settings, result, QpStart::Warm);
    benchmark::DoNotOptimize(result.x.data());
  }
  report(state, result);
}

void BM_TextbookGI(benchmark::State& state, Shape shape) {
  Frames f = make_frames(shape, kSeed);
  TextbookGoldfarbIdnani gi;
  Vector x;
  if (!gi.solve(f.current, x)) {
    state.SkipWithError("baseline infeasible");
    return;
  }
  QpResult<double> ref = DualActiveSetSolver<double>().solve(f.current);
  QpResult<double> mine = ref;
  mine.x = x;
  check_same(ref, mine);
  for (auto _ : state) {
    gi.solve(f.current, x);
    benchmark::DoNotOptimize(x.data());
  }
  state.counters["iterations"] = gi.iterations;
  state.counters["active"] = static_cast<double>(gi.active);
  state.counters["solves"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_Cholesky(benchmark::State& state, Shape shape, bool inverse) {
  Frames f = make_frames(shape, kSeed);
  const Index n = shape.n;
  Matrix L(n, n), J(n, n);
  for (auto _ : state) {
    L = f.current.H;
    Eigen::LLT<Eigen::Ref<Matrix>> llt(L);
    if (inverse) {
      J.setIdentity();
      L.triangularView<Eigen::Lower>().transpose().solveInPlace(J);
    }
    benchmark::DoNotOptimize(L.data());
    benchmark::DoNotOptimize(J.data());
  }
  state.counters["solves"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// ---------------------------------------------------------------------------------------------
// The suites of #17 (see the top of the file).

struct Suite {
  std::vector<QpProblem<double>> problems;      // solved cold and warm
  std::vector<QpProblem<double>> predecessors;  // predecessors[i]'s answer seeds problems[i]
};

QpProblem<double> random_convex(Index n, Index m, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> unit(0, 1);
  QpProblem<double> p;
  Matrix M(n, n);
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < n; ++i) M(i, j) = gauss(rng);
  p.H = M * M.transpose() / double(n);
  p.H.diagonal().array() += 0.1;
  p.H = (0.5 * (p.H + p.H.transpose())).eval();
  p.g.resize(n);
  for (Index i = 0; i < n; ++i) p.g(i) = gauss(rng);
  p.C.resize(m, n);
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < m; ++i) p.C(i, j) = gauss(rng);
  p.C.rowwise().normalize();
  p.l.resize(m);
  p.u.resize(m);
  for (Index i = 0; i < m; ++i) {
    const double b = 0.5 + unit(rng);
    p.l(i) = -b;
    p.u(i) = b;
  }
  p.A.resize(0, n);
  p.b.resize(0);
  return p;
}

Suite random_suite(Index n, Index m, int count) {
  Suite s;
  std::mt19937_64 rng(77);
  std::normal_distribution<double> gauss(0, 1);
  for (int k = 0; k < count; ++k) {
    QpProblem<double> p = random_convex(n, m, 1000 + static_cast<std::uint64_t>(k));
    QpProblem<double> next = p;
    for (Index i = 0; i < n; ++i) next.g(i) *= 1 + 0.01 * gauss(rng);
    for (Index i = 0; i < m; ++i) {
      const double shift = 0.01 * gauss(rng);
      next.l(i) += shift;
      next.u(i) += shift;
    }
    s.predecessors.push_back(p);
    s.problems.push_back(next);
  }
  return s;
}

struct Eq9Shape {
  Index n, k, m, me;
  double free_fraction;  // writhe rows dropped as free (l = -inf, u = +inf)
};

Suite eq9_sequence(const Eq9Shape& shape, int frames, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> unit(0, 1);
  const Index n = shape.n, k = shape.k, m = shape.m, me = shape.me;
  const double inf = std::numeric_limits<double>::infinity();
  Matrix J(k, n), W(m, n), K(me, n);
  for (Index j = 0; j < n; ++j) {
    for (Index i = 0; i < k; ++i) J(i, j) = 0.3 * gauss(rng);
    for (Index i = 0; i < m; ++i) W(i, j) = 0.05 * gauss(rng);
    for (Index i = 0; i < me; ++i) K(i, j) = 0.2 * gauss(rng);
  }
  Vector T(m), e(k), r(me), q(n), q_lo(n), q_hi(n);
  std::vector<char> free_row(static_cast<std::size_t>(m));
  for (Index i = 0; i < m; ++i) {
    T(i) = (unit(rng) < 0.15) ? (unit(rng) < 0.5 ? -1 : 1) * (0.17 + 0.03 * unit(rng)) : 0.36 * (unit(rng) - 0.5);
    free_row[static_cast<std::size_t>(i)] = unit(rng) < shape.free_fraction;
  }
  for (Index i = 0; i < k; ++i) e(i) = 0.6 * gauss(rng);
  for (Index i = 0; i < me; ++i) r(i) = 0.005 * gauss(rng);
  for (Index i = 0; i < n; ++i) {
    q(i) = 0.5 * gauss(rng);
    q_lo(i) = q(i) - 0.02 - 0.3 * unit(rng);
    q_hi(i) = q(i) + 0.02 + 0.3 * unit(rng);
  }
  std::vector<QpProblem<double>> all;
  for (int f = 0; f < frames; ++f) {
    QpProblem<double> p;
    p.hessian_form = QpHessianForm::DiagonalPlusGram;
    p.d = Vector::Ones(n);
    p.J = J;
    p.g = J.transpose() * e;  // minimise 1/2 |dq|^2 + 1/2 |J dq + e|^2
    p.A = K;
    p.b = r;
    p.C = W;
    p.l.resize(m);
    p.u.resize(m);
    for (Index i = 0; i < m; ++i) {
      const double bound = std::max(0.2, std::abs(T(i)));
      p.l(i) = free_row[static_cast<std::size_t>(i)] ? -inf : -bound - T(i);
      p.u(i) = free_row[static_cast<std::size_t>(i)] ? inf : bound - T(i);
    }
    p.lb.resize(n);
    p.ub.resize(n);
    for (Index i = 0; i < n; ++i) {
      p.lb(i) = std::min(std::max(-0.1, q_lo(i) - q(i)), 0.0);
      p.ub(i) = std::max(std::min(0.1, q_hi(i) - q(i)), 0.0);
    }
    all.push_back(p);
    // the next frame: the pose, the Jacobians and the targets move a little
    for (Index j = 0; j < n; ++j) {
      for (Index i = 0; i < k; ++i) J(i, j) += 0.003 * gauss(rng);
      for (Index i = 0; i < m; ++i) W(i, j) += 0.0005 * gauss(rng);
      for (Index i = 0; i < me; ++i) K(i, j) += 0.002 * gauss(rng);
    }
    for (Index i = 0; i < m; ++i) T(i) += 0.002 * gauss(rng);
    for (Index i = 0; i < k; ++i) e(i) += 0.01 * gauss(rng);
    for (Index i = 0; i < me; ++i) r(i) = 0.005 * gauss(rng);
    for (Index i = 0; i < n; ++i) q(i) += 0.01 * gauss(rng);
  }
  Suite s;
  for (std::size_t f = 1; f < all.size(); ++f) {
    s.predecessors.push_back(all[f - 1]);
    s.problems.push_back(all[f]);
  }
  return s;
}

// The textbook baseline's form of a problem: H dense, bounds as rows of C, free rows removed.
QpProblem<double> textbook_form(const QpProblem<double>& p) {
  const Index n = p.g.size();
  const double inf = std::numeric_limits<double>::infinity();
  QpProblem<double> t;
  t.H = topocoords::dense_hessian(p);
  t.g = p.g;
  t.A = p.A;
  t.b = p.b;
  std::vector<Index> live;
  for (Index i = 0; i < p.C.rows(); ++i)
    if (!(p.l(i) == -inf && p.u(i) == inf)) live.push_back(i);
  const Index rows = static_cast<Index>(live.size()) + (p.has_bounds() ? n : 0);
  t.C.resize(rows, n);
  t.l.resize(rows);
  t.u.resize(rows);
  for (std::size_t r = 0; r < live.size(); ++r) {
    t.C.row(static_cast<Index>(r)) = p.C.row(live[r]);
    t.l(static_cast<Index>(r)) = p.l(live[r]);
    t.u(static_cast<Index>(r)) = p.u(live[r]);
  }
  if (p.has_bounds()) {
    t.C.bottomRows(n) = Matrix::Identity(n, n);
    t.l.tail(n) = p.lb.size() == n ? p.lb : Vector::Constant(n, -inf);
    t.u.tail(n) = p.ub.size() == n ? p.ub : Vector::Constant(n, inf);
  }
  return t;
}

std::vector<Suite>& suites() {
  static std::vector<Suite> all;
  return all;
}

void report_suite(benchmark::State& state, std::size_t problems, double iterations, double active) {
  state.counters["us_per_qp"] = benchmark::Counter(1e-6 * static_cast<double>(problems),
                                                   benchmark::Counter::kIsIterationInvariantRate |
                                                       benchmark::Counter::kInvert);
  state.counters["iterations"] = iterations / static_cast<double>(problems);
  state.counters["active"] = active / static_cast<double>(problems);
}

void BM_SuiteBuiltIn(benchmark::State& state, std::size_t which, bool warm) {
  const Suite& suite = suites()[which];
  DualActiveSetSolver<double> solver;
  QpSettings<double> settings;
  std::vector<QpResult<double>> seeds, answers;
  for (std::size_t i = 0; i < suite.problems.size(); ++i) {
    seeds.push_back(solver.solve(suite.predecessors[i], settings));
    answers.push_back(solver.solve(suite.problems[i], settings));
  }
  QpResult<double> result;
  double iterations = 0, active = 0;
  for (std::size_t i = 0; i < suite.problems.size(); ++i) {
    result.active_set = seeds[i].active_set;
    solver.solve_into(suite.problems[i], settings, result, warm ? QpStart::Warm : QpStart::Cold);
    check_same(result, answers[i]);
    iterations += result.iterations;
    active += static_cast<double>(result.active_set.size());
  }
  for (auto _ : state) {
    for (std::size_t i = 0; i < suite.problems.size(); ++i) {
      if (warm) result.active_set = seeds[i].active_set;  // the previous answer (no allocation)
      solver.solve_into(suite.problems[i], settings, result, warm ? QpStart::Warm : QpStart::Cold);
      benchmark::DoNotOptimize(result.x.data());
    }
  }
  report_suite(state, suite.problems.size(), iterations, active);
}

/// Hot starts (QpStart::WarmSameMatrices): problem i after its predecessor, which has the same
/// H and C (the Random suite: g and the bounds moved by 1 %). Each iteration solves the
/// predecessor untimed, so that the solver holds its factor of H and its final working set, then
/// times problem i seeded by the predecessor's active set.
void BM_SuiteHot(benchmark::State& state, std::size_t which) {
  const Suite& suite = suites()[which];
  DualActiveSetSolver<double> solver;
  QpSettings<double> settings;
  std::vector<QpResult<double>> answers;
  for (const QpProblem<double>& p : suite.problems) answers.push_back(solver.solve(p, settings));
  QpResult<double> result, seed;
  double iterations = 0, active = 0;
  for (std::size_t i = 0; i < suite.problems.size(); ++i) {
    solver.solve_into(suite.predecessors[i], settings, seed, QpStart::Cold);
    result.active_set = seed.active_set;
    solver.solve_into(suite.problems[i], settings, result, QpStart::WarmSameMatrices);
    check_same(result, answers[i]);
    iterations += result.iterations;
    active += static_cast<double>(result.active_set.size());
  }
  for (auto _ : state) {
    for (std::size_t i = 0; i < suite.problems.size(); ++i) {
      state.PauseTiming();
      solver.solve_into(suite.predecessors[i], settings, seed, QpStart::Cold);
      result.active_set = seed.active_set;
      state.ResumeTiming();
      solver.solve_into(suite.problems[i], settings, result, QpStart::WarmSameMatrices);
      benchmark::DoNotOptimize(result.x.data());
    }
  }
  report_suite(state, suite.problems.size(), iterations, active);
}

void BM_SuiteTextbook(benchmark::State& state, std::size_t which) {
  const Suite& suite = suites()[which];
  std::vector<QpProblem<double>> dense;
  for (const QpProblem<double>& p : suite.problems) dense.push_back(textbook_form(p));
  TextbookGoldfarbIdnani gi;
  Vector x;
  double iterations = 0, active = 0;
  for (std::size_t i = 0; i < dense.size(); ++i) {
    if (!gi.solve(dense[i], x)) {
      state.SkipWithError("baseline infeasible");
      return;
    }
    QpResult<double> mine = DualActiveSetSolver<double>().solve(suite.problems[i]);
    QpResult<double> theirs = mine;
    theirs.x = x;
    check_same(mine, theirs);
    iterations += gi.iterations;
    active += static_cast<double>(gi.active);
  }
  for (auto _ : state) {
    for (const QpProblem<double>& p : dense) {
      gi.solve(p, x);
      benchmark::DoNotOptimize(x.data());
    }
  }
  report_suite(state, dense.size(), iterations, active);
}

#if defined(TOPOCOORDS_BENCH_HAVE_IPOPT)
// Ipopt cold (an interior-point method has no warm start from an active set), checked against
// the built-in solver on the same problem.
void BM_Ipopt(benchmark::State& state, Shape shape, bool structured, bool rows_for_bounds,
              topocoords::IpoptQpOptions options) {
  Frames f = make_frames(shape, kSeed);
  QpProblem<double> p = f.current;
  if (structured) p = as_structured(p, f.Jt);
  if (rows_for_bounds) p = bounds_as_rows(p);
  topocoords::IpoptQpSolver<double> solver(options);
  QpResult<double> result;
  QpSettings<double> settings;
  if (!options.polish) settings.verify_solution = false;  // Ipopt's iterate as it is
  solver.solve_into(p, settings, result);
  check_same(result, DualActiveSetSolver<double>().solve(f.current));
  for (auto _ : state) {
    solver.solve_into(p, settings, result);
    benchmark::DoNotOptimize(result.x.data());
  }
  report(state, result);
}

// The suites with Ipopt (cold; the polish on), every answer checked against the built-in one.
void BM_SuiteIpopt(benchmark::State& state, std::size_t which) {
  const Suite& suite = suites()[which];
  topocoords::IpoptQpSolver<double> solver;
  QpSettings<double> settings;
  QpResult<double> result;
  double iterations = 0, active = 0;
  for (const QpProblem<double>& p : suite.problems) {
    solver.solve_into(p, settings, result);
    check_same(result, DualActiveSetSolver<double>().solve(p, settings));
    iterations += result.iterations;
    active += static_cast<double>(result.active_set.size());
  }
  for (auto _ : state) {
    for (const QpProblem<double>& p : suite.problems) {
      solver.solve_into(p, settings, result);
      benchmark::DoNotOptimize(result.x.data());
    }
  }
  report_suite(state, suite.problems.size(), iterations, active);
}

void register_ipopt(const std::string& tag, Shape shape, bool coordinate_tracking) {
  using topocoords::IpoptGramForm;
  topocoords::IpoptQpOptions polished, raw, lifted, gram_dense;
  raw.polish = false;
  lifted.gram = IpoptGramForm::Lifted;
  gram_dense.gram = IpoptGramForm::Dense;
  benchmark::RegisterBenchmark(("Ipopt/DenseCold/" + tag).c_str(), BM_Ipopt, shape, false, false, polished)
      ->Unit(benchmark::kMillisecond);
  if (!coordinate_tracking) {
    benchmark::RegisterBenchmark(("Ipopt/DenseColdRaw/" + tag).c_str(), BM_Ipopt, shape, false, false, raw)
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("Ipopt/StructuredCold/" + tag).c_str(), BM_Ipopt, shape, true, false, polished)
        ->Unit(benchmark::kMillisecond);
  } else {
    benchmark::RegisterBenchmark(("Ipopt/StructuredLifted/" + tag).c_str(), BM_Ipopt, shape, true, false, lifted)
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("Ipopt/StructuredGramDense/" + tag).c_str(), BM_Ipopt, shape, true, false, gram_dense)
        ->Unit(benchmark::kMillisecond);
  }
}
#endif

void register_all() {
  struct Named {
    const char* name;
    Shape shape;
  };
  const Named writhe_tracking[] = {{"n42_m64", kSmall}, {"n288_m400", kLarge}};
  for (const Named& c : writhe_tracking) {
    const std::string tag = c.name;
    benchmark::RegisterBenchmark(("Baseline/Cholesky/" + tag).c_str(), BM_Cholesky, c.shape, false);
    benchmark::RegisterBenchmark(("Baseline/CholeskyInverse/" + tag).c_str(), BM_Cholesky, c.shape, true);
    benchmark::RegisterBenchmark(("Baseline/GoldfarbIdnani/" + tag).c_str(), BM_TextbookGI, c.shape);
    benchmark::RegisterBenchmark(("DualActiveSet/DenseCold/" + tag).c_str(), BM_Cold, c.shape, false, false);
    benchmark::RegisterBenchmark(("DualActiveSet/DenseWarm/" + tag).c_str(), BM_Warm, c.shape, false);
    benchmark::RegisterBenchmark(("DualActiveSet/StructuredCold/" + tag).c_str(), BM_Cold, c.shape, true, false);
#if defined(TOPOCOORDS_BENCH_HAVE_IPOPT)
    register_ipopt(tag, c.shape, false);
#endif
  }
  const Named coordinate_tracking[] = {{"n42_m64_k6", kSmallCoord},
                                       {"n288_m400_k32", kLargeCoord},
                                       {"n288_m400_k96", kLargeCoordCrossover}};
  for (const Named& c : coordinate_tracking) {
    const std::string tag = c.name;
    benchmark::RegisterBenchmark(("Baseline/GoldfarbIdnani/" + tag).c_str(), BM_TextbookGI, c.shape);
    benchmark::RegisterBenchmark(("DualActiveSet/DenseCold/" + tag).c_str(), BM_Cold, c.shape, false, false);
    benchmark::RegisterBenchmark(("DualActiveSet/StructuredCold/" + tag).c_str(), BM_Cold, c.shape, true, false);
    benchmark::RegisterBenchmark(("DualActiveSet/StructuredWarm/" + tag).c_str(), BM_Warm, c.shape, true);
#if defined(TOPOCOORDS_BENCH_HAVE_IPOPT)
    register_ipopt(tag, c.shape, true);
#endif
  }
  struct NamedSuite {
    const char* name;
    Suite suite;
  };
  NamedSuite named[] = {{"Random/n150_m300", random_suite(150, 300, 8)},
                        {"Eq9/n42_k6_m64", eq9_sequence({42, 6, 64, 3, 0.0}, 21, 7)},
                        {"Eq9/n84_k12_m104", eq9_sequence({84, 12, 104, 24, 0.0}, 21, 8)},
                        {"Eq9/n288_k32_m400", eq9_sequence({288, 32, 400, 24, 0.75}, 11, 9)}};
  for (NamedSuite& ns : named) {
    const std::size_t id = suites().size();
    suites().push_back(std::move(ns.suite));
    const std::string tag = ns.name;
    benchmark::RegisterBenchmark(("Baseline/GoldfarbIdnani/" + tag).c_str(), BM_SuiteTextbook, id);
    benchmark::RegisterBenchmark(("DualActiveSet/Cold/" + tag).c_str(), BM_SuiteBuiltIn, id, false);
    benchmark::RegisterBenchmark(("DualActiveSet/Warm/" + tag).c_str(), BM_SuiteBuiltIn, id, true);
    // H changes from frame to frame in the eq. (9) sequences: a hot start applies to Random only
    if (tag.rfind("Random", 0) == 0) {
      benchmark::RegisterBenchmark(("DualActiveSet/Hot/" + tag).c_str(), BM_SuiteHot, id);
    }
#if defined(TOPOCOORDS_BENCH_HAVE_IPOPT)
    benchmark::RegisterBenchmark(("Ipopt/Cold/" + tag).c_str(), BM_SuiteIpopt, id);
#endif
  }
  benchmark::RegisterBenchmark("DualActiveSet/BoundsNative/n288_m400", BM_Cold, kLargeBounds, false, false);
  benchmark::RegisterBenchmark("DualActiveSet/BoundsAsRows/n288_m400", BM_Cold, kLargeBounds, false, true);
#if defined(TOPOCOORDS_BENCH_HAVE_IPOPT)
  benchmark::RegisterBenchmark("Ipopt/BoundsNative/n288_m400", BM_Ipopt, kLargeBounds, false, false,
                               topocoords::IpoptQpOptions())
      ->Unit(benchmark::kMillisecond);
#endif
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
