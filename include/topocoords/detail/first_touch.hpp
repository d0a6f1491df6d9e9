// topocoords/detail/first_touch.hpp — a hint for freshly allocated large results. Not part of
// the public API.
//
// A writhe matrix or gradient block allocated by the library (writhe_matrix, ...) is written
// once by the kernel; for large ones the first touch of every 4 KB page costs more than the
// kernel itself (a page fault per page; docs/performance.md measured 31,000 faults and ~10x the
// kernel's time for 4000 x 4000 doubles). On Linux, advising transparent huge pages for the
// region before it is touched replaces them by one fault per 2 MB. A hint only: no effect on
// values, ignored where unsupported or refused.
#pragma once

#include <cstddef>
#include <cstdint>

#if defined(__linux__) && defined(__has_include)
#if __has_include(<sys/mman.h>)
#include <sys/mman.h>
#endif
#endif

namespace topocoords {
namespace detail {

/// Results smaller than this are left alone (a fault per page costs little there).
inline constexpr std::size_t first_touch_min_bytes = std::size_t(4) << 20;

/// Asks for huge pages on the 2 MB-aligned interior of [data, data + bytes), which must not
/// have been touched yet (a fresh allocation).
inline void advise_fresh_allocation(void* data, std::size_t bytes) {
#if defined(MADV_HUGEPAGE)
  if (data == nullptr || bytes < first_touch_min_bytes) {
    return;
  }
  const std::size_t huge = std::size_t(2) << 20;
  const std::size_t misalignment = static_cast<std::size_t>(reinterpret_cast<std::uintptr_t>(data) % huge);
  const std::size_t head = misalignment == 0 ? 0 : huge - misalignment;
  if (bytes > head) {
    const std::size_t length = (bytes - head) & ~(huge - 1);
    if (length > 0) {
      static_cast<void>(madvise(static_cast<char*>(data) + head, length, MADV_HUGEPAGE));
    }
  }
#else
  static_cast<void>(data);
  static_cast<void>(bytes);
#endif
}

}  // namespace detail
}  // namespace topocoords
