// Tests of the built-in QP solver's memory behaviour (topocoords/qp/dual_active_set.hpp):
// repeated solves of one size allocate nothing, and an allocation that fails inside a solve is
// a status, not an exception.
//
// This file counts heap allocations, so it must see Eigen's allocator: Eigen's own check
// (EIGEN_RUNTIME_NO_MALLOC) is routed to a counter through eigen_assert, and operator new is
// replaced to count std:: allocations. Both are defined before anything includes Eigen, and
// this translation unit is the only one of test_qp_alloc that includes Eigen; it compiles the
// solver itself (header-only: no TOPOCOORDS_EXTERN_TEMPLATES, tests/CMakeLists.txt).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>

namespace qp_alloc {
inline int eigen_heap = 0;        // Eigen allocations while forbidden
inline int news = 0;              // operator new calls while counting
inline bool counting = false;
inline bool fail_allocations = false;  // inject std::bad_alloc
inline void eigen_assert_failed(const char* what, const char* file, int line) {
  if (std::strstr(what, "heap allocation is forbidden") != nullptr) {
    ++eigen_heap;
    if (fail_allocations) throw std::bad_alloc();
    return;
  }
  std::fprintf(stderr, "eigen_assert failed: %s at %s:%d\n", what, file, line);
  std::abort();
}
}  // namespace qp_alloc

#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(x) ((x) ? static_cast<void>(0) : ::qp_alloc::eigen_assert_failed(#x, __FILE__, __LINE__))

void* operator new(std::size_t size) {
  if (qp_alloc::counting) {
    ++qp_alloc::news;
    if (qp_alloc::fail_allocations) throw std::bad_alloc();
  }
  void* p = std::malloc(size == 0 ? 1 : size);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new[](std::size_t size) { return ::operator new(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return ::operator new(size);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, const std::nothrow_t& tag) noexcept { return ::operator new(size, tag); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

#include <catch2/catch.hpp>

#include <random>

#include "support/qp_problems.hpp"
#include "topocoords/qp.hpp"
#include "topocoords/qp/dual_active_set.hpp"

using topocoords::DualActiveSetSolver;
using topocoords::QpHessianForm;
using topocoords::QpResult;
using topocoords::QpSettings;
using topocoords::QpStart;
using topocoords::QpStatus;
using topocoords_test::RandomQpShape;
using topocoords_test::random_qp;
using topocoords_test::relative_kkt;

namespace {

struct AllocationScope {
  AllocationScope() {
    qp_alloc::eigen_heap = 0;
    qp_alloc::news = 0;
    qp_alloc::counting = true;
    Eigen::internal::set_is_malloc_allowed(false);
  }
  ~AllocationScope() { stop(); }
  void stop() {
    Eigen::internal::set_is_malloc_allowed(true);
    qp_alloc::counting = false;
  }
  int total() const { return qp_alloc::eigen_heap + qp_alloc::news; }
};

}  // namespace

TEST_CASE("qp: repeated solves of the same size do not allocate", "[qp][alloc]") {
  std::mt19937_64 rng(8);
  std::normal_distribution<double> gauss(0, 1);
  struct Case {
    int n, me, mi;
    bool bounds;
    int structured_k;  // -1: dense H
    int zero_columns;  // leading columns of J that are zero (decoupled); the next frame one more
  };
  // dense H; the low-rank path (3k <= n); H formed from J (3k > n, sizes at which a plain
  // Eigen product J'J would allocate its packing buffers); the eq. (9) sizes; the step's H
  // (human42, two_humans) with J zero on some columns, the count changing between frames.
  const Case cases[] = {{60, 4, 100, true, -1, 0},   {42, 2, 64, false, -1, 0},
                        {50, 3, 80, true, 10, 0},    {30, 2, 50, true, 40, 0},
                        {150, 2, 100, true, 400, 0}, {288, 6, 400, true, -1, 0},
                        {42, 12, 112, true, 16, 20}, {84, 24, 208, true, 64, 34}};
  for (const Case& cs : cases) {
    RandomQpShape shape;
    shape.n = cs.n;
    shape.me = cs.me;
    shape.mi = cs.mi;
    shape.bounds = cs.bounds;
    auto p = random_qp<double>(rng, shape);
    if (cs.structured_k >= 0) {
      p.hessian_form = QpHessianForm::DiagonalPlusGram;
      p.d = Eigen::VectorXd::Ones(cs.n);
      p.J = 0.5 * Eigen::MatrixXd::NullaryExpr(cs.structured_k, cs.n, [&]() { return gauss(rng); });
      p.J.leftCols(cs.zero_columns).setZero();
    }
    auto q = p;  // same sizes, other numbers: the next frame
    for (Eigen::Index i = 0; i < q.g.size(); ++i) q.g(i) += 0.1 * gauss(rng);
    if (cs.zero_columns > 0) q.J.col(cs.zero_columns).setZero();

    DualActiveSetSolver<double> solver;
    QpResult<double> result;
    QpSettings<double> settings;
    REQUIRE(solver.solve_into(p, settings, result) == QpStatus::Solved);  // warm-up: allocates
    int counted = 0;
    QpStatus s1, s2, s3, s4;
    {
      AllocationScope scope;
      s1 = solver.solve_into(p, settings, result, QpStart::Cold);
      s2 = solver.solve_into(q, settings, result, QpStart::Warm);
      s3 = solver.solve_into(p, settings, result, QpStart::Warm);
      s4 = solver.solve_into(q, settings, result, QpStart::Cold);
      scope.stop();
      counted = scope.total();
    }
    CAPTURE(cs.n, cs.mi, cs.structured_k, cs.zero_columns, qp_alloc::eigen_heap, qp_alloc::news);
    CHECK(s1 == QpStatus::Solved);
    CHECK(s2 == QpStatus::Solved);
    CHECK(s3 == QpStatus::Solved);
    CHECK(s4 == QpStatus::Solved);
    CHECK(counted == 0);
  }
  // The counters work: a fresh solver does allocate.
  {
    std::mt19937_64 r2(1);
    const auto p = random_qp<double>(r2, RandomQpShape());
    DualActiveSetSolver<double> fresh;
    QpResult<double> result;
    AllocationScope scope;
    (void)fresh.solve_into(p, QpSettings<double>(), result);
    scope.stop();
    CHECK(scope.total() > 0);
  }
}

TEST_CASE("qp: out-of-memory inside solve is a status, not an exception", "[qp][alloc]") {
  std::mt19937_64 rng(3);
  const auto p = random_qp<double>(rng, RandomQpShape());
  DualActiveSetSolver<double> solver;
  QpResult<double> result;
  QpStatus status = QpStatus::Solved;
  {
    AllocationScope scope;
    qp_alloc::fail_allocations = true;
    status = solver.solve_into(p, QpSettings<double>(), result);
    qp_alloc::fail_allocations = false;
    scope.stop();
  }
  CHECK(status == QpStatus::NumericalFailure);
  CHECK(result.status == QpStatus::NumericalFailure);
  // The solver is usable afterwards.
  CHECK(solver.solve_into(p, QpSettings<double>(), result) == QpStatus::Solved);
  CHECK(relative_kkt(p, result).worst() <= 1e-9);
}
