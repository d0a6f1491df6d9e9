// bench/build_label.hpp — the label every kernel benchmark row carries: the preset
// (-DTOPOCOORDS_BENCH_PRESET=name, CMakePresets.json), the compiler and the instruction set.
#pragma once

#include <string>

#if __has_include("topocoords/kernel_target.hpp")
#include "topocoords/kernel_target.hpp"
#define TOPOCOORDS_BENCH_LABEL_TARGET 1
#endif

#define TOPOCOORDS_BENCH_STR2(x) #x
#define TOPOCOORDS_BENCH_STR(x) TOPOCOORDS_BENCH_STR2(x)

namespace topocoords_bench {

inline std::string build_label() {
  std::string s;
#if defined(TOPOCOORDS_BENCH_PRESET)
  s += TOPOCOORDS_BENCH_STR(TOPOCOORDS_BENCH_PRESET);
#else
  s += "no-preset";
#endif
#if defined(__clang__)
  s += " clang-" + std::to_string(__clang_major__);
#elif defined(__GNUC__)
  s += " gcc-" + std::to_string(__GNUC__);
#endif
#if defined(__AVX512F__)
  s += " avx512";
#elif defined(__AVX2__)
  s += " avx2";
#elif defined(__AVX__)
  s += " avx";
#elif defined(__SSE2__)
  s += " sse2";
#else
  s += " generic";
#endif
#if defined(__FMA__)
  s += "+fma";
#endif
#if defined(TOPOCOORDS_BENCH_LABEL_TARGET)
  // The kernel target the row ran with (topocoords/kernel_target.hpp).
  switch (topocoords::writhe_kernel_target()) {
    case topocoords::KernelTarget::Avx2Fma:
      s += " kernel:avx2+fma";
      break;
    case topocoords::KernelTarget::Avx512:
      s += " kernel:avx512";
      break;
    default:
      s += " kernel:build";
  }
#endif
  return s;
}

}  // namespace topocoords_bench
