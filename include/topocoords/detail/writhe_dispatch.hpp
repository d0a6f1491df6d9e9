// topocoords/detail/writhe_dispatch.hpp — the batched writhe kernels for every target of the
// build (topocoords/kernel_target.hpp) and the calls that choose one: the per-pass kernel headers
// (detail/kernel_pass.hpp) compiled for the build's flags in namespace detail and, where
// dispatch is on, again for AVX2 + FMA (namespace detail::avx2_fma) and AVX-512F
// (detail::avx512) under target pragmas; KernelScratch holds each target's scratch,
// dispatch_writhe / dispatch_writhe_gradients run one. Not part of the public API: use
// topocoords/writhe.hpp and topocoords/jacobian.hpp.
//
// Every header a kernel header includes is included by the first pass, outside the pragmas, so
// that the later passes compile only the kernels' own functions for the wider targets (an inline
// function of Eigen or the standard library compiled there could be the one the linker keeps for
// callers on any CPU). Those functions are called only after the CPU check.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "topocoords/detail/parallel.hpp"
#include "topocoords/detail/writhe_storage.hpp"
#include "topocoords/kernel_target.hpp"

// Pass 0: the build's own flags.
#include "topocoords/detail/writhe_gradient_kernel.hpp"  // (includes the other kernel headers)

#if TOPOCOORDS_KERNEL_DISPATCH
#include <immintrin.h>
#endif

#if TOPOCOORDS_KERNEL_DISPATCH_AVX2
// Pass 1: AVX2 + FMA.
TOPOCOORDS_DETAIL_PUSH_AVX2
#undef TOPOCOORDS_KERNEL_PASS
#define TOPOCOORDS_KERNEL_PASS 1
#ifdef TOPOCOORDS_KERNEL_TOGGLE
#undef TOPOCOORDS_KERNEL_TOGGLE
#else
#define TOPOCOORDS_KERNEL_TOGGLE
#endif
#include "topocoords/detail/writhe_gradient_kernel.hpp"  // NOLINT(readability-duplicate-include)
TOPOCOORDS_DETAIL_POP_TARGET
#endif

#if TOPOCOORDS_KERNEL_DISPATCH_AVX512
// Pass 2: AVX-512F (with AVX2 and FMA).
TOPOCOORDS_DETAIL_PUSH_AVX512
#undef TOPOCOORDS_KERNEL_PASS
#define TOPOCOORDS_KERNEL_PASS 2
#ifdef TOPOCOORDS_KERNEL_TOGGLE
#undef TOPOCOORDS_KERNEL_TOGGLE
#else
#define TOPOCOORDS_KERNEL_TOGGLE
#endif
#include "topocoords/detail/writhe_gradient_kernel.hpp"  // NOLINT(readability-duplicate-include)
TOPOCOORDS_DETAIL_POP_TARGET
#endif

#if TOPOCOORDS_KERNEL_DISPATCH
#undef TOPOCOORDS_KERNEL_PASS
#define TOPOCOORDS_KERNEL_PASS 0
#include "topocoords/detail/kernel_pass.hpp"  // the pass-0 macros again
#endif

namespace topocoords {
namespace detail {

/// The scratch of the batched kernels for each target of the build, and the fallback counts of
/// the last call (WritheWorkspace::last_recomputed, ...). Grown by the target that runs.
template <class T>
struct KernelScratch {
  WritheScratch<T> build_scratch;
#if TOPOCOORDS_KERNEL_DISPATCH_AVX2
  avx2_fma::WritheScratch<T> avx2_scratch;
#endif
#if TOPOCOORDS_KERNEL_DISPATCH_AVX512
  avx512::WritheScratch<T> avx512_scratch;
#endif
  std::ptrdiff_t last_recomputed = 0;
  std::ptrdiff_t last_alternate = 0;
  std::ptrdiff_t last_precise = 0;

  void resize(std::ptrdiff_t N1, std::ptrdiff_t N2);
  void clear_counts() {
    last_recomputed = 0;
    last_alternate = 0;
    last_precise = 0;
  }
  template <class Scratch>
  void take_counts(const Scratch& s) {
    last_recomputed = s.last_recomputed;
    last_alternate = s.last_alternate;
    last_precise = s.last_precise;
  }
};

/// Calls run(pass, scratch) with the KernelPass value and the scratch of the current target (the
/// one switch over the targets).
template <class T, class Run>
inline void with_kernel_target(KernelScratch<T>& ks, const Run& run) {
  switch (writhe_kernel_choice_now()) {
#if TOPOCOORDS_KERNEL_DISPATCH_AVX2
    case KernelTarget::Avx2Fma:
      run(avx2_fma::KernelPass{}, ks.avx2_scratch);
      return;
#endif
#if TOPOCOORDS_KERNEL_DISPATCH_AVX512
    case KernelTarget::Avx512:
      run(avx512::KernelPass{}, ks.avx512_scratch);
      return;
#endif
    default:
      run(KernelPass{}, ks.build_scratch);
  }
}

template <class T>
inline void KernelScratch<T>::resize(std::ptrdiff_t N1, std::ptrdiff_t N2) {
  with_kernel_target(*this, [&](auto, auto& ws) { ws.resize(N1, N2); });
}

/// batched_writhe (detail/writhe_kernel.hpp) with the current target; accurate_fn(i, j) is passed
/// on type-erased (AccurateEntry), so the kernels' columns are compiled once per T and target.
template <class T, class D1, class D2, class Accurate>
inline void dispatch_writhe(const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2,
                            bool self, T* out, std::ptrdiff_t ld, KernelScratch<T>& ks,
                            const Accurate& accurate_fn, const ParallelSettings& par) {
  const AccurateEntry<T> accurate(accurate_fn);
  with_kernel_target(ks, [&](auto pass, auto& ws) {
    batched_writhe(pass, P1, P2, self, out, ld, ws, accurate, par);  // the pass's, by ADL
    ks.take_counts(ws);
  });
}

/// batched_writhe_gradients (detail/writhe_gradient_kernel.hpp) with the current target (the
/// callback type-erased as for dispatch_writhe).
template <class T, class D1, class D2, class Accurate>
inline void dispatch_writhe_gradients(const Eigen::MatrixBase<D1>& P1,
                                      const Eigen::MatrixBase<D2>& P2, bool self, T* G,
                                      std::ptrdiff_t ldg, KernelScratch<T>& ks,
                                      const Accurate& accurate_fn, const ParallelSettings& par) {
  const AccurateGradient<T> accurate(accurate_fn);
  with_kernel_target(ks, [&](auto pass, auto& ws) {
    batched_writhe_gradients(pass, P1, P2, self, G, ldg, ws, accurate, par);
    ks.take_counts(ws);
  });
}

}  // namespace detail
}  // namespace topocoords
