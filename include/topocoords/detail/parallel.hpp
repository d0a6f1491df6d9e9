// topocoords/detail/parallel.hpp — running the tasks of ParallelSettings (topocoords/parallel.hpp)
// and splitting a range of columns into them. Not part of the public API.
#pragma once

#include <atomic>
#include <cmath>
#include <cstddef>
#include <functional>
#include <system_error>
#include <thread>
#include <vector>

#include "topocoords/parallel.hpp"

namespace topocoords {
namespace detail {

/// The number of threads that run the tasks under `s` (at least 1).
inline std::ptrdiff_t thread_count(const ParallelSettings& s) {
  std::ptrdiff_t t = s.threads;
  if (t <= 0) {
    t = static_cast<std::ptrdiff_t>(std::thread::hardware_concurrency());
  }
  return t < 1 ? 1 : t;
}

/// The number of tasks to split `pairs` segment pairs over `columns` columns into under `s`
/// (1: serial): threads * tasks_per_thread, at most one per column.
inline std::ptrdiff_t task_count(const ParallelSettings& s, std::ptrdiff_t pairs,
                                 std::ptrdiff_t columns) {
  const std::ptrdiff_t threads = thread_count(s);
  if (threads == 1 || pairs < s.min_pairs || columns < 2) {
    return 1;
  }
  const std::ptrdiff_t per = s.tasks_per_thread < 1 ? 1 : s.tasks_per_thread;
  const std::ptrdiff_t t = threads * per;
  return t < columns ? t : columns;
}

/// The number of scratch slots run_tasks(s, tasks, ...) hands out: one per thread for the
/// default std::threads (a thread runs its tasks one after the other in its own slot), one per
/// task for a ParallelFor (which may run all of them at once).
inline std::ptrdiff_t slot_count(const ParallelSettings& s, std::ptrdiff_t tasks) {
  if (tasks <= 1) {
    return 1;
  }
  if (s.parallel_for) {
    return tasks;
  }
  const std::ptrdiff_t threads = thread_count(s);
  return threads < tasks ? threads : tasks;
}

/// Calls task(t, slot) for t in [0, tasks), slot in [0, slot_count(s, tasks)) and no two
/// concurrent calls with the same slot: through s.parallel_for (slot = t), or, when it is
/// empty, on the caller and slot_count - 1 new std::threads, each claiming the next task until
/// none is left (slot = the thread's index). tasks == 1 runs task(0, 0) in the caller.
template <class Task>
inline void run_tasks(const ParallelSettings& s, std::ptrdiff_t tasks, const Task& task) {
  if (tasks <= 1) {
    task(std::ptrdiff_t(0), std::ptrdiff_t(0));
    return;
  }
  if (s.parallel_for) {
    const std::function<void(std::ptrdiff_t)> fn = [&task](std::ptrdiff_t t) { task(t, t); };
    s.parallel_for(tasks, fn);
    return;
  }
  std::atomic<std::ptrdiff_t> next{0};
  const auto work = [&next, &task, tasks](std::ptrdiff_t slot) {
    for (std::ptrdiff_t t = next.fetch_add(1, std::memory_order_relaxed); t < tasks;
         t = next.fetch_add(1, std::memory_order_relaxed)) {
      task(t, slot);
    }
  };
  const std::ptrdiff_t threads = slot_count(s, tasks);
  std::vector<std::thread> pool;
  pool.reserve(static_cast<std::size_t>(threads - 1));
  for (std::ptrdiff_t k = 1; k < threads; ++k) {
    try {
      pool.emplace_back(work, k);
    } catch (const std::system_error&) {
      break;  // no more threads: the ones running take the rest
    }
  }
  work(0);
  for (std::thread& th : pool) {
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
