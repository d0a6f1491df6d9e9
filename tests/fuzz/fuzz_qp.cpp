// Fuzz target for solve_qp, the built-in dual active-set solver (issue: bad input). Problems of
// 1..6 variables with 0..3 equality rows, 0..6 two-sided rows and optional bounds; H = M M' +
// lambda I with lambda possibly 0 or negative (so H may be singular or indefinite), entries
// possibly NaN / inf when the input asks for it, bounds possibly crossed (l > u).
//   - solve never throws and always sets a status; iterations never exceed the cap;
//   - NaN / inf data or wrong sizes never give Solved;
//   - a Solved answer satisfies the KKT conditions (qp_kkt_residuals) to a tolerance relative
//     to the data.
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>

#include "fuzz_input.hpp"
#include "topocoords/qp.hpp"
#include "topocoords/qp/dual_active_set.hpp"

namespace {

double value(topocoords_fuzz::Input& in, bool wild) {
  if (wild && in.byte() % 24 == 0) {
    const std::uint8_t k = in.byte() % 3;
    return k == 0 ? std::nan("") : (k == 1 ? std::numeric_limits<double>::infinity() : 1e300);
  }
  switch (in.byte() % 6) {
    case 0: return 0.0;
    case 1: return static_cast<double>(in.integer(-2, 2));
    default: return in.bounded(10.0);
  }
}

double bound(topocoords_fuzz::Input& in, double sign) {
  const std::uint8_t k = in.byte() % 5;
  if (k == 0) return sign * std::numeric_limits<double>::infinity();
  return in.bounded(10.0);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  topocoords_fuzz::Input in(data, size);
  const int n = in.integer(1, 6);
  const int me = in.integer(0, 3);
  const int mi = in.integer(0, 6);
  const bool wild = in.byte() % 8 == 0;
  const bool with_bounds = in.byte() % 2 == 0;
  const bool mismatch = in.byte() % 32 == 0;

  topocoords::QpProblem<double> p;
  Eigen::MatrixXd M(n, n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) M(i, j) = value(in, false);
  const double lambda = static_cast<double>(in.integer(-2, 6)) / 2.0;
  p.H = M * M.transpose() + lambda * Eigen::MatrixXd::Identity(n, n);
  if (wild) p.H(in.integer(0, n - 1), in.integer(0, n - 1)) = value(in, true);
  p.g.resize(n);
  for (int i = 0; i < n; ++i) p.g(i) = value(in, wild);
  p.A.resize(me, n);
  p.b.resize(me);
  for (int r = 0; r < me; ++r) {
    for (int j = 0; j < n; ++j) p.A(r, j) = value(in, wild);
    p.b(r) = value(in, wild);
  }
  p.C.resize(mi, n);
  p.l.resize(mi);
  p.u.resize(mi);
  for (int r = 0; r < mi; ++r) {
    for (int j = 0; j < n; ++j) p.C(r, j) = value(in, wild);
    p.l(r) = bound(in, -1.0);
    p.u(r) = bound(in, +1.0);
    if (in.byte() % 4 == 0) p.u(r) = p.l(r);  // an equality written as l = u
  }
  if (with_bounds) {
    p.lb.resize(n);
    p.ub.resize(n);
    for (int i = 0; i < n; ++i) {
      p.lb(i) = bound(in, -1.0);
      p.ub(i) = bound(in, +1.0);
    }
  }
  if (mismatch) p.b.resize(me + 1);

  topocoords::QpSettings<double> settings;
  settings.max_iterations = in.byte() % 4 == 0 ? in.integer(0, 5) : -1;
  const topocoords::QpResult<double> r = topocoords::solve_qp(p, settings);

  const int cap = settings.max_iterations >= 0 ? settings.max_iterations
                                               : std::max(50, 5 * (n + me + mi + (with_bounds ? 2 * n : 0)));
  if (r.iterations < 0 || r.iterations > cap) topocoords_fuzz::fail();
  // Rows with l = -inf and u = +inf constrain nothing and are not read (docs/qp.md).
  bool c_finite = true;
  if (!mismatch) {
    for (int row = 0; row < mi; ++row) {
      const bool free_row = p.l(row) == -std::numeric_limits<double>::infinity() &&
                            p.u(row) == std::numeric_limits<double>::infinity();
      if (!free_row && !p.C.row(row).allFinite()) c_finite = false;
    }
  }
  const bool data_finite = p.H.allFinite() && p.g.allFinite() && p.A.allFinite() &&
                           p.b.allFinite() && c_finite;
  if (r.status == topocoords::QpStatus::Solved) {
    if (mismatch || !data_finite) topocoords_fuzz::fail();
    if (r.x.size() != n || !r.x.allFinite()) topocoords_fuzz::fail();
    const auto k = topocoords::qp_kkt_residuals(p, r);
    double data_scale = 1.0;
    data_scale = std::max(data_scale, p.H.cwiseAbs().maxCoeff());
    if (me > 0) data_scale = std::max(data_scale, p.A.cwiseAbs().maxCoeff());
    if (mi > 0) data_scale = std::max(data_scale, p.C.cwiseAbs().maxCoeff());
    const double xs = std::max(1.0, r.x.cwiseAbs().maxCoeff());
    const double tol = 1e-6 * data_scale * xs;
    if (!(k.stationarity <= 1e-6 * k.scale) || !(k.primal <= tol) || !(k.dual <= 1e-9 * k.scale) ||
        !(k.complementarity <= 1e-6 * k.scale * xs * data_scale))
      topocoords_fuzz::fail();
  }
  return 0;
}
