// The Catch2 main shared by every test executable. It installs the throwing precondition
// handler so that tests can REQUIRE_THROWS_AS(..., topocoords::EnsureFailure), and runs the
// writhe kernels with the target TOPOCOORDS_TEST_KERNEL_TARGET names ("build", "avx2_fma" or
// "avx512"; unset: the automatic choice), so that tests/CMakeLists.txt can run the kernel tests
// once per target (topocoords/kernel_target.hpp).
//
// Exit status: 0 when every selected case passed; 1 on any failure, an unknown target name, or
// a run that selects no case under --warn NoTests (Catch2's own status is the number of failed
// assertions, so a run with two failures would otherwise exit with the skip code);
// kSkippedTarget when the named target is not available in this build or on this CPU (CTest's
// SKIP_RETURN_CODE of the per-target registrations, tests/CMakeLists.txt).
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "topocoords/ensure.hpp"
#include "topocoords/kernel_target.hpp"

namespace {
constexpr int kSkippedTarget = 77;
}  // namespace

int main(int argc, char* argv[]) {
  topocoords::set_ensure_handler(&topocoords::throwing_ensure_handler);
  const char* t = std::getenv("TOPOCOORDS_TEST_KERNEL_TARGET");
  if (t != nullptr && *t != 0) {
    using topocoords::KernelTarget;
    const bool known = std::strcmp(t, "build") == 0 || std::strcmp(t, "avx2_fma") == 0 ||
                       std::strcmp(t, "avx512") == 0;
    const KernelTarget target = std::strcmp(t, "avx2_fma") == 0 ? KernelTarget::Avx2Fma
                                : std::strcmp(t, "avx512") == 0 ? KernelTarget::Avx512
                                                                : KernelTarget::Build;
    if (!known) {
      std::fprintf(stderr, "TOPOCOORDS_TEST_KERNEL_TARGET=%s: not a kernel target's name\n", t);
      return 1;
    }
    if (!topocoords::set_writhe_kernel_target(target)) {
      std::fprintf(stderr, "TOPOCOORDS_TEST_KERNEL_TARGET=%s: not a target of this build here\n", t);
      return kSkippedTarget;
    }
  }
  return Catch::Session().run(argc, argv) == 0 ? 0 : 1;
}
