// topocoords/detail/parallel.hpp — running the tasks of ParallelSettings (topocoords/parallel.hpp)
// and splitting a range of columns into them. Not part of the public API.
#pragma once

#include <cmath>
#include <cstddef>
#include <functional>
#include <system_error>
#include <thread>
#include <vector>

#include "topocoords/parallel.hpp"

namespace topocoords {
namespace detail {

/// The number of tasks to split `pairs` segment pairs into under `s` (1: serial).
inline std::ptrdiff_t task_count(const ParallelSettings& s, std::ptrdiff_t pairs,
                                 std::ptrdiff_t columns) {
  if (s.threads == 1 || pairs < s.min_pairs || columns < 2) {
    return 1;
  }
  std::ptrdiff_t t = s.threads;
  if (t <= 0) {
    t = static_cast<std::ptrdiff_t>(std::thread::hardware_concurrency());
  }
  t = t < 1 ? 1 : t;
  return t < columns ? t : columns;
}

/// Calls task(t) for t in [0, tasks) through s.parallel_for, or on std::threads when it is empty.
/// tasks == 1 runs in the caller without touching either.
template <class Task>
inline void run_tasks(const ParallelSettings& s, std::ptrdiff_t tasks, const Task& task) {
  if (tasks <= 1) {
    task(0);
    return;
  }
  const std::function<void(std::ptrdiff_t)> fn = [&task](std::ptrdiff_t t) { task(t); };
  if (s.parallel_for) {
    s.parallel_for(tasks, fn);
    return;
  }
  std::vector<std::thread> threads;
  threads.reserve(static_cast<std::size_t>(tasks - 1));
  std::ptrdiff_t started = 1;  // task 0 is the caller's
  for (; started < tasks; ++started) {
    try {
      threads.emplace_back(fn, started);
    } catch (const std::system_error&) {
      break;  // no more threads: the caller runs the rest
    }
  }
  task(0);
  for (std::ptrdiff_t t = started; t < tasks; ++t) {
    task(t);
  }
  for (std::thread& th : threads) {
    th.join();
  }
}

/// Column boundaries of task t of `tasks` over columns [0, n2): equal work for a full matrix,
/// equal areas of the strict upper triangle (column j has ~j pairs) for a self-writhe matrix.
inline std::ptrdiff_t task_column(std::ptrdiff_t t, std::ptrdiff_t tasks, std::ptrdiff_t n2,
                                  bool triangular) {
  if (t <= 0) {
    return 0;
  }
  if (t >= tasks) {
    return n2;
  }
  if (!triangular) {
    return (n2 * t) / tasks;
  }
  const double f = std::sqrt(static_cast<double>(t) / static_cast<double>(tasks));
  const auto j = static_cast<std::ptrdiff_t>(f * static_cast<double>(n2));
  return j < 0 ? 0 : (j > n2 ? n2 : j);
}

}  // namespace detail
}  // namespace topocoords
