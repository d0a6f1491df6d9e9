// topocoords/parallel.hpp — the optional parallel path of the writhe kernels: ParallelSettings
// (how many tasks, from which size on) and ParallelFor, the hook through which an engine runs
// the tasks on its own job system instead of the default std::threads.
//
// A WritheWorkspace runs serially until it is given settings (WritheWorkspace::set_parallel);
// the writhe matrices, self-writhe matrices and writhe gradients computed with that workspace
// are then split into threads x tasks_per_thread blocks of columns, one task each, when they
// have at least min_pairs segment pairs; the threads claim the tasks in turn, so a core that is
// slower or busy with other work takes fewer. Every entry is computed by the same arithmetic
// whatever the split, so the results are bit-identical to the serial ones for any number of
// tasks. docs/performance.md has the measured speed-up and the threshold.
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
  /// Number of threads that run a large matrix's tasks (the caller is one of them). 0: the
  /// number of hardware threads (std::thread::hardware_concurrency()); 1: always serial.
  int threads = 0;
  /// A large matrix is split into threads * tasks_per_thread tasks (blocks of columns; at most
  /// one per column), which the threads claim one at a time: with more than one task per thread
  /// the work stays balanced when the cores run at different speeds (another process on one of
  /// them). The default threads keep one scratch each in the workspace (about 64 KB for
  /// double); a ParallelFor, which may run every task at once, one per task. Values below 1
  /// count as 1 (one block per thread).
  int tasks_per_thread = 8;
  /// Matrices with fewer segment pairs (n1 * n2) than this are computed serially by the caller:
  /// below it, starting the tasks costs more than they save (docs/performance.md).
  std::ptrdiff_t min_pairs = std::ptrdiff_t(1) << 17;
  /// Runs the tasks. Empty: threads - 1 new std::threads plus the calling thread, each claiming
  /// the next task until none is left, joined before the call returns (if a thread cannot be
  /// started, the others run its tasks). A ParallelFor given here is passed the task count,
  /// threads * tasks_per_thread, and may run the tasks on any number of workers.
  ParallelFor parallel_for;

  /// Settings that never split (the default of a WritheWorkspace).
  static ParallelSettings serial() {
    ParallelSettings s;
    s.threads = 1;
    return s;
  }
};

}  // namespace topocoords
