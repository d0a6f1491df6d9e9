// examples/twist_chains.cpp — Fig. 4/5 of Ho & Komura 2009: two serial chains driven to given
// topology coordinates (w, d, c) by steps of eq. (9).
//
//   twist_chains                  the table and the RESULT line
//   twist_chains --svg PATH       also a picture: one row of snapshots per target
//   twist_chains --frames PATH    also every frame as CSV "frame,chain,point,x,y,z"
//   twist_chains --quiet          only the RESULT line
//
// The chains (lengths in segments): two serial chains of 10 segments of length 1 with
// universal joints (20 coordinates each, limits +-1.2 rad, 40 in all), chain 1 rooted at the
// origin, chain 2 at (0, 0.5, 0), both straight along +x at q = 0 (parallel, 0.5 segment apart).
// For each target (w, d, c) = (1, -pi/4, 0), (1, 0, 0), (1, pi/4, 0), (2, 0, 0), (-1, 0, 0),
// (1, 0, (2, -2)), from the straight start:
//   ramp    kRamp steps whose pair target is desired_writhe_matrix(10, 10, (t w, d, c)), eq. (4),
//           t = f / kRamp (writhe linear from 0; the density and centre of the target fixed);
//   settle  up to kSettle more steps at the full target, until |dq|_inf < 1e-4.
// TopologyStep: one tracked pair (weight kTrackWeight = 10, penetration bound s = 0.2 on every
// entry), joint limits, trust region max_step = 0.1, and kRows = 6 proximity rows (soft
// kinematic rows, weight 100; see proximity_rows below): the writhe-matrix bound stops segments
// that approach while crossing, but two segments approaching within a common plane keep
// T_ij ~ 0 until they touch, and the straight start is exactly such a plane. The same targets are
// run again without the proximity rows and printed for comparison (measured: segments pass
// through each other in targets 1 and 3 and touch, distance < 1e-3, in target 6). The start is
// q = 0 exactly: T = 0 there, but its Jacobian is not zero (out-of-plane motions change the GLI
// to first order), so the ramp gets the chains moving.
//
// Achieved coordinates: topology_coordinates of the final writhe matrix. Errors: |w - w_t|,
// |density_difference(d, d_t)| (radians; densities are axis angles modulo pi), |c - c_t|_2
// (segments). Penetrations: segment pairs (one per chain) whose GLI changes by more than 0.5
// between consecutive frames, over every frame pair of every target's motion.
//
// --frames: the targets' motions one after another (frame numbers continue; the table prints
// each target's first frame; the comparison runs are not written); chain 0 = chain 1, chain 1 =
// chain 2, 11 points each.
//
// Last line: RESULT twist_chains targets=6 max_writhe_error=.. max_density_error=..
//            max_center_error=.. penetrations=..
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
const double kProximityWeight = 100.0;

/// Closest points of segments [a0, a1] and [b0, b1]: (s, t) in [0, 1]^2 minimising
/// |a0 + s (a1 - a0) - b0 - t (b1 - b0)|, from the same candidates as topocoords::segment_distance
/// (four edge projections and the interior stationary point).
Eigen::Vector2d closest_params(const Eigen::Vector3d& a0, const Eigen::Vector3d& a1,
                               const Eigen::Vector3d& b0, const Eigen::Vector3d& b1) {
  const Eigen::Vector3d da = a1 - a0, db = b1 - b0, r = a0 - b0;
  const double a = da.squaredNorm(), e = db.squaredNorm(), b = da.dot(db), c = da.dot(r),
               f = db.dot(r);
  auto clamp01 = [](double v) { return std::min(1.0, std::max(0.0, v)); };
  Eigen::Vector2d best(0, 0);
  double bd = std::numeric_limits<double>::infinity();
  auto consider = [&](double si, double ti) {
    const double d = (r + si * da - ti * db).norm();
    if (d < bd) {
      bd = d;
      best << si, ti;
    }
  };
  consider(0, e > 0 ? clamp01(f / e) : 0);
  if (e > 0) consider(1, clamp01((f + b) / e));
  if (a > 0) {
    consider(clamp01(-c / a), 0);
    if (e > 0) consider(clamp01((b - c) / a), 1);
  }
  const double denom = a * e - b * b;
  if (a > 0 && e > 0 && denom > 0) {
    const double si = (b * f - c * e) / denom, ti = (a * f - b * c) / denom;
    if (si > 0 && si < 1 && ti > 0 && ti < 1) consider(si, ti);
  }
  return best;
}

/// Proximity rows (an addition of this example, not part of eq. (9)): for the kRows closest
/// segment pairs (one per chain) nearer than kMargin, one soft kinematic row
/// n' (J_a(s) - J_b(t)) dq = min(kMargin - d, kMaxPush): the distance d between their closest
/// points a(s), b(t) (n = (a - b) / d) should grow back to the margin. The writhe-matrix bound
/// |T_ij| <= s catches segments that approach while crossing (T_ij -> +-1/2), not segments that
/// approach in a common plane (T_ij stays ~0 until they touch); the straight start is coplanar.
const int kRows = 6;
const double kMargin = 0.25, kMaxPush = 0.02;

void proximity_rows(const Eigen::Matrix3Xd& Pa, const Eigen::Matrix3Xd& Pb,
                    const Eigen::MatrixXd& Ja, const Eigen::MatrixXd& Jb, Eigen::MatrixXd& K,
                    Eigen::VectorXd& r) {
  struct Near {
    double d;
    Eigen::Index i, j;
    Eigen::Vector2d st;
  };
  std::vector<Near> near;
  for (Eigen::Index i = 0; i + 1 < Pa.cols(); ++i)
    for (Eigen::Index j = 0; j + 1 < Pb.cols(); ++j) {
      const Eigen::Vector2d st = closest_params(Pa.col(i), Pa.col(i + 1), Pb.col(j), Pb.col(j + 1));
      const Eigen::Vector3d x = Pa.col(i) + st(0) * (Pa.col(i + 1) - Pa.col(i)) - Pb.col(j) -
                                st(1) * (Pb.col(j + 1) - Pb.col(j));
      const double d = x.norm();
      if (d < kMargin) near.push_back({d, i, j, st});
    }
  std::sort(near.begin(), near.end(), [](const Near& x, const Near& y) { return x.d < y.d; });
  K.setZero();
  r.setZero();
  for (std::size_t k = 0; k < near.size() && k < static_cast<std::size_t>(kRows); ++k) {
    const Near& n = near[k];
    const Eigen::Index row = static_cast<Eigen::Index>(k);
    const Eigen::Vector3d x = Pa.col(n.i) + n.st(0) * (Pa.col(n.i + 1) - Pa.col(n.i)) -
                              Pb.col(n.j) - n.st(1) * (Pb.col(n.j + 1) - Pb.col(n.j));
    if (n.d <= 0) continue;
    const Eigen::RowVector3d u = (x / n.d).transpose();
    K.row(row) = u * ((1 - n.st(0)) * Ja.middleRows(3 * n.i, 3) + n.st(0) * Ja.middleRows(3 * (n.i + 1), 3) -
                      (1 - n.st(1)) * Jb.middleRows(3 * n.j, 3) - n.st(1) * Jb.middleRows(3 * (n.j + 1), 3));
    r(row) = std::min(kMargin - n.d, kMaxPush);
  }
}

struct Target {
  Coords c;
  const char* name;
};

struct Outcome {
  Coords achieved;
  double ew = 0, ed = 0, ec = 0;
  int steps = 0, failed = 0, penetrations = 0;
  double min_distance = 0, max_T = 0;
};

struct Scene {
  topocoords::KinematicTree<double> tree;
  topocoords::PointChain<double> A, B;
  topocoords::KinematicState<double> ks;
  VecX lo, hi, q_start;
};

/// Drives the chains from scene.q_start to `target` (ramp, then settling; see the header),
/// recording every frame into m. with_proximity: add the proximity rows.
Outcome run_target(Scene& sc, const Coords& target, bool with_proximity, ex::Motion& m) {
  const Eigen::Index nq = sc.tree.num_coordinates();
  topocoords::TopologyStep<double> step(nq);
  const int ca = step.add_chain(sc.A.size(), sc.A.coordinates());
  const int cb = step.add_chain(sc.B.size(), sc.B.coordinates());
  const int pair = step.add_pair_tracking(ca, cb, kTrackWeight);
  step.set_joint_limits(sc.lo, sc.hi);
  const int prox =
      with_proximity ? step.add_kinematic_rows(kRows, topocoords::KinematicMode::Soft, kProximityWeight) : -1;
  Eigen::MatrixXd K(kRows, nq);
  VecX r(kRows);
  VecX q = sc.q_start;
  Outcome out;
  auto load = [&]() {
    topocoords::forward_kinematics_into(sc.tree, q, sc.ks);
    const Eigen::Matrix3Xd Pa = topocoords::chain_points(sc.ks, sc.A);
    const Eigen::Matrix3Xd Pb = topocoords::chain_points(sc.ks, sc.B);
    step.set_chain(ca, Pa, topocoords::chain_jacobian_compact(sc.tree, sc.ks, sc.A));
    step.set_chain(cb, Pb, topocoords::chain_jacobian_compact(sc.tree, sc.ks, sc.B));
    if (prox >= 0) {
      proximity_rows(Pa, Pb, topocoords::chain_jacobian(sc.tree, sc.ks, sc.A),
                     topocoords::chain_jacobian(sc.tree, sc.ks, sc.B), K, r);
      step.set_kinematic_rows(prox, K, r);
    }
    m.add_frame({Pa, Pb});
  };
  for (int f = 1; f <= kRamp + kSettle; ++f) {
    const double t = std::min(1.0, static_cast<double>(f) / kRamp);
    load();
    Coords c = target;
    c.writhe *= t;
    step.set_target(pair, c);
    const VecX& dq = step.solve(q);
    ++out.steps;
    if (step.report().status != topocoords::StepStatus::Solved) ++out.failed;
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
  out.penetrations = m.count_penetrations(0, 1);
  out.min_distance = m.min_distance(0, 1);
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

  ex::Motion all;
  std::vector<ex::Motion> motions(targets.size());
  std::vector<Outcome> outcomes, bare;
  std::vector<std::size_t> first_frame;
  int total_steps = 0;
  for (std::size_t k = 0; k < targets.size(); ++k) {
    outcomes.push_back(run_target(sc, targets[k].c, true, motions[k]));
    total_steps += outcomes.back().steps;
    first_frame.push_back(all.frames());
    all.append(motions[k]);
    // The same without the proximity rows (eq. (9) alone), for comparison.
    ex::Motion scratch;
    bare.push_back(run_target(sc, targets[k].c, false, scratch));
    total_steps += bare.back().steps;
  }

  double mw = 0, md = 0, mc = 0;
  int pen = 0;
  for (const Outcome& o : outcomes) {
    mw = std::max(mw, o.ew);
    md = std::max(md, o.ed);
    mc = std::max(mc, o.ec);
    pen += o.penetrations;
  }
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();

  if (!opt.quiet) {
    std::printf("twist_chains: Fig. 4/5 of Ho & Komura 2009 (two chains of %d segments, universal "
                "joints, %ld DOF, roots 0.5 apart)\n\n",
                kSegments, static_cast<long>(nq));
    auto table = [&](const std::vector<Outcome>& res, bool frames) {
      std::printf("%-39s| target w   d      c          | achieved w  d      c          | err w  "
                  "err d  err c  | steps fail min dist max|T| pen%s\n",
                  "target", frames ? " first frame" : "");
      for (std::size_t k = 0; k < targets.size(); ++k) {
        const Coords& t = targets[k].c;
        const Outcome& o = res[k];
        std::printf("%-39s| %+5.2f %+6.3f (%+5.2f,%+5.2f) | %+6.3f %+6.3f (%+5.2f,%+5.2f) | %.4f "
                    "%.4f %.4f | %5d %4d %8.3f %5.3f %3d",
                    targets[k].name, t.writhe, t.density, t.center(0), t.center(1),
                    o.achieved.writhe, o.achieved.density, o.achieved.center(0),
                    o.achieved.center(1), o.ew, o.ed, o.ec, o.steps, o.failed, o.min_distance,
                    o.max_T, o.penetrations);
        if (frames) std::printf(" %11zu", first_frame[k]);
        std::printf("\n");
      }
    };
    std::printf("eq. (9) steps with the proximity rows (the result):\n");
    table(outcomes, true);
    int bare_pen = 0;
    double bw = 0, bd = 0, bc = 0;
    for (const Outcome& o : bare) {
      bare_pen += o.penetrations;
      bw = std::max(bw, o.ew);
      bd = std::max(bd, o.ed);
      bc = std::max(bc, o.ec);
    }
    std::printf("\nfor comparison, eq. (9) alone (no proximity rows; the coplanar straight start "
                "lets segments meet with T_ij ~ 0):\n");
    table(bare, false);
    std::printf("  -> %d penetrations, max errors w %.4f, d %.4f, c %.4f\n\n", bare_pen, bw, bd, bc);
    std::printf("tolerances: writhe 0.05, density 0.2 rad, centre 0.5 segments (|c - c_t|_2); "
                "%d steps in %.2f s\n",
                total_steps, secs);
  }
  if (!opt.frames_path.empty()) {
    if (!all.write_frames_csv(opt.frames_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.frames_path.c_str());
      return 1;
    }
    if (!ex::write_frames_sidecar(opt.frames_path, ex::sidecar_for(all, "twist_chains",
                                                                   {"chain 1", "chain 2"}, {{0, 1}}))) {
      std::fprintf(stderr, "cannot write %s.json\n", opt.frames_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.frames_path.c_str());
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
  const bool ok = mw <= 0.05 && md <= 0.2 && mc <= 0.5 && pen == 0;
  std::printf("RESULT twist_chains targets=%zu max_writhe_error=%.4f max_density_error=%.4f "
              "max_center_error=%.4f penetrations=%d\n",
              targets.size(), mw, md, mc, pen);
  return ok ? 0 : 1;
}
