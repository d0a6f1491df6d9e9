// examples/twist_chains.cpp — Fig. 4/5 of Ho & Komura 2009: two serial chains driven to given
// topology coordinates (w, d, c) by steps of eq. (9).
//
//   twist_chains                  the table and the RESULT line
//   twist_chains --svg PATH       also a picture: one row of snapshots per target
//   twist_chains --frames PATH    also each target's motion as CSV "frame,chain,point,x,y,z":
//                                 one file per target, its number before the extension
//                                 (out.csv -> out_1.csv .. out_6.csv), each with its sidecar
//   twist_chains --quiet          only the RESULT line
//
// The chains (lengths in segments): two serial chains of 10 segments of length 1 with
// universal joints (20 coordinates each, limits +-1.2 rad, 40 in all), chain 1 rooted at the
// origin, chain 2 at (0, 0.5, 0), both straight along +x at q = 0 (parallel, 0.5 segment apart,
// in one plane). For each target (w, d, c) = (1, -pi/4, 0), (1, 0, 0), (1, pi/4, 0), (2, 0, 0),
// (-1, 0, 0), (1, 0, (2, -2)), from the straight start:
//   ramp    kRamp steps whose pair target is desired_writhe_matrix(10, 10, (t w, d, c)), eq. (4),
//           t = f / kRamp (writhe linear from 0; the density and centre of the target fixed);
//   settle  up to kSettle more steps at the full target, until |dq|_inf < 1e-4.
// TopologyStep: one tracked pair (weight kTrackWeight = 10, penetration bound s = 0.2 on every
// entry), joint limits, trust region max_step = 0.1, capsules of radius kRadius = 0.05 segment on
// both chains, and the step's contact safety: the tracked pair is guarded (distance rows, margin
// 0.01 segment beyond the radii, activation kActivation = 0.5 segment: the guard's lengths are in
// the chains' units) and every step is certified on the forward kinematics (solve(q,
// points_at)). The example adds no rows of its own:
// the writhe-matrix bound alone cannot see two segments approaching within a common plane (T_ij
// stays ~0 until they touch) and the straight start is exactly such a plane; the guard does. The
// same targets are run again without it (settings().guard.enabled = false,
// settings().certify.enabled = false) and printed beside, for comparison. The start is q = 0
// exactly: T = 0 there, but its Jacobian is not zero (out-of-plane motions change the GLI to
// first order), so the ramp gets the chains moving.
//
// Achieved coordinates: topology_coordinates of the final writhe matrix. Errors: |w - w_t|,
// |density_difference(d, d_t)| (radians; densities are axis angles modulo pi), |c - c_t|_2
// (segments). Contacts: frame pairs whose swept motion (points moving linearly between frames)
// cannot be certified to keep the two capsules apart (topocoords::swept_contact's lower bound
// <= 2 kRadius), over every frame pair of every target's motion; pass-throughs: the same with
// radius 0 (the axes themselves meet); min_distance: the certified minimum distance of the axes
// over all targets' motions (segments; contact below 0.1).
//
// Last line: RESULT twist_chains targets=6 max_writhe_error=.. max_density_error=..
//            max_center_error=.. contacts=.. min_distance=.. unguarded_contacts=..
//            unguarded_pass_throughs=..
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/motion.hpp"
#include "common/sidecar.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/desired.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

using topocoords::JointType;
using topocoords::TopologyCoordinates;
using Coords = TopologyCoordinates<double>;
using VecX = Eigen::VectorXd;
namespace ex = topocoords_examples;

const double kPi = 3.14159265358979323846;
const int kSegments = 10;
const int kRamp = 300;
const int kSettle = 700;
const double kTrackWeight = 10.0;
/// Capsule radius of both chains (segments): contact below 2 kRadius between the axes.
const double kRadius = 0.05;
/// The guard's activation gap in segments (its default, 0.1, is meant for metres: a tenth of a
/// segment here, while one step may move a chain's tip by a segment).
const double kActivation = 0.5;

struct Target {
  Coords c;
  const char* name;
};

struct Outcome {
  Coords achieved;
  double ew = 0, ed = 0, ec = 0;
  int steps = 0, not_solved = 0, shortened = 0, contacts = 0, pass_throughs = 0, gli_jumps = 0;
  double min_distance = 0, max_T = 0;
};

struct Scene {
  topocoords::KinematicTree<double> tree;
  topocoords::PointChain<double> A, B;
  topocoords::KinematicState<double> ks;
  VecX lo, hi, q_start;
};

/// Drives the chains from scene.q_start to `target` (ramp, then settling; see the header),
/// recording every frame into m. guarded: the step's distance guard and certification (the
/// defaults); otherwise both switched off.
Outcome run_target(Scene& sc, const Coords& target, bool guarded, ex::Motion& m) {
  const Eigen::Index nq = sc.tree.num_coordinates();
  topocoords::TopologyStep<double> step(nq);
  const int ca = step.add_chain(sc.A.size(), sc.A.coordinates());
  const int cb = step.add_chain(sc.B.size(), sc.B.coordinates());
  const int pair = step.add_pair_tracking(ca, cb, kTrackWeight);
  step.set_joint_limits(sc.lo, sc.hi);
  step.set_chain_radius(ca, kRadius);
  step.set_chain_radius(cb, kRadius);
  step.settings().guard.activation = kActivation;
  if (!guarded) {
    step.settings().guard.enabled = false;
    step.settings().certify.enabled = false;
  }
  // The forward kinematics as the step's certification callback (chains ca = 0, cb = 1).
  auto points_at = [&sc](const VecX& q_trial, std::vector<Eigen::Matrix3Xd>& points) {
    topocoords::forward_kinematics_into(sc.tree, q_trial, sc.ks);
    topocoords::chain_points_into(sc.ks, sc.A, points[0]);
    topocoords::chain_points_into(sc.ks, sc.B, points[1]);
  };
  VecX q = sc.q_start;
  Outcome out;
  auto load = [&]() {
    topocoords::forward_kinematics_into(sc.tree, q, sc.ks);
    const Eigen::Matrix3Xd Pa = topocoords::chain_points(sc.ks, sc.A);
    const Eigen::Matrix3Xd Pb = topocoords::chain_points(sc.ks, sc.B);
    step.set_chain(ca, Pa, topocoords::chain_jacobian_compact(sc.tree, sc.ks, sc.A));
    step.set_chain(cb, Pb, topocoords::chain_jacobian_compact(sc.tree, sc.ks, sc.B));
    m.add_frame({Pa, Pb});
  };
  for (int f = 1; f <= kRamp + kSettle; ++f) {
    const double t = std::min(1.0, static_cast<double>(f) / kRamp);
    load();
    Coords c = target;
    c.writhe *= t;
    step.set_target(pair, c);
    const VecX& dq = step.solve(q, points_at);
    ++out.steps;
    if (step.report().status != topocoords::StepStatus::Solved) ++out.not_solved;
    if (step.report().step_scale < 1) ++out.shortened;
    q += dq;
    if (f > kRamp && dq.cwiseAbs().maxCoeff() < 1e-4) break;
  }
  load();  // the final configuration
  const Eigen::MatrixXd T =
      topocoords::writhe_matrix(m.chain(m.frames() - 1, 0), m.chain(m.frames() - 1, 1));
  out.achieved = topocoords::topology_coordinates(T);
  out.max_T = T.cwiseAbs().maxCoeff();
  out.ew = std::abs(out.achieved.writhe - target.writhe);
  out.ed = std::abs(topocoords::density_difference(out.achieved.density, target.density));
  out.ec = (out.achieved.center - target.center).norm();
  out.contacts = m.count_contacts(0, 1, 2 * kRadius);
  out.pass_throughs = m.count_contacts(0, 1, 0.0);
  out.gli_jumps = m.count_penetrations(0, 1);
  out.min_distance = m.min_swept_distance(0, 1);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  const ex::Options opt = ex::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (opt.help) return 0;
  if (!opt.ok) return 2;
  const auto t_start = std::chrono::steady_clock::now();

  Scene sc;
  const int tip1 =
      topocoords::add_serial_body<double>(sc.tree, topocoords::kRootLink, Eigen::Vector3d::Zero(),
                                          kSegments, JointType::Universal, 1.0, "a");
  const int tip2 = topocoords::add_serial_body<double>(sc.tree, topocoords::kRootLink,
                                                       Eigen::Vector3d(0, 0.5, 0), kSegments,
                                                       JointType::Universal, 1.0, "b");
  sc.A = topocoords::point_path(sc.tree, sc.tree.find_link("a0"), tip1);
  sc.B = topocoords::point_path(sc.tree, sc.tree.find_link("b0"), tip2);
  const Eigen::Index nq = sc.tree.num_coordinates();
  sc.lo = VecX::Constant(nq, -1.2);
  sc.hi = VecX::Constant(nq, 1.2);
  sc.q_start = VecX::Zero(nq);  // exactly straight and parallel

  const std::vector<Target> targets = {
      {{1, -kPi / 4, Eigen::Vector2d::Zero()}, "1: chain 1 around one place of chain 2"},
      {{1, 0, Eigen::Vector2d::Zero()}, "2: twisted around each other"},
      {{1, kPi / 4, Eigen::Vector2d::Zero()}, "3: chain 2 around one place of chain 1"},
      {{2, 0, Eigen::Vector2d::Zero()}, "4: two full twists"},
      {{-1, 0, Eigen::Vector2d::Zero()}, "5: the other handedness"},
      {{1, 0, Eigen::Vector2d(2, -2)}, "6: twist off centre, c = (2, -2)"},
  };

  std::vector<ex::Motion> motions(targets.size());
  std::vector<Outcome> outcomes, bare;
  int total_steps = 0;
  for (std::size_t k = 0; k < targets.size(); ++k) {
    outcomes.push_back(run_target(sc, targets[k].c, true, motions[k]));
    total_steps += outcomes.back().steps;
    // The same without the guard and the certification, for comparison.
    ex::Motion scratch;
    bare.push_back(run_target(sc, targets[k].c, false, scratch));
    total_steps += bare.back().steps;
  }

  double mw = 0, md = 0, mc = 0, min_d = std::numeric_limits<double>::infinity();
  double bw = 0, bd = 0, bc = 0, bare_min = std::numeric_limits<double>::infinity();
  int contacts = 0, bare_contacts = 0, bare_pass = 0, not_solved = 0;
  for (std::size_t k = 0; k < targets.size(); ++k) {
    const Outcome &o = outcomes[k], &b = bare[k];
    mw = std::max(mw, o.ew);
    md = std::max(md, o.ed);
    mc = std::max(mc, o.ec);
    min_d = std::min(min_d, o.min_distance);
    contacts += o.contacts;
    not_solved += o.not_solved;
    bw = std::max(bw, b.ew);
    bd = std::max(bd, b.ed);
    bc = std::max(bc, b.ec);
    bare_min = std::min(bare_min, b.min_distance);
    bare_contacts += b.contacts;
    bare_pass += b.pass_throughs;
  }
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();

  if (!opt.quiet) {
    std::printf("twist_chains: Fig. 4/5 of Ho & Komura 2009 (two chains of %d segments, universal "
                "joints, %ld DOF, roots 0.5 apart)\n\n",
                kSegments, static_cast<long>(nq));
    std::printf("%-39s| achieved with the guard (w, d, c)   err w  err d  err c  steps short "
                "contacts min dist | without the guard: err w  err d  err c  contacts pass min dist\n",
                "target (w, d, c)");
    for (std::size_t k = 0; k < targets.size(); ++k) {
      const Outcome &o = outcomes[k], &b = bare[k];
      std::printf("%-39s| %+6.3f %+6.3f (%+5.2f,%+5.2f)  %.4f %.4f %.4f %5d %5d %8d %8.4f | "
                  "                   %.4f %.4f %.4f %8d %4d %8.4f\n",
                  targets[k].name, o.achieved.writhe, o.achieved.density, o.achieved.center(0),
                  o.achieved.center(1), o.ew, o.ed, o.ec, o.steps, o.shortened, o.contacts,
                  o.min_distance, b.ew, b.ed, b.ec, b.contacts, b.pass_throughs, b.min_distance);
    }
    std::printf("%-39s| %-33s %.4f %.4f %.4f %5s %5s %8d %8.4f | %19s%.4f %.4f %.4f %8d %4d "
                "%8.4f\n",
                "max / total / min", "", mw, md, mc, "", "", contacts, min_d, "", bw, bd, bc,
                bare_contacts, bare_pass, bare_min);
    int gli_jumps = 0, bare_jumps = 0;
    for (std::size_t k = 0; k < targets.size(); ++k) {
      gli_jumps += outcomes[k].gli_jumps;
      bare_jumps += bare[k].gli_jumps;
    }
    std::printf("\ncontacts: frame pairs whose swept motion may bring the capsules (radius %.2f) "
                "together (swept_contact's certified lower bound <= %.2f); pass: the same at "
                "radius 0 (the axes meet);\nmin dist: certified minimum axis distance over the "
                "motion (segments). GLI jumps > 0.5 for comparison: %d with the guard, %d "
                "without.\n",
                kRadius, 2 * kRadius, gli_jumps, bare_jumps);
    std::printf("steps not Solved with the guard: %d; 'short': steps the certification scaled "
                "down.\ntolerances: writhe 0.05, density 0.2 rad, centre 0.5 segments (|c - c_t|_2); "
                "%d steps in %.2f s\n",
                not_solved, total_steps, secs);
  }
  if (!opt.frames_path.empty()) {
    for (std::size_t k = 0; k < motions.size(); ++k) {
      const std::string path = ex::frames_path_with_suffix(opt.frames_path, "_" + std::to_string(k + 1));
      ex::SidecarInfo side = ex::sidecar_for(
          motions[k], std::string("twist_chains, target ") + targets[k].name, {"chain 1", "chain 2"},
          {{0, 1}});
      side.radii = {kRadius, kRadius};
      if (!ex::write_motion(path, motions[k], side)) return 1;
      if (!opt.quiet) std::printf("wrote %s\n", path.c_str());
    }
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title = "Two chains driven to topology coordinates (Ho & Komura 2009, Fig. 4/5)";
    so.subtitle = "10 + 10 segments, universal joints, roots 0.5 apart; steps of eq. (9) from the "
                  "straight start (viewed along the chains' axis, tilted)";
    std::vector<const ex::Motion*> rows;
    for (std::size_t k = 0; k < motions.size(); ++k) {
      rows.push_back(&motions[k]);
      char buf[160];
      std::snprintf(buf, sizeof buf, "%s: target (%+.2f, %+.2f, (%+.0f, %+.0f)), achieved (%+.2f, %+.2f, (%+.2f, %+.2f))",
                    targets[k].name, targets[k].c.writhe, targets[k].c.density,
                    targets[k].c.center(0), targets[k].c.center(1), outcomes[k].achieved.writhe,
                    outcomes[k].achieved.density, outcomes[k].achieved.center(0),
                    outcomes[k].achieved.center(1));
      so.row_titles.push_back(buf);
    }
    so.chain_names = {"chain 1", "chain 2"};
    so.snapshots = 5;
    so.panel = 150;
    // Side view: x (along the chains) to the right, z up, y towards the viewer's back.
    so.view << 1, 0, 0, 0, 0.34, 0.94, 0, -0.94, 0.34;
    if (!ex::svg_motions(rows, so).write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }
  const bool ok = mw <= 0.05 && md <= 0.2 && mc <= 0.5 && contacts == 0;
  std::printf("RESULT twist_chains targets=%zu max_writhe_error=%.4f max_density_error=%.4f "
              "max_center_error=%.4f contacts=%d min_distance=%.4f unguarded_contacts=%d "
              "unguarded_pass_throughs=%d\n",
              targets.size(), mw, md, mc, contacts, min_d, bare_contacts, bare_pass);
  return ok ? 0 : 1;
}
