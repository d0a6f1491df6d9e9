// tests/support/kernel_lanes.inl — the lane checks of the kernels' building blocks at the full
// vector width of one kernel target: atan2_lanes against long double's atan2 and against its
// scalar lane, signed zeros, and the exactness of the pair product. test_writhe.cpp includes it
// once per target (no include guard): with TOPOCOORDS_TEST_LANES_KERNEL the pass's namespace
// (topocoords::detail, or topocoords::detail::avx2_fma inside an AVX2 + FMA target region) and
// TOPOCOORDS_TEST_LANES_NS the namespace of the result. LaneSweep is test_writhe.cpp's.
namespace TOPOCOORDS_TEST_LANES_NS {

inline LaneSweep lane_sweep(std::uint64_t seed) {
  namespace kd = TOPOCOORDS_TEST_LANES_KERNEL;
  using O = kd::KernelOps<double>;
  using O1 = kd::simd::Ops1<double>;
  constexpr int W = O::width;
  constexpr double eps = std::numeric_limits<double>::epsilon();
  constexpr double pi = 3.14159265358979323846;
  LaneSweep out;
  out.width = W;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ud(-1, 1), ue(-30, 30);
  for (int k = 0; k < 20000; ++k) {
    alignas(64) double y[W], x[W], r[W];
    for (int l = 0; l < W; ++l) {
      y[l] = ud(rng) * std::pow(2.0, ue(rng));
      x[l] = ud(rng) * std::pow(2.0, ue(rng));
      if (k % 7 == 0) {
        x[l] = (l % 2 ? 1 : -1) * std::abs(y[l]);  // |y| == |x|
      }
    }
    O::store(r, kd::atan2_lanes<O, double>(O::load(y), O::load(x)));
    for (int l = 0; l < W; ++l) {
      const long double ref =
          std::atan2(static_cast<long double>(y[l]), static_cast<long double>(x[l]));
      const double one = kd::atan2_lanes<O1, double>(O1::set1(y[l]), O1::set1(x[l])).v;
      const double err = static_cast<double>(std::abs(static_cast<long double>(r[l]) - ref));
      out.atan2_ulp_pi = std::max(out.atan2_ulp_pi, err / (eps * pi));
      if (std::abs(ref) < 0.5) {
        out.atan2_rel = std::max(out.atan2_rel, err / (eps * static_cast<double>(std::abs(ref))));
      }
      out.lane_vs_scalar = std::max(out.lane_vs_scalar, std::abs(one - r[l]) / (eps * pi));
    }
  }
  alignas(64) double zy[W] = {}, zx[W] = {}, zr[W];
  for (int l = 0; l < W; ++l) {
    zy[l] = l % 2 ? -0.0 : 0.0;
    zx[l] = l % 3 ? -0.0 : 0.0;
  }
  O::store(zr, kd::atan2_lanes<O, double>(O::load(zy), O::load(zx)));
  for (int l = 0; l < W; ++l) {
    out.zeros_ok = out.zeros_ok && zr[l] == 0.0;
  }
  for (int k = 0; k < 2000; ++k) {
    const double a = ud(rng) * std::pow(2.0, ue(rng)), b = ud(rng) * std::pow(2.0, ue(rng));
    const auto ps = kd::dd::two_prod<O, double>(O::set1(a), O::set1(b));
    alignas(64) double hi[W], lo[W];
    O::store(hi, ps.hi);
    O::store(lo, ps.lo);
    const long double exact = static_cast<long double>(a) * static_cast<long double>(b);
    for (int l = 0; l < W; ++l) {
      out.two_prod_exact = out.two_prod_exact &&
                           static_cast<long double>(hi[l]) + static_cast<long double>(lo[l]) == exact;
    }
  }
  return out;
}

}  // namespace TOPOCOORDS_TEST_LANES_NS
