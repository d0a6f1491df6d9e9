// bundle — a chain tangles with a moving bundle (section 3.3, eq. (11) of Ho & Komura 2009)
// while it keeps away from two other chains (tangle avoidance) and nothing passes through
// anything.
//
// Chains (metres): the bundle, three vertical strands of 12 segments (0.6 m tall) 0.03 m from
// the bundle's axis, swaying on their own (each frame their points are given: a bend that grows
// with height and turns slowly, a deformable partner); two more vertical strands 0.39 m from the
// bundle's axis on the far side (avoid_0, avoid_1), also constant chains; and the controlled
// chain C, 12 gimbal segments of 0.045 m (36 coordinates) from a fixed root 0.11 m beside the
// bundle, straight and tangent to it at q = 0.
//
// Moving partners: each frame the step is given the partners' points of the NEXT frame (where
// they will be when dq is applied), so T + J_T dq linearises the pair as it will be. (With this
// slow sway, about 5e-4 m per frame at the top, this frame's points give the same outcome:
// 0 penetrations, min distance 0.0061 m instead of 0.0062 m.)
//
// Control (TopologyStep, trust region 0.01, penetration bound s = 0.1):
//   - add_bundle_tracking(C, bundle): the mean writhe of C with the three strands tracks a
//     target raised by 0.01 per frame from its start value to 1 (with the sign C starts with);
//     the spread rows (w_m - mean) -> 0 (eq. (11));
//   - add_writhe_bound(C, avoid_k, 0.5): tangle avoidance;
//   - guard pairs C / every other chain: the penetration bound (eq. (9)).
//
// Output: a table every 40 frames and the RESULT line (last): the mean and the spread (standard
// deviation) of the three writhes at the last frame, the largest |writhe| with the avoided
// chains over all frames, and the penetrations over every consecutive frame pair and every pair
// of the six chains (examples/common/motion.hpp).
//   bundle [--frames PATH] [--svg PATH] [--quiet]
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>
#include <vector>

#include "common/motion.hpp"
#include "common/sidecar.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kStrandSegments = 12;
constexpr double kStrandHeight = 0.6;

/// A vertical strand from (x, y, 0) up to height kStrandHeight, bent at frame f by
/// amplitude * (z / H)^2 in a direction that turns with time (the bundle sways).
Eigen::Matrix3Xd strand(double x, double y, int f, double amplitude) {
  Eigen::Matrix3Xd P(3, kStrandSegments + 1);
  const double t = 0.015 * f;
  const double dx = amplitude * std::sin(t), dy = amplitude * std::sin(0.7 * t + 1.0);
  for (int k = 0; k <= kStrandSegments; ++k) {
    const double z = kStrandHeight * k / kStrandSegments;
    const double s = (z / kStrandHeight) * (z / kStrandHeight);
    P.col(k) = Eigen::Vector3d(x + s * dx, y + s * dy, z);
  }
  return P;
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}
double stddev(const std::vector<double>& v) {
  const double m = mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size()));
}

}  // namespace

int main(int argc, char** argv) {
  const auto opt =
      topocoords_examples::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (!opt.ok) return 2;
  if (opt.help) return 0;

  // The controlled chain: a fixed base beside the bundle, turned to run along +y.
  topocoords::KinematicTree<double> tree;
  const int base = tree.add_fixed(topocoords::kRootLink, Eigen::Vector3d(-0.1, 0.05, 0.3), "base");
  Eigen::Matrix3d rz;
  rz << 0, 1, 0, -1, 0, 0, 0, 0, 1;  // the chain runs along -y
  tree.set_offset_rotation(base, rz);
  const int segments = 12;
  const int tip = topocoords::add_serial_body<double>(tree, base, Eigen::Vector3d::Zero(), segments,
                                                      topocoords::JointType::Gimbal, 0.045, "c");
  const auto chain = topocoords::point_path(tree, tree.find_link("c0"), tip);
  const Eigen::Index nq = tree.num_coordinates();

  // Bundle strands around the axis (0, 0), the avoided strands on the far side.
  const double r_bundle = 0.03, sway = 0.03;
  std::vector<Eigen::Vector2d> roots;
  for (int m = 0; m < 3; ++m) {
    const double a = 2 * kPi * m / 3;
    roots.emplace_back(r_bundle * std::cos(a), r_bundle * std::sin(a));
  }
  const std::vector<Eigen::Vector2d> avoid_roots = {{0.30, 0.25}, {0.30, -0.25}};
  auto partners = [&](int f) {
    std::vector<Eigen::Matrix3Xd> out;
    for (const auto& r : roots) out.push_back(strand(r.x(), r.y(), f, sway));
    for (const auto& r : avoid_roots) out.push_back(strand(r.x(), r.y(), 0, 0));
    return out;
  };

  topocoords::TopologyStep<double> step(nq);
  step.settings().max_step = 0.01;
  step.settings().penetration_bound = 0.1;
  const int c = step.add_chain(chain.size());
  std::vector<int> bundle_ids, avoid_ids, avoid_tasks;
  for (int m = 0; m < 3; ++m) bundle_ids.push_back(step.add_constant_chain(kStrandSegments + 1));
  for (int k = 0; k < 2; ++k) avoid_ids.push_back(step.add_constant_chain(kStrandSegments + 1));
  // Guards first: the bundle and bound tasks then reuse the guard pairs' writhe matrices (the
  // other order would compute each pair's matrix twice).
  for (int b : bundle_ids) step.add_guard_pair(c, b);
  for (int a : avoid_ids) step.add_guard_pair(c, a);
  const int mean_task = step.add_bundle_tracking(c, bundle_ids, 1.0, 1.0);
  for (int a : avoid_ids) avoid_tasks.push_back(step.add_writhe_bound(c, a, 0.5));

  Eigen::VectorXd q = Eigen::VectorXd::Zero(nq);
  topocoords::KinematicState<double> ks;
  Eigen::Matrix3Xd P;
  Eigen::MatrixXd J;
  topocoords_examples::Motion motion;
  const int frames = 420;
  double target = 0, sign = 1, max_avoided = 0;
  int failed = 0;
  std::vector<double> w(3);
  if (!opt.quiet) {
    std::printf("%6s %7s %8s %8s %8s %8s %8s %9s %9s %8s\n", "frame", "target", "mean", "w_b0",
                "w_b1", "w_b2", "spread", "w_avoid0", "w_avoid1", "status");
  }
  for (int f = 0; f <= frames; ++f) {
    topocoords::forward_kinematics_into(tree, q, ks);
    topocoords::chain_points_into(ks, chain, P);
    topocoords::chain_jacobian_into(tree, ks, chain, J);
    const auto others = partners(f);
    topocoords_examples::Motion::Frame fr{P};
    fr.insert(fr.end(), others.begin(), others.end());
    motion.add_frame(fr);
    for (int m = 0; m < 3; ++m)
      w[static_cast<std::size_t>(m)] = topocoords::writhe(P, others[static_cast<std::size_t>(m)]);
    const double wa0 = topocoords::writhe(P, others[3]), wa1 = topocoords::writhe(P, others[4]);
    max_avoided = std::max({max_avoided, std::abs(wa0), std::abs(wa1)});
    if (f == 0) {
      sign = mean(w) < 0 ? -1 : 1;
      target = mean(w);
    }
    if (f == frames) break;  // the last frame is measured, not stepped
    // The partners move on their own: the step sees them where they will be when dq has been
    // applied (frame f + 1), so its linearisation T + J_T dq is about the next frame's pair.
    const auto next = partners(f + 1);
    step.set_chain(c, P, J);
    for (int m = 0; m < 3; ++m)
      step.set_chain_points(bundle_ids[static_cast<std::size_t>(m)],
                            next[static_cast<std::size_t>(m)]);
    for (int k = 0; k < 2; ++k)
      step.set_chain_points(avoid_ids[static_cast<std::size_t>(k)],
                            next[static_cast<std::size_t>(3 + k)]);
    target = sign * std::min(1.0, sign * target + 0.01);
    step.set_writhe_target(mean_task, target);
    const Eigen::VectorXd& dq = step.solve(q);
    const auto status = step.report().status;
    if (status == topocoords::StepStatus::InvalidInput ||
        status == topocoords::StepStatus::QpFailed)
      ++failed;
    if (!opt.quiet && f % 40 == 0) {
      std::printf("%6d %7.3f %8.4f %8.4f %8.4f %8.4f %8.4f %9.4f %9.4f %8s\n", f, target, mean(w),
                  w[0], w[1], w[2], stddev(w), wa0, wa1, topocoords::to_string(status));
    }
    q += dq;
  }
  const double mean_w = sign * mean(w), spread = stddev(w);

  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (std::size_t a = 0; a < 6; ++a)
    for (std::size_t b = a + 1; b < 6; ++b) pairs.emplace_back(a, b);
  const int penetrations = motion.count_penetrations(pairs);
  if (!opt.quiet) {
    for (const auto& pr : pairs)
      for (const auto& e : motion.penetration_events(pr.first, pr.second))
        std::printf("penetration: chains %zu/%zu frame %zu segments %ld/%ld GLI jump %+.3f\n",
                    pr.first, pr.second, e.frame, static_cast<long>(e.seg_a),
                    static_cast<long>(e.seg_b), e.jump);
  }
  double min_dist = 1e300;
  for (std::size_t b = 1; b < 6; ++b) min_dist = std::min(min_dist, motion.min_distance(0, b));
  if (!opt.quiet) {
    std::printf("\nlast frame: w = %.4f %.4f %.4f (mean %.4f, std %.4f), tangled with sign %+.0f\n",
                w[0], w[1], w[2], mean(w), spread, sign);
    std::printf("min distance C to the other chains %.4f m; failed steps %d; %d frames\n", min_dist,
                failed, frames);
  }
  if (!opt.frames_path.empty() && !motion.write_frames_csv(opt.frames_path)) {
    std::fprintf(stderr, "cannot write %s\n", opt.frames_path.c_str());
    return 1;
  }
  if (!opt.frames_path.empty() &&
      !topocoords_examples::write_frames_sidecar(
          opt.frames_path,
          topocoords_examples::sidecar_for(
              motion, "bundle", {"C", "bundle 0", "bundle 1", "bundle 2", "avoid 0", "avoid 1"},
              {{0, 1}, {0, 2}, {0, 3}, {0, 4}, {0, 5}}))) {
    std::fprintf(stderr, "cannot write %s.json\n", opt.frames_path.c_str());
    return 1;
  }
  if (!opt.svg_path.empty()) {
    topocoords_examples::SvgOptions so;
    so.title = "bundle: a chain tangles with a swaying bundle of three strands (eq. (11))";
    so.subtitle = "mean writhe -> 1, spread -> 0; |writhe| <= 0.5 with the two avoided strands";
    so.row_titles = {"topology control: add_bundle_tracking + add_writhe_bound"};
    so.chain_names = {"C", "bundle 0", "bundle 1", "bundle 2", "avoid 0", "avoid 1"};
    // Oblique view: turned 35 degrees about z, looking 25 degrees down.
    const double az = 35 * kPi / 180, el = 25 * kPi / 180;
    const Eigen::Vector3d right(std::cos(az), std::sin(az), 0);
    const Eigen::Vector3d up(-std::sin(az) * std::sin(el), std::cos(az) * std::sin(el),
                             std::cos(el));
    so.view.row(0) = right.transpose();
    so.view.row(1) = up.transpose();
    so.view.row(2) = right.cross(up).transpose();
    const auto doc = topocoords_examples::svg_motions({&motion}, so);
    if (!doc.write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
  }
  std::printf(
      "RESULT bundle mean_writhe=%.4f writhe_spread=%.4f max_avoided_writhe=%.4f penetrations=%d\n",
      mean_w, spread, max_avoided, penetrations);
  return 0;
}
