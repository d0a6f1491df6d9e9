// through_rings — a shirt (section 3.3, eq. (10) of Ho & Komura 2009): an arm passes through
// three rings, one after the other, by raising its target writhe with each ring towards 1.
//
// The arm: a torso link on a Free joint (6 coordinates: it may slide and turn) carrying 8 gimbal
// segments of 0.1 m (24 coordinates); 30 coordinates in all, straight along +x at q = 0 with its
// tip at x = 0.8. The rings (the sleeve's openings and the cuff): closed polygons of 16 segments,
// radius 0.06 m, at x = 0.90, 1.08, 1.24 on a path that bends to the left and up, each turned to
// face along the path; oriented so that passing through along the path gives writhe +1.
//
// Control: a LoopSequence (topocoords/loops.hpp) with one writhe tracking task per ring (eq.
// (10)); the current ring's target rises by 0.015 per frame, the next ring becomes current at
// writhe 0.95, passed rings are held at 1 (weight 1: the arm stays in the sleeve). Guard pairs
// arm / ring keep the penetration bound s = 0.05 on every segment pair (eq. (9)), trust region
// 0.01 per coordinate and frame.
//
// Output: a table every 20 frames, the switches, and the RESULT line (last). Penetrations are
// counted over every consecutive frame pair and every chain pair (arm-ring and ring-ring) with
// the rule of examples/common/motion.hpp (a segment pair whose GLI jumps by more than 0.5).
//   through_rings [--frames PATH] [--svg PATH] [--quiet]
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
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
#include "topocoords/loops.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

using Step = topocoords::TopologyStep<double>;

/// A closed polygon of `segments` segments (segments + 1 points, the last == the first) of
/// radius R about `centre`, in the plane normal to `normal`, oriented so that a line along
/// +normal through it has writhe +1.
Eigen::Matrix3Xd make_ring(const Eigen::Vector3d& centre, const Eigen::Vector3d& normal, double R,
                           int segments) {
  const Eigen::Vector3d n = normal.normalized();
  const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u);
  Eigen::Matrix3Xd P(3, segments + 1);
  const double pi = 3.14159265358979323846;
  for (int k = 0; k < segments; ++k) {
    const double a = 2 * pi * k / segments;
    P.col(k) = centre + R * (std::cos(a) * u + std::sin(a) * v);
  }
  P.col(segments) = P.col(0);
  Eigen::Matrix3Xd line(3, 2);
  line.col(0) = centre - 100 * n;
  line.col(1) = centre + 100 * n;
  if (topocoords::writhe(line, P) < 0) P = P.rowwise().reverse().eval();
  return P;
}

}  // namespace

int main(int argc, char** argv) {
  const auto opt =
      topocoords_examples::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (!opt.ok) return 2;
  if (opt.help) return 0;

  // The arm on a sliding torso.
  topocoords::KinematicTree<double> tree;
  const int torso = tree.add_joint(topocoords::kRootLink, topocoords::JointType::Free,
                                   Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity(), "torso");
  const int segments = 8;
  const int tip = topocoords::add_serial_body<double>(
      tree, torso, Eigen::Vector3d::Zero(), segments, topocoords::JointType::Gimbal, 0.1, "arm");
  const topocoords::PointChain<double> arm =
      topocoords::point_path(tree, tree.find_link("arm0"), tip);
  const Eigen::Index nq = tree.num_coordinates();

  // Three rings along a path bending left and up.
  const double R = 0.06;
  std::vector<Eigen::Matrix3Xd> rings = {make_ring({0.90, 0.0, 0.0}, {1, 0, 0}, R, 16),
                                         make_ring({1.08, 0.018, 0.0}, {1, 0.15, 0}, R, 16),
                                         make_ring({1.24, 0.048, 0.009}, {1, 0.48, 0.03}, R, 16)};

  Step step(nq);
  step.settings().max_step = 0.01;
  step.settings().penetration_bound = 0.05;
  const int arm_id = step.add_chain(arm.size());
  std::vector<int> ring_ids;
  for (const auto& P : rings) {
    ring_ids.push_back(step.add_constant_chain(P.cols()));
    step.add_guard_pair(arm_id, ring_ids.back());
  }
  topocoords::LoopSequenceSettings<double> ls;
  ls.rate = 0.015;
  ls.hold_weight = 1;
  topocoords::LoopSequence<Step> seq(step, arm_id, ring_ids, ls);

  Eigen::VectorXd q = Eigen::VectorXd::Zero(nq);
  topocoords::KinematicState<double> ks;
  Eigen::Matrix3Xd P;
  Eigen::MatrixXd J;
  topocoords_examples::Motion motion;
  const int max_frames = 1000;
  int frames = 0, failed = 0;
  if (!opt.quiet) {
    std::printf("%6s %4s %7s %8s %8s %8s %9s %6s\n", "frame", "ring", "target", "w_ring0",
                "w_ring1", "w_ring2", "min_dist", "status");
  }
  for (; frames < max_frames && !seq.done(); ++frames) {
    topocoords::forward_kinematics_into(tree, q, ks);
    topocoords::chain_points_into(ks, arm, P);
    topocoords::chain_jacobian_into(tree, ks, arm, J);
    step.set_chain(arm_id, P, J);
    for (std::size_t k = 0; k < rings.size(); ++k) step.set_chain_points(ring_ids[k], rings[k]);
    topocoords_examples::Motion::Frame fr{P};
    fr.insert(fr.end(), rings.begin(), rings.end());
    motion.add_frame(std::move(fr));
    seq.prepare();
    const Eigen::VectorXd& dq = step.solve(q);
    const auto status = step.report().status;
    if (status == topocoords::StepStatus::InvalidInput ||
        status == topocoords::StepStatus::QpFailed)
      ++failed;
    const std::size_t current = seq.current();
    const double target = seq.target();
    const bool switched = seq.update(frames);
    if (!opt.quiet && (frames % 20 == 0 || switched)) {
      double dmin = 1e300;
      for (const auto& Rg : rings) dmin = std::min(dmin, topocoords::chain_distance(P, Rg));
      std::printf("%6d %4zu %7.3f %8.4f %8.4f %8.4f %9.4f %6s%s\n", frames, current, target,
                  seq.writhe(0), seq.writhe(1), seq.writhe(2), dmin, topocoords::to_string(status),
                  switched ? "  <- passed" : "");
    }
    q += dq;
  }
  // The final pose as the last frame.
  topocoords::forward_kinematics_into(tree, q, ks);
  topocoords::chain_points_into(ks, arm, P);
  {
    topocoords_examples::Motion::Frame fr{P};
    fr.insert(fr.end(), rings.begin(), rings.end());
    motion.add_frame(std::move(fr));
  }

  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (std::size_t a = 0; a < 4; ++a)
    for (std::size_t b = a + 1; b < 4; ++b) pairs.emplace_back(a, b);
  const int penetrations = motion.count_penetrations(pairs);
  double min_dist = 1e300, max_jump = 0;
  for (std::size_t r = 1; r < 4; ++r) {
    min_dist = std::min(min_dist, motion.min_distance(0, r));
    for (std::size_t f = 1; f < motion.frames(); ++f) {
      const double jump =
          std::abs(topocoords::writhe(motion.chain(f, 0), motion.chain(f, r)) -
                   topocoords::writhe(motion.chain(f - 1, 0), motion.chain(f - 1, r)));
      max_jump = std::max(max_jump, jump);
    }
  }
  double min_switch = seq.passed() > 0 ? 1e300 : 0;
  if (!opt.quiet) std::printf("\n%6s %6s %8s %12s\n", "order", "ring", "frame", "writhe");
  for (std::size_t k = 0; k < seq.passed(); ++k) {
    min_switch = std::min(min_switch, seq.switch_writhe()[k]);
    if (!opt.quiet)
      std::printf("%6zu %6d %8ld %12.5f\n", k, seq.order()[k] - ring_ids[0], seq.switch_frame()[k],
                  seq.switch_writhe()[k]);
  }
  if (!opt.quiet) {
    std::printf("\narm %d segments, %ld coordinates; rings of 16 segments, radius %.2f\n", segments,
                static_cast<long>(nq), R);
    std::printf(
        "min arm-ring distance over the motion %.4f m; max |writhe change| per frame %.4f;"
        " failed steps %d\n",
        min_dist, max_jump, failed);
  }
  if (!opt.frames_path.empty() && !motion.write_frames_csv(opt.frames_path)) {
    std::fprintf(stderr, "cannot write %s\n", opt.frames_path.c_str());
    return 1;
  }
  if (!opt.frames_path.empty() &&
      !topocoords_examples::write_frames_sidecar(
          opt.frames_path, topocoords_examples::sidecar_for(
                               motion, "through_rings", {"arm", "ring 0", "ring 1", "ring 2"},
                               {{0, 1}, {0, 2}, {0, 3}}, {false, true, true, true}))) {
    std::fprintf(stderr, "cannot write %s.json\n", opt.frames_path.c_str());
    return 1;
  }
  if (!opt.svg_path.empty()) {
    topocoords_examples::SvgOptions so;
    so.title = "through_rings: an arm through three rings (eq. (10), writhe targets raised to 1)";
    so.subtitle = "top view (x right, y up); the rings are seen edge-on";
    so.row_titles = {"topology control: LoopSequence"};
    so.chain_names = {"arm", "ring 0", "ring 1", "ring 2"};
    so.view << 1, 0, 0, 0, 1, 0, 0, 0, 1;
    const auto doc = topocoords_examples::svg_motions({&motion}, so);
    if (!doc.write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
  }
  std::printf(
      "RESULT through_rings rings=3 passed=%zu min_writhe_at_switch=%.4f penetrations=%d "
      "steps=%d\n",
      seq.passed(), min_switch, penetrations, frames);
  return 0;
}
