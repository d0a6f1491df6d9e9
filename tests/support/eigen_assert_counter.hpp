// tests/support/eigen_assert_counter.hpp — makes every Eigen assertion of a test executable live
// (also in Release) and counts its failures in g_eigen_failures instead of aborting; with
// EIGEN_RUNTIME_NO_MALLOC, a heap allocation inside a scope that forbids it
// (Eigen::internal::set_is_malloc_allowed(false)) is such a failure. Tests end with
// CHECK(g_eigen_failures == 0). Include it before anything that includes Eigen.
#pragma once

#if defined(EIGEN_WORLD_VERSION)
#error "support/eigen_assert_counter.hpp must be included before Eigen"
#endif

#include <string>

inline long g_eigen_failures = 0;  // failed Eigen assertions so far
inline std::string g_eigen_last;   // the last one, with its place

inline void count_eigen_assert_failure(const char* condition, const char* file, int line) {
  ++g_eigen_failures;
  g_eigen_last = std::string(condition) + " at " + file + ":" + std::to_string(line);
}

#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(x) \
  ((x) ? static_cast<void>(0) : ::count_eigen_assert_failure(#x, __FILE__, __LINE__))
