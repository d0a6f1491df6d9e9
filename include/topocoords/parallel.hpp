// topocoords/parallel.hpp — the optional parallel path of the writhe kernels: ParallelSettings
// (how many tasks, from which size on) and ParallelFor, the hook through which an engine runs
// the tasks on its own job system instead of the default std::threads.
//
// A WritheWorkspace runs serially until it is given settings (WritheWorkspace::set_parallel);
// the writhe matrices, self-writhe matrices and writhe gradients computed with that workspace
// are then split into column blocks, one task each, when they have at least min_pairs segment
// pairs. Every entry is computed by the same arithmetic whatever the split, so the results are
// bit-identical to the serial ones for any number of tasks. docs/performance.md has the measured
// speed-up and the threshold.
#pragma once

#include <cstddef>
#include <functional>

namespace topocoords {

/// A parallel-for: must call task(t) exactly once for every t in [0, tasks), possibly
/// concurrently and in any order, and return only when every call has returned. The tasks are
/// independent (each writes its own columns of the result and its own scratch) and do not
/// throw. Plugging in a job system:
/// \code
///   topocoords::ParallelSettings par;
///   par.threads = jobs.worker_count();  // tasks per matrix
///   par.parallel_for = [&jobs](std::ptrdiff_t tasks,
///                              const std::function<void(std::ptrdiff_t)>& task) {
///     jobs.run_and_wait(tasks, [&task](std::ptrdiff_t t) { task(t); });
///   };
///   workspace.set_parallel(par);
/// \endcode
using ParallelFor =
    std::function<void(std::ptrdiff_t tasks, const std::function<void(std::ptrdiff_t task)>& task)>;

/// How the writhe kernels split large matrices (see the file comment).
struct ParallelSettings {
  /// Number of tasks a large matrix is split into (blocks of columns). 0: the number of hardware
  /// threads (std::thread::hardware_concurrency()); 1: always serial.
  int threads = 0;
  /// Matrices with fewer segment pairs (n1 * n2) than this are computed serially by the caller:
  /// below it, starting the tasks costs more than they save (docs/performance.md).
  std::ptrdiff_t min_pairs = std::ptrdiff_t(1) << 17;
  /// Runs the tasks. Empty: threads - 1 new std::threads plus the calling thread, joined before
  /// the call returns (if a thread cannot be started, the caller runs its tasks).
  ParallelFor parallel_for;

  /// Settings that never split (the default of a WritheWorkspace).
  static ParallelSettings serial() {
    ParallelSettings s;
    s.threads = 1;
    return s;
  }
};

}  // namespace topocoords
