// octopus — Fig. 16 of Ho & Komura 2009: an octopus whose eight legs each reach a moving target
// (a fish) while no two legs tangle (|writhe| <= 0.5 for every pair, section 3.3) and nothing
// touches anything.
//
// Model: make_octopus() — a fixed mantle, 8 legs of 12 gimbal segments (288 coordinates),
// tapering from 0.12 m (leg length 0.95 m), spread in the horizontal plane at q = 0.
// Targets: fish swimming on small loops 0.35 m below the mantle, 0.55 m out; legs 0 and 1 have
// swapped fish (an adversarial pair: reaching them makes the two legs cross).
//
// Step (TopologyStep, 288 coordinates, trust region 0.02 rad):
//   - kinematic rows: the 8 tips, 24 soft rows of weight 100, r = the tip's way to its fish,
//     capped at 0.01 m per frame (point_jacobian of the tip link);
//   - tangle avoidance: add_writhe_bound for all 28 leg pairs, limit 0.5, held on the actual
//     writhe: every step is certified on the forward kinematics (solve(q, points_at));
//   - penetration and contact: add_guard_pair for all 28 leg pairs (s = 0.2) and the step's
//     distance guard (defaults) on legs of capsule radius kLegRadius;
//   - far_distance = 0.1 m: pairs whose bounding boxes are farther apart are skipped that frame
//     (report().skipped_pairs; the step puts a pair back if dq could bring it within 0.1 m).
// Measured from the recorded frames (not from the step): the tip errors at the last frame in leg
// lengths, the largest |writhe| of any leg pair over all frames, contacts = frame pairs whose
// swept motion (points moving linearly between frames) cannot be certified to keep two legs'
// capsules apart (topocoords::swept_contact), over every leg pair; min_distance = the certified
// smallest distance between two legs' axes over the motion, min_clearance between their
// surfaces (examples/common/motion.hpp); and the median of std::chrono time around step.solve.
//   octopus [--frames PATH] [--svg PATH] [--quiet]
//
// Last line: RESULT octopus legs=8 dof=288 max_target_error=.. max_leg_pair_writhe=..
//            contacts=.. min_distance=.. min_clearance=.. step_ms_median=..
#include <Eigen/Core>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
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

constexpr double kPi = 3.14159265358979323846;
constexpr int kLegs = 8;
constexpr double kLimit = 0.5;
constexpr double kLegRadius = 0.015;  // one capsule radius per leg (the legs taper visually only)

/// Fish i at frame f: a small loop about a centre below and outside leg fish_leg(i).
Eigen::Vector3d fish(int i, int f) {
  const int home = i == 0 ? 1 : (i == 1 ? 0 : i);  // legs 0 and 1 swap their fish
  const double a = 2 * kPi * home / kLegs;
  const double t = 0.02 * f + 0.7 * i;
  const Eigen::Vector3d centre(0.55 * std::cos(a), 0.55 * std::sin(a), -0.35);
  return centre + Eigen::Vector3d(0.08 * std::cos(t), 0.08 * std::sin(t), 0.04 * std::sin(2 * t));
}

}  // namespace

int main(int argc, char** argv) {
  const auto opt =
      topocoords_examples::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (!opt.ok) return 2;
  if (opt.help) return 0;

  const auto tree = topocoords::make_octopus<double>();
  const Eigen::Index nq = tree.num_coordinates();
  std::vector<topocoords::PointChain<double>> legs;
  std::vector<int> tips;
  for (int i = 0; i < kLegs; ++i) {
    const std::string name = "leg" + std::to_string(i) + "_";
    tips.push_back(tree.find_link(name + "tip"));
    legs.push_back(topocoords::point_path(tree, tree.find_link(name + "0"), tips.back()));
  }

  topocoords::TopologyStep<double> step(nq);
  step.settings().max_step = 0.02;
  step.settings().far_distance = 0.1;
  std::vector<int> ids;
  for (const auto& leg : legs) ids.push_back(step.add_chain(leg.size(), leg.coordinates()));
  for (int id : ids) step.set_chain_radius(id, kLegRadius);
  std::vector<std::pair<std::size_t, std::size_t>> leg_pairs;
  for (int a = 0; a < kLegs; ++a)
    for (int b = a + 1; b < kLegs; ++b) {
      // The guard and the writhe bound share the leg pair's writhe matrix (one pair per pair
      // of chains, in either order).
      step.add_guard_pair(ids[static_cast<std::size_t>(a)], ids[static_cast<std::size_t>(b)]);
      step.add_writhe_bound(ids[static_cast<std::size_t>(a)], ids[static_cast<std::size_t>(b)],
                            kLimit);
      leg_pairs.emplace_back(a, b);
    }
  const int reach = step.add_kinematic_rows(3 * kLegs, topocoords::KinematicMode::Soft, 100.0);
  step.set_joint_limits(tree.lower_limits(), tree.upper_limits());

  Eigen::VectorXd q = Eigen::VectorXd::Zero(nq);
  topocoords::KinematicState<double> ks, ks_trial;
  // The forward kinematics as the step's certification callback: every leg at q_trial.
  auto points_at = [&](const Eigen::VectorXd& q_trial, std::vector<Eigen::Matrix3Xd>& points) {
    topocoords::forward_kinematics_into(tree, q_trial, ks_trial);
    for (int i = 0; i < kLegs; ++i)
      topocoords::chain_points_into(ks_trial, legs[static_cast<std::size_t>(i)],
                                    points[static_cast<std::size_t>(ids[static_cast<std::size_t>(i)])]);
  };
  std::vector<Eigen::Matrix3Xd> P(kLegs);
  std::vector<Eigen::MatrixXd> J(kLegs);
  Eigen::MatrixXd K(3 * kLegs, nq), Jtip(3, nq);
  Eigen::VectorXd r(3 * kLegs);
  topocoords_examples::Motion motion, fish_motion;
  topocoords::forward_kinematics_into(tree, q, ks);
  const double leg_length = topocoords::chain_length(topocoords::chain_points(ks, legs[0]));

  const int frames = 400;
  std::vector<double> step_ms;
  double max_pair_writhe = 0;
  std::pair<std::size_t, std::size_t> worst_pair{0, 0};
  int failed = 0, relaxed = 0, not_solved = 0, backtracks = 0;
  long skipped_total = 0;
  std::vector<double> err(kLegs);
  if (!opt.quiet) {
    std::printf("%6s %12s %12s %8s %9s %9s %18s\n", "frame", "max_err/leg", "mean_err/leg",
                "max|w|", "skipped", "step_ms", "status");
  }
  for (int f = 0; f <= frames; ++f) {
    topocoords::forward_kinematics_into(tree, q, ks);
    topocoords_examples::Motion::Frame fr, fishes;
    for (int i = 0; i < kLegs; ++i) {
      const auto ui = static_cast<std::size_t>(i);
      topocoords::chain_points_into(ks, legs[ui], P[ui]);
      topocoords::chain_jacobian_compact_into(tree, ks, legs[ui], J[ui]);
      fr.push_back(P[ui]);
      const Eigen::Vector3d target = fish(i, f);
      const Eigen::Vector3d way = target - P[ui].col(P[ui].cols() - 1);
      err[ui] = way.norm() / leg_length;
      const double cap = 0.01;
      r.segment<3>(3 * i) = way.norm() > cap ? Eigen::Vector3d(way * (cap / way.norm())) : way;
      topocoords::point_jacobian_into(tree, ks, tips[ui], Eigen::Vector3d::Zero(), Jtip);
      K.middleRows<3>(3 * i) = Jtip;
      Eigen::Matrix3Xd fish_pt(3, 2);  // a short dash for the picture
      fish_pt.col(0) = target;
      fish_pt.col(1) = fish(i, f + 3);
      fishes.push_back(fish_pt);
    }
    double frame_w = 0;
    for (const auto& pr : leg_pairs) {
      const double w = std::abs(topocoords::writhe(P[pr.first], P[pr.second]));
      if (w > max_pair_writhe) worst_pair = pr;
      frame_w = std::max(frame_w, w);
    }
    max_pair_writhe = std::max(max_pair_writhe, frame_w);
    motion.add_frame(fr);
    fish_motion.add_frame(fishes);
    if (f == frames) break;  // the last frame is measured, not stepped
    for (int i = 0; i < kLegs; ++i)
      step.set_chain(ids[static_cast<std::size_t>(i)], P[static_cast<std::size_t>(i)],
                     J[static_cast<std::size_t>(i)]);
    step.set_kinematic_rows(reach, K, r);
    const auto t0 = std::chrono::steady_clock::now();
    const Eigen::VectorXd& dq = step.solve(q, points_at);
    const auto t1 = std::chrono::steady_clock::now();
    step_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    const auto status = step.report().status;
    if (status == topocoords::StepStatus::InvalidInput ||
        status == topocoords::StepStatus::QpFailed)
      ++failed;
    if (status == topocoords::StepStatus::KinematicsRelaxed) ++relaxed;
    if (status != topocoords::StepStatus::Solved) ++not_solved;
    backtracks += step.report().backtracks;
    skipped_total += static_cast<long>(step.report().skipped_pairs);
    if (!opt.quiet && f % 40 == 0) {
      double mean_err = 0;
      for (double e : err) mean_err += e / kLegs;
      std::printf("%6d %12.4f %12.4f %8.4f %9ld %9.3f %18s\n", f,
                  *std::max_element(err.begin(), err.end()), mean_err, frame_w,
                  static_cast<long>(step.report().skipped_pairs), step_ms.back(),
                  topocoords::to_string(status));
    }
    q += dq;
  }
  const double max_err = *std::max_element(err.begin(), err.end());
  const std::vector<double> radii(kLegs, kLegRadius);
  const int contacts = motion.count_contacts(leg_pairs, radii);
  const int gli_jumps = motion.count_penetrations(leg_pairs);
  const double min_distance = motion.min_swept_clearance(leg_pairs);
  const double min_clearance = motion.min_swept_clearance(leg_pairs, radii);
  std::vector<double> sorted = step_ms;
  std::sort(sorted.begin(), sorted.end());
  const double median_ms = sorted.empty() ? 0 : sorted[sorted.size() / 2];
  if (!opt.quiet) {
    std::printf("\nlargest leg-pair |writhe| %.6f (legs %zu, %zu)", max_pair_writhe,
                worst_pair.first, worst_pair.second);
    std::printf("\nlast frame tip errors (leg lengths, leg = %.3f m):", leg_length);
    for (double e : err) std::printf(" %.4f", e);
    std::printf(
        "\nsteps %d, failed %d, kinematics relaxed %d, not Solved %d, certification halvings "
        "%d; pairs skipped by the far rule: %.1f of 28 per frame on average; step ms min %.3f "
        "median %.3f max %.3f\n",
        frames, failed, relaxed, not_solved, backtracks,
        static_cast<double>(skipped_total) / frames, sorted.front(), median_ms, sorted.back());
    std::printf("swept contacts %d (capsules r = %.3f m); GLI jumps > 0.5 %d; min leg-leg distance "
                "(swept, certified) %.4f m, %.4f m between the surfaces\n",
                contacts, kLegRadius, gli_jumps, min_distance, min_clearance);
  }
  if (!opt.frames_path.empty()) {
    std::vector<std::string> names;
    for (int i = 0; i < kLegs; ++i) names.push_back("leg " + std::to_string(i));
    auto side = topocoords_examples::sidecar_for(motion, "octopus", names, {{0, 1}});
    side.radii = radii;
    if (!topocoords_examples::write_motion(opt.frames_path, motion, side)) return 1;
  }
  if (!opt.svg_path.empty()) {
    topocoords_examples::SvgOptions so;
    so.title = "octopus: 8 legs (288 DOF) reach moving fish, |writhe| <= 0.5 for all 28 leg pairs";
    so.subtitle =
        "legs 0 and 1 have swapped fish; short dashes: the fish, each swimming ahead (3 frames)";
    so.row_titles = {"top view"};
    for (int i = 0; i < kLegs; ++i) so.chain_names.push_back("leg " + std::to_string(i));
    for (int i = 0; i < kLegs; ++i) so.chain_names.push_back("fish " + std::to_string(i));
    const auto both = topocoords_examples::Motion::merge(motion, fish_motion);
    so.view << 1, 0, 0, 0, 1, 0, 0, 0, 1;
    auto doc = topocoords_examples::svg_motions({&both}, so);
    if (!doc.write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
  }
  std::printf(
      "RESULT octopus legs=8 dof=%ld max_target_error=%.4f max_leg_pair_writhe=%.6f "
      "contacts=%d min_distance=%.4f min_clearance=%.4f step_ms_median=%.3f\n",
      static_cast<long>(nq), max_err, max_pair_writhe, contacts, min_distance, min_clearance,
      median_ms);
  const bool ok = max_pair_writhe <= kLimit && contacts == 0 && failed == 0;
  return ok ? 0 : 1;
}
