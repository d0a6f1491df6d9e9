// topocoords/detail/kernel_pass.hpp — the instruction set of the current compilation pass of the
// writhe kernels. detail/writhe_dispatch.hpp compiles the per-pass kernel headers (simd.hpp,
// simd_atan.hpp, double_double.hpp, writhe_scratch.hpp, writhe_pair.hpp, writhe_fallback.hpp,
// writhe_kernel.hpp, writhe_gradient_kernel.hpp) once for the translation unit's own flags
// (pass 0, namespace detail) and, where dispatch is on (topocoords/kernel_target.hpp), again for
// AVX2 + FMA (pass 1, namespace detail::avx2_fma) and for AVX-512F (pass 2, namespace
// detail::avx512), each inside a target pragma. Not part of the public API; docs/math.md §7,
// "Kernel targets", has the scheme.
//
// Each per-pass header has a guard that lets it in once per pass: it is compiled when its guard
// macro's state equals that of TOPOCOORDS_KERNEL_TOGGLE and flips the guard (Highway's toggle),
// and detail/writhe_dispatch.hpp flips TOPOCOORDS_KERNEL_TOGGLE before each further pass.
//
// No include guard here: every per-pass header includes it first, and each pass sets
//   TOPOCOORDS_SIMD_LEVEL       0 generic (width 1), 1 SSE2, 2 AVX, 3 AVX-512F
//   TOPOCOORDS_SIMD_FMA         vector fused multiply-add
//   TOPOCOORDS_SIMD_SSE41       blendv selects
//   TOPOCOORDS_SIMD_AVX2        256-bit integer shuffles
//   TOPOCOORDS_SIMD_SCALAR_FMA  std::fma is one instruction
//   TOPOCOORDS_KERNEL_NAMESPACE_BEGIN / _END  the pass's namespace
// from TOPOCOORDS_KERNEL_PASS (0 when not defined).
#ifndef TOPOCOORDS_KERNEL_PASS
#define TOPOCOORDS_KERNEL_PASS 0
#endif

#undef TOPOCOORDS_SIMD_LEVEL
#undef TOPOCOORDS_SIMD_FMA
#undef TOPOCOORDS_SIMD_SSE41
#undef TOPOCOORDS_SIMD_AVX2
#undef TOPOCOORDS_SIMD_SCALAR_FMA
#undef TOPOCOORDS_KERNEL_NAMESPACE_BEGIN
#undef TOPOCOORDS_KERNEL_NAMESPACE_END

#if TOPOCOORDS_KERNEL_PASS == 1 || TOPOCOORDS_KERNEL_PASS == 2
// The dispatched passes: AVX2 + FMA (1) or AVX-512F with them (2), in a namespace of their own.
#define TOPOCOORDS_SIMD_LEVEL (TOPOCOORDS_KERNEL_PASS + 1)
#define TOPOCOORDS_SIMD_FMA 1
#define TOPOCOORDS_SIMD_SSE41 1
#define TOPOCOORDS_SIMD_AVX2 1
#define TOPOCOORDS_SIMD_SCALAR_FMA 1
#if TOPOCOORDS_KERNEL_PASS == 1
#define TOPOCOORDS_KERNEL_NAMESPACE_BEGIN namespace topocoords::detail::avx2_fma {
#else
#define TOPOCOORDS_KERNEL_NAMESPACE_BEGIN namespace topocoords::detail::avx512 {
#endif
#define TOPOCOORDS_KERNEL_NAMESPACE_END }
#else
#if defined(TOPOCOORDS_SIMD_GENERIC)
#define TOPOCOORDS_SIMD_LEVEL 0
#elif defined(__AVX512F__)
#define TOPOCOORDS_SIMD_LEVEL 3
#elif defined(__AVX__)
#define TOPOCOORDS_SIMD_LEVEL 2
#elif defined(__SSE2__) || defined(_M_X64) || (defined(_M_IX86_FP) && _M_IX86_FP >= 2)
#define TOPOCOORDS_SIMD_LEVEL 1
#else
#define TOPOCOORDS_SIMD_LEVEL 0
#endif
#if defined(__FMA__)
#define TOPOCOORDS_SIMD_FMA 1
#else
#define TOPOCOORDS_SIMD_FMA 0
#endif
#if defined(__SSE4_1__)
#define TOPOCOORDS_SIMD_SSE41 1
#else
#define TOPOCOORDS_SIMD_SSE41 0
#endif
#if defined(__AVX2__)
#define TOPOCOORDS_SIMD_AVX2 1
#else
#define TOPOCOORDS_SIMD_AVX2 0
#endif
// std::fma where the target has it in hardware (one instruction; there compilers may also
// contract a * b + c, so only a true fma is safe for TwoProduct).
#if defined(__FMA__) || defined(__ARM_FEATURE_FMA) || defined(FP_FAST_FMA)
#define TOPOCOORDS_SIMD_SCALAR_FMA 1
#else
#define TOPOCOORDS_SIMD_SCALAR_FMA 0
#endif
#define TOPOCOORDS_KERNEL_NAMESPACE_BEGIN namespace topocoords::detail {
#define TOPOCOORDS_KERNEL_NAMESPACE_END }
#endif
