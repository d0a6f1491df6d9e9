// tests/support/test_counts.hpp — the trial counts of the long sweeps, overridable from the
// environment so that CI's sanitizer build runs fewer (.ci/run sets TOPOCOORDS_TEST_SCENES,
// TOPOCOORDS_TEST_COPLANAR_RUNS, TOPOCOORDS_TEST_IPOPT_SWEEP_DIVISOR and
// TOPOCOORDS_TEST_PARALLEL_RUNS; the Release build runs the defaults).
#pragma once

#include <algorithm>
#include <cstdlib>

namespace topocoords_test {

/// The integer in environment variable `name`, clamped to [lo, hi]; `fallback` when it is unset.
/// Text that is not a number reads as 0 (std::atoi), so it is clamped to lo.
inline int env_count(const char* name, int fallback, int lo, int hi) {
  const char* text = std::getenv(name);
  if (text == nullptr) return fallback;
  return std::clamp(std::atoi(text), lo, hi);
}

}  // namespace topocoords_test
