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
// 0.01 per coordinate and frame. Contact safety: the step's distance guard with its defaults on
// every arm-ring pair (margin 0.01 m; the arm and the rings are lines, radius 0) and every step
// certified on the forward kinematics (solve(q, points_at)).
//
// Measured from the recorded frames (examples/common/motion.hpp): contacts = frame pairs whose
// swept motion (points moving linearly between frames) cannot be certified to keep the arm off a
// ring (topocoords::swept_contact's lower bound <= 0), over the three arm-ring pairs (the rings
// do not move); min_distance = the certified minimum arm-ring distance over the motion. A run
// passes when all three rings are passed within 1000 frames; otherwise it stalls (the ring and
// its writhe are reported).
//
// Perturbations: the same scene with the rings moved at random (seeded: run k uses seed k):
// every centre by up to +-1 cm per axis, every radius by up to +-10 %, every ring's normal tilted
// by up to +-5 degrees about each of its two in-plane axes. The default run does 20 (a few
// seconds); --perturbations N does N (docs/examples.md: 200).
//   through_rings [--perturbations N] [--frames PATH] [--svg PATH] [--quiet]
// --frames and --svg show the shipped placement.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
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
namespace ex = topocoords_examples;
constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxFrames = 1000;

/// A closed polygon of `segments` segments (segments + 1 points, the last == the first) of
/// radius R about `centre`, in the plane normal to `normal`, oriented so that a line along
/// +normal through it has writhe +1.
Eigen::Matrix3Xd make_ring(const Eigen::Vector3d& centre, const Eigen::Vector3d& normal, double R,
                           int segments) {
  const Eigen::Vector3d n = normal.normalized();
  const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u);
  Eigen::Matrix3Xd P(3, segments + 1);
  for (int k = 0; k < segments; ++k) {
    const double a = 2 * kPi * k / segments;
    P.col(k) = centre + R * (std::cos(a) * u + std::sin(a) * v);
  }
  P.col(segments) = P.col(0);
  Eigen::Matrix3Xd line(3, 2);
  line.col(0) = centre - 100 * n;
  line.col(1) = centre + 100 * n;
  if (topocoords::writhe(line, P) < 0) P = P.rowwise().reverse().eval();
  return P;
}

/// One ring: centre, normal, radius.
struct RingPlacement {
  Eigen::Vector3d centre, normal;
  double radius;
};

/// The shipped rings: along a path bending left and up.
std::vector<RingPlacement> shipped_rings() {
  return {{{0.90, 0.0, 0.0}, {1, 0, 0}, 0.06},
          {{1.08, 0.018, 0.0}, {1, 0.15, 0}, 0.06},
          {{1.24, 0.048, 0.009}, {1, 0.48, 0.03}, 0.06}};
}

/// The shipped rings moved at random (seed): centres +-1 cm per axis, radii +-10 %, normals
/// tilted by up to +-5 degrees about each in-plane axis.
std::vector<RingPlacement> perturbed_rings(unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<RingPlacement> rings = shipped_rings();
  for (RingPlacement& r : rings) {
    for (int k = 0; k < 3; ++k) r.centre(k) += 0.01 * u(rng);
    r.radius *= 1 + 0.1 * u(rng);
    const Eigen::Vector3d n = r.normal.normalized(), a = n.unitOrthogonal(), b = n.cross(a);
    const double deg = kPi / 180;
    r.normal = Eigen::AngleAxisd(5 * deg * u(rng), a) * (Eigen::AngleAxisd(5 * deg * u(rng), b) * n);
  }
  return rings;
}

/// The arm on its sliding torso.
struct Arm {
  topocoords::KinematicTree<double> tree;
  topocoords::PointChain<double> chain;
  topocoords::KinematicState<double> ks;
  int segments = 8;
};

Arm make_arm() {
  Arm a;
  const int torso = a.tree.add_joint(topocoords::kRootLink, topocoords::JointType::Free,
                                     Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity(), "torso");
  const int tip = topocoords::add_serial_body<double>(a.tree, torso, Eigen::Vector3d::Zero(),
                                                      a.segments, topocoords::JointType::Gimbal,
                                                      0.1, "arm");
  a.chain = topocoords::point_path(a.tree, a.tree.find_link("arm0"), tip);
  return a;
}

/// What one run did.
struct Run {
  ex::Motion motion;                  // chain 0 = the arm, 1..3 = the rings
  std::size_t passed = 0;
  int steps = 0, not_solved = 0, shortened = 0, contacts = 0;
  double min_switch = 0, min_distance = 0;
  std::size_t stalled_ring = 0;       // the current ring when the run stopped (if not all passed)
  double stall_writhe = 0;            // its writhe then
  std::vector<long> switch_frames;
  std::vector<double> switch_writhe;
};

/// Drives the arm through `placement`'s rings; table: print a row every 20 frames and at the
/// switches.
Run run_rings(Arm& arm, const std::vector<RingPlacement>& placement, bool table) {
  std::vector<Eigen::Matrix3Xd> rings;
  for (const RingPlacement& r : placement) rings.push_back(make_ring(r.centre, r.normal, r.radius, 16));
  const Eigen::Index nq = arm.tree.num_coordinates();
  Step step(nq);
  step.settings().max_step = 0.01;
  step.settings().penetration_bound = 0.05;
  const int arm_id = step.add_chain(arm.chain.size());
  std::vector<int> ring_ids;
  for (const auto& P : rings) {
    ring_ids.push_back(step.add_constant_chain(P.cols()));
    step.add_guard_pair(arm_id, ring_ids.back());
  }
  topocoords::LoopSequenceSettings<double> ls;
  ls.rate = 0.015;
  ls.hold_weight = 1;
  topocoords::LoopSequence<Step> seq(step, arm_id, ring_ids, ls);
  // The forward kinematics as the step's certification callback (the rings stay as set).
  auto points_at = [&arm, arm_id](const Eigen::VectorXd& q_trial, std::vector<Eigen::Matrix3Xd>& points) {
    topocoords::forward_kinematics_into(arm.tree, q_trial, arm.ks);
    topocoords::chain_points_into(arm.ks, arm.chain, points[static_cast<std::size_t>(arm_id)]);
  };

  Eigen::VectorXd q = Eigen::VectorXd::Zero(nq);
  Eigen::Matrix3Xd P;
  Eigen::MatrixXd J;
  Run run;
  if (table) {
    std::printf("%6s %4s %7s %8s %8s %8s %9s %11s %6s %s\n", "frame", "ring", "target", "w_ring0",
                "w_ring1", "w_ring2", "min_dist", "guard rows", "scale", "status");
  }
  auto add_frame = [&]() {
    ex::Motion::Frame fr{P};
    fr.insert(fr.end(), rings.begin(), rings.end());
    run.motion.add_frame(std::move(fr));
  };
  int frames = 0;
  for (; frames < kMaxFrames && !seq.done(); ++frames) {
    topocoords::forward_kinematics_into(arm.tree, q, arm.ks);
    topocoords::chain_points_into(arm.ks, arm.chain, P);
    topocoords::chain_jacobian_into(arm.tree, arm.ks, arm.chain, J);
    step.set_chain(arm_id, P, J);
    for (std::size_t k = 0; k < rings.size(); ++k) step.set_chain_points(ring_ids[k], rings[k]);
    add_frame();
    seq.prepare();
    const Eigen::VectorXd& dq = step.solve(q, points_at);
    const auto& rep = step.report();
    if (rep.status != topocoords::StepStatus::Solved) ++run.not_solved;
    if (rep.step_scale < 1) ++run.shortened;
    const std::size_t current = seq.current();
    const double target = seq.target();
    const bool switched = seq.update(frames);
    if (table && (frames % 20 == 0 || switched)) {
      double dmin = 1e300;
      for (const auto& Rg : rings) dmin = std::min(dmin, topocoords::chain_distance(P, Rg));
      std::printf("%6d %4zu %7.3f %8.4f %8.4f %8.4f %9.4f %5ld/%-5ld %6.3f %s%s\n", frames, current,
                  target, seq.writhe(0), seq.writhe(1), seq.writhe(2), dmin,
                  static_cast<long>(rep.guard_rows), static_cast<long>(rep.active_guard),
                  rep.step_scale, topocoords::to_string(rep.status), switched ? "  <- passed" : "");
    }
    q += dq;
  }
  // The final pose as the last frame.
  topocoords::forward_kinematics_into(arm.tree, q, arm.ks);
  topocoords::chain_points_into(arm.ks, arm.chain, P);
  add_frame();

  const std::vector<std::pair<std::size_t, std::size_t>> pairs = {{0, 1}, {0, 2}, {0, 3}};
  run.steps = frames;
  run.passed = seq.passed();
  run.contacts = run.motion.count_contacts(pairs);
  run.min_distance = run.motion.min_swept_clearance(pairs);
  run.min_switch = seq.passed() > 0 ? 1e300 : 0;
  for (std::size_t k = 0; k < seq.passed(); ++k) {
    run.min_switch = std::min(run.min_switch, seq.switch_writhe()[k]);
    run.switch_frames.push_back(seq.switch_frame()[k]);
    run.switch_writhe.push_back(seq.switch_writhe()[k]);
  }
  if (!seq.done()) {
    run.stalled_ring = seq.current();
    run.stall_writhe = seq.writhe(seq.current());
  }
  return run;
}

}  // namespace

int main(int argc, char** argv) {
  long perturbations = 20;
  const auto opt = ex::parse_options(argc, argv,
                                     "[--perturbations N] [--frames PATH] [--svg PATH] [--quiet]",
                                     {{"--perturbations", &perturbations}});
  if (!opt.ok) return 2;
  if (opt.help) return 0;

  Arm arm = make_arm();
  const Run run = run_rings(arm, shipped_rings(), !opt.quiet);
  if (!opt.quiet) {
    std::printf("\n%6s %6s %8s %12s\n", "order", "ring", "frame", "writhe");
    for (std::size_t k = 0; k < run.passed; ++k)
      std::printf("%6zu %6zu %8ld %12.5f\n", k, k, run.switch_frames[k], run.switch_writhe[k]);
    std::printf("\narm %d segments, %ld coordinates; rings of 16 segments, radius 0.06 m\n",
                arm.segments, static_cast<long>(arm.tree.num_coordinates()));
    std::printf("shipped placement: %d steps, %d not Solved, %d shortened by the certification; "
                "swept contacts %d; min arm-ring distance (swept, certified) %.4f m\n",
                run.steps, run.not_solved, run.shortened, run.contacts, run.min_distance);
  }

  // ---- the perturbation sweep ----
  int sweep_contacts = 0, contact_runs = 0, passed_runs = 0, stalls = 0;
  long sweep_steps = 0, max_steps = 0, sweep_shortened = 0;
  double sweep_min = std::numeric_limits<double>::infinity(), sweep_min_switch = 1e300;
  if (!opt.quiet && perturbations > 0)
    std::printf("\nperturbations (centres +-1 cm, radii +-10 %%, normals +-5 deg; seed = run):\n");
  for (long k = 0; k < perturbations; ++k) {
    const Run r = run_rings(arm, perturbed_rings(static_cast<unsigned>(k)), false);
    sweep_contacts += r.contacts;
    if (r.contacts > 0) ++contact_runs;
    sweep_steps += r.steps;
    max_steps = std::max<long>(max_steps, r.steps);
    sweep_shortened += r.shortened;
    sweep_min = std::min(sweep_min, r.min_distance);
    if (r.passed == 3) {
      ++passed_runs;
      sweep_min_switch = std::min(sweep_min_switch, r.min_switch);
    } else {
      ++stalls;
    }
    if (!opt.quiet && (r.passed != 3 || r.contacts > 0))
      std::printf("  run %3ld: passed %zu rings, stalled at ring %zu (writhe %.3f) after %d steps, "
                  "%d contacts, min distance %.4f m\n",
                  k, r.passed, r.stalled_ring, r.stall_writhe, r.steps, r.contacts, r.min_distance);
  }
  const double passed_pct = perturbations > 0 ? 100.0 * passed_runs / static_cast<double>(perturbations) : 100.0;
  if (!opt.quiet && perturbations > 0)
    std::printf("  %ld runs: contacts %d (in %d runs), passed %d (%.1f %%), stalls %d; min arm-ring "
                "distance %.4f m; min writhe at a switch %.4f; steps mean %.0f, max %ld; %ld steps "
                "shortened by the certification\n",
                perturbations, sweep_contacts, contact_runs, passed_runs, passed_pct, stalls,
                sweep_min, perturbations > 0 && passed_runs > 0 ? sweep_min_switch : 0.0,
                static_cast<double>(sweep_steps) / static_cast<double>(perturbations), max_steps,
                sweep_shortened);

  if (!opt.frames_path.empty() &&
      !ex::write_motion(opt.frames_path, run.motion,
                        ex::sidecar_for(run.motion, "through_rings", {"arm", "ring 0", "ring 1", "ring 2"},
                                        {{0, 1}, {0, 2}, {0, 3}}, {false, true, true, true})))
    return 1;
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title = "through_rings: an arm through three rings (eq. (10), writhe targets raised to 1)";
    so.subtitle = "oblique view: turned 40 degrees about z, seen 25 degrees from above (the rings' faces show)";
    so.row_titles = {"topology control: LoopSequence"};
    so.chain_names = {"arm", "ring 0", "ring 1", "ring 2"};
    // the front view (x right, z up, -y towards the viewer) after turning the scene about z
    // and tilting it towards the viewer: the arm along x and the rings' faces both visible
    const Eigen::Matrix3d front = (Eigen::Matrix3d() << 1, 0, 0, 0, 0, 1, 0, -1, 0).finished();
    so.view = front * Eigen::AngleAxisd(0.44, Eigen::Vector3d::UnitX()).toRotationMatrix() *
              Eigen::AngleAxisd(-0.70, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const auto doc = ex::svg_motions({&run.motion}, so);
    if (!doc.write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
  }
  const bool ok = run.passed == 3 && run.contacts == 0 && sweep_contacts == 0 && passed_pct >= 95;
  std::printf("RESULT through_rings rings=3 passed=%zu min_writhe_at_switch=%.4f contacts=%d "
              "min_distance=%.4f steps=%d perturbations=%ld perturbed_passed=%d "
              "perturbed_contacts=%d perturbed_min_distance=%.4f stalls=%d\n",
              run.passed, run.min_switch, run.contacts, run.min_distance, run.steps, perturbations,
              passed_runs, sweep_contacts, perturbations > 0 ? sweep_min : run.min_distance, stalls);
  return ok ? 0 : 1;
}
