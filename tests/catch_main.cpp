// The Catch2 main shared by every test executable. It installs the throwing precondition
// handler so that tests can REQUIRE_THROWS_AS(..., topocoords::EnsureFailure), and runs the
// writhe kernels with the target TOPOCOORDS_TEST_KERNEL_TARGET names ("build", "avx2_fma" or
// "avx512"; unset: the automatic choice), so that tests/CMakeLists.txt can run the kernel tests
// once per target (topocoords/kernel_target.hpp).
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "topocoords/ensure.hpp"
#include "topocoords/kernel_target.hpp"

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
    if (!known || !topocoords::set_writhe_kernel_target(target)) {
      std::fprintf(stderr, "TOPOCOORDS_TEST_KERNEL_TARGET=%s: not a target of this build here\n", t);
      return 2;
    }
  }
  return Catch::Session().run(argc, argv);
}
