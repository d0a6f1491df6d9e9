// examples/common/timing.hpp — the examples' "median of N runs" timing of a synthesis.
#pragma once

#include <algorithm>
#include <chrono>
#include <vector>

namespace topocoords_examples {

/// Calls run(r) for r = 0 .. runs - 1 and returns the median of their wall times in ms (the
/// upper median for an even count). The caller keeps whichever run's result it needs.
template <class Run>
double median_wall_ms(int runs, Run&& run) {
  std::vector<double> ms;
  ms.reserve(static_cast<std::size_t>(std::max(runs, 0)));
  for (int r = 0; r < runs; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    run(r);
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  if (ms.empty()) return 0.0;
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

}  // namespace topocoords_examples
