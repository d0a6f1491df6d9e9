// bundle — a chain tangles with a moving bundle (section 3.3, eq. (11) of Ho & Komura 2009)
// while it keeps away from two other chains (tangle avoidance) and nothing touches anything.
//
// Chains (metres): the bundle, three vertical strands of 12 segments (0.6 m tall) 0.03 m from
// the bundle's axis, swaying on their own (each frame their points are given: a bend that grows
// with height and turns slowly, a deformable partner); two more vertical strands on the far side
// (avoid_0, avoid_1), also constant chains; and the controlled chain C, 12 gimbal segments of
// 0.045 m (36 coordinates) from a fixed root 0.11 m beside the bundle, straight at q = 0.
// Capsule radii: C kChainRadius, every strand kStrandRadius. Two placements of the avoided
// strands, each run from the same start:
//   wrap   at (0.30, +-0.25), 0.39 m from the bundle's axis: C wraps the bundle (mean writhe 1)
//          and its writhe with them stays below the bound;
//   bound  at (0.25, +-0.10), 0.27 m: wrapping further would tangle C with them; the bound
//          binds (|w| held at the limit) and C stops half way round the bundle.
//
// Moving partners: each frame the step is given the partners' points of the NEXT frame (where
// they will be when dq is applied), so T + J_T dq linearises the pair as it will be.
//
// Control (TopologyStep, trust region 0.01, penetration bound s = 0.1):
//   - add_bundle_tracking(C, bundle): the mean writhe of C with the three strands tracks a
//     target raised by 0.01 per frame from its start value to 1 (with the sign C starts with);
//     the spread rows (w_m - mean) -> 0 (eq. (11));
//   - add_writhe_bound(C, avoid_k, 0.5): tangle avoidance, held on the actual writhe (every step
//     is certified on the forward kinematics: solve(q, points_at));
//   - guard pairs C / every other chain: the penetration bound (eq. (9)) and the step's distance
//     guard (margin kGuardMargin = 0.02 m beyond the radii; see there).
//
// Measured from the recorded frames (examples/common/motion.hpp), never from the step's report:
// the mean and the spread (standard deviation) of the three writhes at the last frame; the
// largest actual |writhe| with the avoided strands over all frames and the number of frames in
// which it is within 0.01 of the bound (the bound binds); contacts = frame pairs whose swept
// motion (points moving linearly between frames) cannot be certified to keep two capsules apart
// (topocoords::swept_contact), over every pair of the six chains, both runs; min_distance = the
// certified smallest distance between C's axis and any other strand's over both motions,
// min_clearance the same between the capsules' surfaces.
//   bundle [--frames PATH] [--svg PATH] [--quiet]
// --frames PATH writes the wrap run to PATH and the bound run to PATH with _bound before the
// extension (out.csv -> out_bound.csv), each with its sidecar.
//
// Last line: RESULT bundle mean_writhe=.. writhe_spread=.. max_avoided_writhe=..
//            bound_mean_writhe=.. bound_max_avoided_writhe=.. bound_frames=.. contacts=..
//            min_distance=.. min_clearance=..
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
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

namespace ex = topocoords_examples;
constexpr double kPi = 3.14159265358979323846;
constexpr int kStrandSegments = 12;
constexpr double kStrandHeight = 0.6;
constexpr double kAvoidLimit = 0.5;
constexpr double kChainRadius = 0.005, kStrandRadius = 0.005;
/// The guard's margin beyond the radii. The bundle sways into C by up to about 0.01 m while C
/// lies beside it; inside the margin the guard keeps C from moving closer but pushes it out only
/// at contact, so the default 0.01 m would leave almost no gap.
constexpr double kGuardMargin = 0.02;
constexpr int kFrames = 420;
const std::vector<double> kRadii = {kChainRadius,  kStrandRadius, kStrandRadius,
                                    kStrandRadius, kStrandRadius, kStrandRadius};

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

/// What one run did (measured from its frames).
struct Run {
  ex::Motion motion;  // chain 0 = C, 1..3 = the bundle, 4, 5 = the avoided strands
  std::vector<double> w = std::vector<double>(3);  // C with the bundle strands, last frame
  double mean_w = 0, spread = 0, sign = 1, max_avoided = 0;
  int bound_frames = 0, not_solved = 0, failed = 0, contacts = 0, gli_jumps = 0;
  double min_distance = 0, min_clearance = 0;
};

/// C wraps the swaying bundle with the avoided strands rooted at avoid_roots (see the header);
/// table: print a row every 40 frames.
Run run_bundle(const std::vector<Eigen::Vector2d>& avoid_roots, bool table) {
  // The controlled chain: a fixed base beside the bundle, turned to run along -y.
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
  auto partners = [&](int f) {
    std::vector<Eigen::Matrix3Xd> out;
    for (const auto& r : roots) out.push_back(strand(r.x(), r.y(), f, sway));
    for (const auto& r : avoid_roots) out.push_back(strand(r.x(), r.y(), 0, 0));
    return out;
  };

  topocoords::TopologyStep<double> step(nq);
  step.settings().max_step = 0.01;
  step.settings().penetration_bound = 0.1;
  step.settings().guard.margin = kGuardMargin;
  const int c = step.add_chain(chain.size());
  std::vector<int> bundle_ids, avoid_ids;
  for (int m = 0; m < 3; ++m) bundle_ids.push_back(step.add_constant_chain(kStrandSegments + 1));
  for (int k = 0; k < 2; ++k) avoid_ids.push_back(step.add_constant_chain(kStrandSegments + 1));
  step.set_chain_radius(c, kChainRadius);
  for (int b : bundle_ids) step.set_chain_radius(b, kStrandRadius);
  for (int a : avoid_ids) step.set_chain_radius(a, kStrandRadius);
  // Guards first: the bundle and bound tasks then reuse the guard pairs' writhe matrices (the
  // other order would compute each pair's matrix twice).
  for (int b : bundle_ids) step.add_guard_pair(c, b);
  for (int a : avoid_ids) step.add_guard_pair(c, a);
  const int mean_task = step.add_bundle_tracking(c, bundle_ids, 1.0, 1.0);
  for (int a : avoid_ids) step.add_writhe_bound(c, a, kAvoidLimit);

  Eigen::VectorXd q = Eigen::VectorXd::Zero(nq);
  topocoords::KinematicState<double> ks;
  // The forward kinematics as the step's certification callback: chain C at q_trial (the
  // partners stay where they were set: at the next frame's points).
  auto points_at = [&](const Eigen::VectorXd& q_trial, std::vector<Eigen::Matrix3Xd>& points) {
    topocoords::forward_kinematics_into(tree, q_trial, ks);
    topocoords::chain_points_into(ks, chain, points[static_cast<std::size_t>(c)]);
  };
  Eigen::Matrix3Xd P;
  Eigen::MatrixXd J;
  Run run;
  double target = 0;
  std::vector<double>& w = run.w;
  if (table) {
    std::printf("%6s %7s %8s %8s %8s %8s %8s %9s %9s %8s\n", "frame", "target", "mean", "w_b0",
                "w_b1", "w_b2", "spread", "w_avoid0", "w_avoid1", "status");
  }
  for (int f = 0; f <= kFrames; ++f) {
    topocoords::forward_kinematics_into(tree, q, ks);
    topocoords::chain_points_into(ks, chain, P);
    topocoords::chain_jacobian_into(tree, ks, chain, J);
    const auto others = partners(f);
    ex::Motion::Frame fr{P};
    fr.insert(fr.end(), others.begin(), others.end());
    run.motion.add_frame(fr);
    for (int m = 0; m < 3; ++m)
      w[static_cast<std::size_t>(m)] = topocoords::writhe(P, others[static_cast<std::size_t>(m)]);
    const double wa0 = topocoords::writhe(P, others[3]), wa1 = topocoords::writhe(P, others[4]);
    const double wa = std::max(std::abs(wa0), std::abs(wa1));
    run.max_avoided = std::max(run.max_avoided, wa);
    if (wa >= kAvoidLimit - 0.01) ++run.bound_frames;
    if (f == 0) {
      run.sign = mean(w) < 0 ? -1 : 1;
      target = mean(w);
    }
    if (f == kFrames) break;  // the last frame is measured, not stepped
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
    target = run.sign * std::min(1.0, run.sign * target + 0.01);
    step.set_writhe_target(mean_task, target);
    const Eigen::VectorXd& dq = step.solve(q, points_at);
    const auto status = step.report().status;
    if (status == topocoords::StepStatus::InvalidInput ||
        status == topocoords::StepStatus::QpFailed)
      ++run.failed;
    if (status != topocoords::StepStatus::Solved) ++run.not_solved;
    if (table && f % 40 == 0) {
      std::printf("%6d %7.3f %8.4f %8.4f %8.4f %8.4f %8.4f %9.4f %9.4f %8s\n", f, target, mean(w),
                  w[0], w[1], w[2], stddev(w), wa0, wa1, topocoords::to_string(status));
    }
    q += dq;
  }
  run.mean_w = run.sign * mean(w);
  run.spread = stddev(w);

  std::vector<std::pair<std::size_t, std::size_t>> pairs, c_pairs;
  for (std::size_t a = 0; a < 6; ++a)
    for (std::size_t b = a + 1; b < 6; ++b) pairs.emplace_back(a, b);
  for (std::size_t b = 1; b < 6; ++b) c_pairs.emplace_back(0, b);
  run.contacts = run.motion.count_contacts(pairs, kRadii);
  run.gli_jumps = run.motion.count_penetrations(pairs);
  run.min_distance = run.motion.min_swept_clearance(c_pairs);
  run.min_clearance = run.motion.min_swept_clearance(c_pairs, kRadii);
  return run;
}

void print_summary(const char* name, const Run& r, const std::vector<Eigen::Vector2d>& avoid) {
  std::printf("%s: last frame w = %.4f %.4f %.4f (mean %.4f, std %.4f), tangled with sign %+.0f\n",
              name, r.w[0], r.w[1], r.w[2], r.sign * r.mean_w, r.spread, r.sign);
  std::printf("  avoided strands %.2f m from the bundle axis: largest |w| %.4f (bound %.2f), "
              "within 0.01 of the bound in %d of %d frames\n",
              avoid[0].norm(), r.max_avoided, kAvoidLimit, r.bound_frames, kFrames + 1);
  std::printf("  swept contacts %d (capsules: C r = %.3f m, strands r = %.3f m); GLI jumps > 0.5 "
              "%d; min distance C to the other strands (swept, certified) %.4f m, %.4f m between "
              "the surfaces; steps not Solved %d, failed %d\n",
              r.contacts, kChainRadius, kStrandRadius, r.gli_jumps, r.min_distance,
              r.min_clearance, r.not_solved, r.failed);
}

ex::SidecarInfo sidecar(const Run& r, const std::string& title) {
  ex::SidecarInfo side =
      ex::sidecar_for(r.motion, title, {"C", "bundle 0", "bundle 1", "bundle 2", "avoid 0", "avoid 1"},
                      {{0, 1}, {0, 2}, {0, 3}, {0, 4}, {0, 5}});
  side.radii = kRadii;
  return side;
}

}  // namespace

int main(int argc, char** argv) {
  const auto opt = ex::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (!opt.ok) return 2;
  if (opt.help) return 0;

  const std::vector<Eigen::Vector2d> wrap_roots = {{0.30, 0.25}, {0.30, -0.25}};
  const std::vector<Eigen::Vector2d> bound_roots = {{0.25, 0.10}, {0.25, -0.10}};
  if (!opt.quiet) std::printf("wrap: the avoided strands at (0.30, +-0.25)\n");
  const Run wrap = run_bundle(wrap_roots, !opt.quiet);
  if (!opt.quiet) std::printf("\nbound: the avoided strands moved in to (0.25, +-0.10)\n");
  const Run bound = run_bundle(bound_roots, !opt.quiet);
  const int contacts = wrap.contacts + bound.contacts;
  const double min_distance = std::min(wrap.min_distance, bound.min_distance);
  const double min_clearance = std::min(wrap.min_clearance, bound.min_clearance);
  if (!opt.quiet) {
    std::printf("\n");
    print_summary("wrap", wrap, wrap_roots);
    print_summary("bound", bound, bound_roots);
  }
  if (!opt.frames_path.empty()) {
    const std::string bp = ex::frames_path_with_suffix(opt.frames_path, "_bound");
    if (!ex::write_motion(opt.frames_path, wrap.motion, sidecar(wrap, "bundle: wrap")) ||
        !ex::write_motion(bp, bound.motion, sidecar(bound, "bundle: the bound binds")))
      return 1;
    if (!opt.quiet) std::printf("wrote %s, %s (and their .json)\n", opt.frames_path.c_str(), bp.c_str());
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title = "bundle: a chain tangles with a swaying bundle of three strands (eq. (11))";
    so.subtitle = "mean writhe -> 1, spread -> 0; |writhe| <= 0.5 with the two avoided strands";
    char t1[160];
    std::snprintf(t1, sizeof t1,
                  "avoided strands moved in: the bound binds (|w| %.3f), C stops at mean writhe %.2f",
                  bound.max_avoided, bound.mean_w);
    so.row_titles = {"add_bundle_tracking + add_writhe_bound: C wraps the bundle", t1};
    so.chain_names = {"C", "bundle 0", "bundle 1", "bundle 2", "avoid 0", "avoid 1"};
    // Oblique view: turned 35 degrees about z, looking 25 degrees down.
    const double az = 35 * kPi / 180, el = 25 * kPi / 180;
    const Eigen::Vector3d right(std::cos(az), std::sin(az), 0);
    const Eigen::Vector3d up(-std::sin(az) * std::sin(el), std::cos(az) * std::sin(el),
                             std::cos(el));
    so.view.row(0) = right.transpose();
    so.view.row(1) = up.transpose();
    so.view.row(2) = right.cross(up).transpose();
    const auto doc = ex::svg_motions({&wrap.motion, &bound.motion}, so);
    if (!doc.write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }
  std::printf("RESULT bundle mean_writhe=%.4f writhe_spread=%.4f max_avoided_writhe=%.4f "
              "bound_mean_writhe=%.4f bound_max_avoided_writhe=%.4f bound_frames=%d contacts=%d "
              "min_distance=%.4f min_clearance=%.4f\n",
              wrap.mean_w, wrap.spread, wrap.max_avoided, bound.mean_w, bound.max_avoided,
              bound.bound_frames, contacts, min_distance, min_clearance);
  const bool ok = wrap.mean_w >= 0.95 && wrap.max_avoided <= kAvoidLimit &&
                  bound.max_avoided <= kAvoidLimit && bound.bound_frames > 0 && contacts == 0 &&
                  wrap.failed == 0 && bound.failed == 0;
  return ok ? 0 : 1;
}
