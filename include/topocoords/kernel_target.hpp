// topocoords/kernel_target.hpp — the instruction set the batched writhe kernels run with
// (writhe_matrix, self_writhe_matrix and their gradients for float and double; writhe.hpp,
// jacobian.hpp). A header-only kernel is compiled with the user's flags: a build for the x86-64
// baseline (SSE2, CMake's Release without -march) would run at a fifth of the speed the CPU has.
// Where dispatch is on, the kernels are compiled once for the build's flags and again for each
// wider instruction set (in their own namespaces, under target pragmas: nothing else is compiled
// for them), and each call runs the widest copy the CPU has. docs/math.md §7, "Kernel targets",
// has the scheme; docs/performance.md the rates per target.
//
// With gcc or clang on x86-64, unless TOPOCOORDS_NO_KERNEL_DISPATCH or TOPOCOORDS_SIMD_GENERIC is
// defined: TOPOCOORDS_KERNEL_DISPATCH_AVX2 = 1 when the build's flags lack AVX2 or FMA,
// TOPOCOORDS_KERNEL_DISPATCH_AVX512 = 1 when they lack AVX-512F (either can be defined to 0
// beforehand to leave that copy out: each copy costs compile time in the units that call the
// kernels); TOPOCOORDS_KERNEL_DISPATCH is 1 when either is. Define the same macros in every
// translation unit of a program (as for any compile-time setting of a header-only library).
//
// Results are bit-identical across calls, threads and task splits of one target; the two
// targets round differently (FMA, vector width), within the accuracy writhe.hpp documents.
// A program that needs the same bits on every machine (replays, lockstep networking) chooses
// KernelTarget::Build.
#pragma once

#include <atomic>

#if !defined(TOPOCOORDS_NO_KERNEL_DISPATCH) && !defined(TOPOCOORDS_SIMD_GENERIC) && \
    defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#if !defined(TOPOCOORDS_KERNEL_DISPATCH_AVX2)
#if !(defined(__AVX2__) && defined(__FMA__))
#define TOPOCOORDS_KERNEL_DISPATCH_AVX2 1
#else
#define TOPOCOORDS_KERNEL_DISPATCH_AVX2 0
#endif
#endif
#if !defined(TOPOCOORDS_KERNEL_DISPATCH_AVX512)
#if !defined(__AVX512F__)
#define TOPOCOORDS_KERNEL_DISPATCH_AVX512 1
#else
#define TOPOCOORDS_KERNEL_DISPATCH_AVX512 0
#endif
#endif
#else
#undef TOPOCOORDS_KERNEL_DISPATCH_AVX2
#undef TOPOCOORDS_KERNEL_DISPATCH_AVX512
#define TOPOCOORDS_KERNEL_DISPATCH_AVX2 0
#define TOPOCOORDS_KERNEL_DISPATCH_AVX512 0
#endif
#define TOPOCOORDS_KERNEL_DISPATCH (TOPOCOORDS_KERNEL_DISPATCH_AVX2 || TOPOCOORDS_KERNEL_DISPATCH_AVX512)

// The target regions of the dispatched copies (detail/writhe_dispatch.hpp): every function
// declared between PUSH and POP is compiled for that target.
#if TOPOCOORDS_KERNEL_DISPATCH && defined(__clang__)
#define TOPOCOORDS_DETAIL_PUSH_AVX2 \
  _Pragma("clang attribute push(__attribute__((target(\"avx2,fma\"))), apply_to = function)")
#define TOPOCOORDS_DETAIL_PUSH_AVX512 \
  _Pragma("clang attribute push(__attribute__((target(\"avx512f,avx2,fma\"))), apply_to = function)")
#define TOPOCOORDS_DETAIL_POP_TARGET _Pragma("clang attribute pop")
#elif TOPOCOORDS_KERNEL_DISPATCH
#define TOPOCOORDS_DETAIL_PUSH_AVX2 _Pragma("GCC push_options") _Pragma("GCC target(\"avx2,fma\")")
#define TOPOCOORDS_DETAIL_PUSH_AVX512 \
  _Pragma("GCC push_options") _Pragma("GCC target(\"avx512f,avx2,fma\")")
#define TOPOCOORDS_DETAIL_POP_TARGET _Pragma("GCC pop_options")
#endif

namespace topocoords {

/// The instruction sets the batched writhe kernels can run with.
enum class KernelTarget {
  Build,    ///< what the translation unit's compiler flags enable (SSE2 ... AVX-512F, or generic)
  Avx2Fma,  ///< x86-64 AVX2 + FMA (4 doubles a vector), compiled in addition where the flags lack it
  Avx512,   ///< x86-64 AVX-512F (8 doubles a vector, mask registers), likewise
};

namespace detail {

/// 0: not decided yet; else 1 + the KernelTarget. One per program.
inline std::atomic<int> writhe_kernel_choice{0};

/// True when the CPU (and the OS, for the vector register state) runs AVX2 and FMA code.
inline bool cpu_has_avx2_fma() {
#if TOPOCOORDS_KERNEL_DISPATCH
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
  return false;
#endif
}

/// True when the CPU (and the OS) runs AVX-512F code (with AVX2 and FMA).
inline bool cpu_has_avx512() {
#if TOPOCOORDS_KERNEL_DISPATCH
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && cpu_has_avx2_fma();
#else
  return false;
#endif
}

}  // namespace detail

/// True when this build has target t and the CPU runs it (Build always; Avx2Fma and Avx512
/// where the build dispatches to them and the CPU has them).
inline bool writhe_kernel_target_available(KernelTarget t) {
  switch (t) {
    case KernelTarget::Build:
      return true;
    case KernelTarget::Avx2Fma:
      return TOPOCOORDS_KERNEL_DISPATCH_AVX2 && detail::cpu_has_avx2_fma();
    case KernelTarget::Avx512:
      return TOPOCOORDS_KERNEL_DISPATCH_AVX512 && detail::cpu_has_avx512();
  }
  return false;
}

namespace detail {

/// The current choice (decided on first use: the widest target available).
inline KernelTarget writhe_kernel_choice_now() {
  int c = writhe_kernel_choice.load(std::memory_order_relaxed);
  if (c == 0) {
    KernelTarget best = KernelTarget::Build;
    if (writhe_kernel_target_available(KernelTarget::Avx512)) {
      best = KernelTarget::Avx512;
    } else if (writhe_kernel_target_available(KernelTarget::Avx2Fma)) {
      best = KernelTarget::Avx2Fma;
    }
    int expected = 0;
    const int automatic = 1 + static_cast<int>(best);
    c = writhe_kernel_choice.compare_exchange_strong(expected, automatic,
                                                     std::memory_order_relaxed)
            ? automatic
            : expected;
  }
  return static_cast<KernelTarget>(c - 1);
}

}  // namespace detail

/// The target the kernels run with now: the widest available, unless set_writhe_kernel_target
/// chose another.
inline KernelTarget writhe_kernel_target() { return detail::writhe_kernel_choice_now(); }

/// Chooses the target of every later kernel call in the program (all threads; a call running
/// meanwhile finishes with the target it started with). Returns false, and changes nothing, when
/// t is not available (writhe_kernel_target_available).
inline bool set_writhe_kernel_target(KernelTarget t) {
  if (!writhe_kernel_target_available(t)) {
    return false;
  }
  detail::writhe_kernel_choice.store(1 + static_cast<int>(t), std::memory_order_relaxed);
  return true;
}

}  // namespace topocoords
