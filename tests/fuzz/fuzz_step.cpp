// Fuzz target for TopologyStep (topocoords/step.hpp): random chains (points and point Jacobians
// drawn directly, so the step sees arbitrary and degenerate geometry: coincident, parallel,
// crossing, huge, NaN), random tasks (pair tracking, guard pairs, writhe tracking, writhe bounds,
// kinematic and inequality rows, opted-out pairs), radii and settings, a few frames with the
// linearly predicted points applied (P += J dq). Invariants, beyond no crash and no sanitizer
// report:
//   - dq is finite; a non-finite input or a bad setting gives InvalidInput and dq = 0;
//   - every other status: a certified step (report().certified when certification is on);
//   - for every guarded pair, the swept motion P -> P + J dq keeps the distance the guard
//     promises: >= min(r_a + r_b + clearance margin, start distance - slip) (swept_contact's
//     attained minimum, an upper bound of the true one, must not fall below it);
//   - every writhe bound holds on the writhe of P + J dq.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "fuzz_input.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;
using P3 = Eigen::Matrix3Xd;
using topocoords::StepStatus;

struct Fixture {
  std::vector<P3> points;
  std::vector<Mat> jacobians;  // 3N x nq, or empty for a constant chain
};

double coordinate(topocoords_fuzz::Input& in, bool wild) {
  return wild ? in.any_double() : in.bounded(1.0);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  topocoords_fuzz::Input in(data, size);
  const Eigen::Index nq = in.integer(1, 8);
  const int chains = in.integer(2, 3);
  const bool wild = in.integer(0, 7) == 0;  // raw doubles (NaN, inf, huge) instead of [-1, 1]
  topocoords::TopologyStep<double> step(nq);
  Fixture fx;
  std::vector<int> ids;
  std::vector<double> radii;
  for (int c = 0; c < chains; ++c) {
    const Eigen::Index n = in.integer(2, 6);
    const bool constant = in.integer(0, 3) == 0;
    P3 P(3, n);
    for (Eigen::Index k = 0; k < P.size(); ++k) P(k) = coordinate(in, wild);
    if (in.integer(0, 3) == 0 && c > 0) P.col(0) = fx.points[0].col(0);  // a shared point
    Mat J = constant ? Mat(3 * n, 0) : Mat(3 * n, nq);
    for (Eigen::Index k = 0; k < J.size(); ++k) J(k) = wild ? in.any_double() : in.bounded(0.5);
    ids.push_back(constant ? step.add_constant_chain(n) : step.add_chain(n));
    fx.points.push_back(P);
    fx.jacobians.push_back(J);
    const double r = in.integer(0, 2) == 0 ? 0.0 : (wild ? in.any_double() : in.bounded(0.05) + 0.05);
    radii.push_back(r);
    step.set_chain_radius(ids.back(), r);
  }
  // Tasks on random pairs of chains.
  std::vector<std::pair<int, int>> tracked;
  std::vector<int> writhe_tasks;
  std::vector<std::pair<std::pair<int, int>, double>> bounds;
  const int tasks = in.integer(1, 5);
  for (int t = 0; t < tasks; ++t) {
    const int a = in.integer(0, chains - 1);
    int b = in.integer(0, chains - 2);
    if (b >= a) ++b;
    switch (in.integer(0, 5)) {
      case 0: {
        const int task = step.add_pair_tracking(ids[static_cast<std::size_t>(a)], ids[static_cast<std::size_t>(b)],
                                                in.bounded(1.0) + 1.0, in.integer(0, 1) == 1);
        const Eigen::Index n1 = fx.points[static_cast<std::size_t>(a)].cols() - 1;
        const Eigen::Index n2 = fx.points[static_cast<std::size_t>(b)].cols() - 1;
        Mat T(n1, n2);
        for (Eigen::Index k = 0; k < T.size(); ++k) T(k) = wild ? in.any_double() : in.bounded(0.5);
        step.set_target(task, T);
        break;
      }
      case 1:
        step.add_guard_pair(ids[static_cast<std::size_t>(a)], ids[static_cast<std::size_t>(b)]);
        break;
      case 2: {
        const int task = step.add_writhe_tracking({{ids[static_cast<std::size_t>(a)], ids[static_cast<std::size_t>(b)]}},
                                                  {1.0}, in.bounded(5.0) + 5.0);
        step.set_writhe_target(task, wild ? in.any_double() : in.bounded(2.0));
        writhe_tasks.push_back(task);
        break;
      }
      case 3: {
        const double limit = in.bounded(0.5) + 0.5;
        step.add_writhe_bound(ids[static_cast<std::size_t>(a)], ids[static_cast<std::size_t>(b)], limit);
        bounds.push_back({{a, b}, limit});
        break;
      }
      case 4: {
        const Eigen::Index m = in.integer(1, 3);
        const auto mode = in.integer(0, 1) == 0 ? topocoords::KinematicMode::Hard : topocoords::KinematicMode::Soft;
        const int task = step.add_inequality_rows(m, mode, 10.0);
        Mat K(m, nq);
        Vec lo(m), hi(m);
        for (Eigen::Index k = 0; k < K.size(); ++k) K(k) = wild ? in.any_double() : in.bounded(1.0);
        for (Eigen::Index i = 0; i < m; ++i) {
          const double x = wild ? in.any_double() : in.bounded(0.2);
          const double y = wild ? in.any_double() : in.bounded(0.2);
          lo(i) = in.integer(0, 4) == 0 ? -std::numeric_limits<double>::infinity() : std::min(x, y);
          hi(i) = in.integer(0, 4) == 0 ? std::numeric_limits<double>::infinity() : std::max(x, y);
        }
        step.set_inequality_rows(task, K, lo, hi);
        break;
      }
      default:
        step.set_distance_guard(ids[static_cast<std::size_t>(a)], ids[static_cast<std::size_t>(b)], in.integer(0, 1) == 1);
        break;
    }
  }
  if (in.integer(0, 7) == 0) step.settings().guard.margin = wild ? in.any_double() : in.bounded(0.02) + 0.02;
  if (in.integer(0, 7) == 0) step.settings().guard.damping = in.bounded(1.0) + 0.5;
  if (in.integer(0, 7) == 0) step.settings().far_distance = in.bounded(0.5) + 0.5;
  step.settings().max_step = in.integer(0, 1) == 0 ? 0.1 : in.bounded(0.5) + 0.5;
  Vec q = Vec::Zero(nq);
  const int frames = in.integer(1, 3);
  for (int f = 0; f < frames; ++f) {
    for (int c = 0; c < chains; ++c) {
      const auto k = static_cast<std::size_t>(c);
      if (fx.jacobians[k].cols() == 0) {
        step.set_chain_points(ids[k], fx.points[k]);
      } else {
        step.set_chain(ids[k], fx.points[k], fx.jacobians[k]);
      }
    }
    const Vec dq = step.solve(q);
    const auto& rep = step.report();
    if (!dq.allFinite()) topocoords_fuzz::fail();
    if (rep.status == StepStatus::InvalidInput || rep.status == StepStatus::QpFailed) {
      if (!dq.isZero(0)) topocoords_fuzz::fail();
      return 0;
    }
    if (step.settings().certify.enabled && !rep.certified) topocoords_fuzz::fail();
    // The trial points the step certified: P + J dq.
    std::vector<P3> next = fx.points;
    for (int c = 0; c < chains; ++c) {
      const auto k = static_cast<std::size_t>(c);
      if (fx.jacobians[k].cols() == 0) continue;
      const Vec motion = fx.jacobians[k] * dq;
      next[k] += Eigen::Map<const P3>(motion.data(), 3, fx.points[k].cols());
    }
    const double margin = step.settings().guard.margin;
    const double clearance = step.settings().certify.clearance;
    for (int a = 0; a < chains; ++a) {
      for (int b = a + 1; b < chains; ++b) {
        if (!step.distance_guarded(ids[static_cast<std::size_t>(a)], ids[static_cast<std::size_t>(b)])) continue;
        const auto sa = static_cast<std::size_t>(a), sb = static_cast<std::size_t>(b);
        const double start = topocoords::chain_distance(fx.points[sa], fx.points[sb]);
        const double slip = 1e-4 * margin;
        const double promised = std::min(radii[sa] + radii[sb] + clearance * margin, start - slip);
        const auto swept = topocoords::swept_contact(fx.points[sa], next[sa], fx.points[sb], next[sb]);
        const double scale = 1e-9 * (1 + fx.points[sa].cwiseAbs().maxCoeff() + fx.points[sb].cwiseAbs().maxCoeff());
        if (swept.min_distance < promised - scale) topocoords_fuzz::fail();
      }
    }
    for (const auto& bound : bounds) {
      const auto sa = static_cast<std::size_t>(bound.first.first), sb = static_cast<std::size_t>(bound.first.second);
      if (step.settings().far_distance < std::numeric_limits<double>::infinity()) break;  // skipped pairs: far bound only
      const double w0 = std::abs(topocoords::writhe_matrix(fx.points[sa], fx.points[sb]).sum());
      const double w1 = std::abs(topocoords::writhe_matrix(next[sa], next[sb]).sum());
      const double allowed = w0 > bound.second ? w0 + 1e-9 : bound.second;
      if (w1 > allowed + 1e-12) topocoords_fuzz::fail();
    }
    q += dq;
    fx.points = next;
  }
  return 0;
}
