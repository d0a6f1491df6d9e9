// examples/planner_baseline.cpp — topology-space synthesis against a sampling planner: OMPL's
// RRT-Connect in joint space on the same scenes, through the same keyframes (Ho & Komura 2009,
// section 7 and Fig. 13c: their topology-space synthesis took < 2 s where a global planner took
// > 1000 s, on a Pentium IV). Built only when OMPL is found (TOPOCOORDS_WITH_OMPL; Debian:
// libompl-dev).
//
//   planner_baseline                      the full protocol: 10 seeds, a 120 s cap each
//   planner_baseline --seeds N --cap S    N seeds (1 .. N), a cap of S seconds per seed
//                                         (CI: --seeds 2 --cap 5)
//   planner_baseline --resolution-mrad R  the collision-checked motion resolution, R mrad
//                                         (default 10: 0.01 rad, Euclidean in the planned
//                                         coordinates)
//   planner_baseline --quiet              only the RESULT lines
//
// Scenes (one PlannerScene each; a new scene is one more entry of make_scenes()):
//   crossing_arms  examples/common/crossing_arms_scene.hpp: 12 coordinates (two arms), all
//                  planned; keyframes A -> B (left forearm over the right -> the reverse): 1 query.
//   chair          examples/common/chair_scene.hpp, chair_motion.hpp: the humanoid (42
//                  coordinates), the 16 arm coordinates planned (trunk and legs frozen at the
//                  keyframes' values, as the topology motion's step limits freeze them); the
//                  rest pose and the five authored re-holds: 5 queries.
//   piggyback      examples/common/piggyback_scene.hpp: two humanoids (84 coordinates), the 44
//                  that move in the example planned (both characters' arms, the rider's legs;
//                  trunks, heads, the carrier's legs and the toes frozen at 0); the rest pose and
//                  the four authored keyframes (piggy_keyframes): 4 queries; 48 contact pairs,
//                  the tangle pairs the five hold pairs (piggy_hold_pairs).
//   full_nelson    examples/common/full_nelson_scene.hpp without the captured partner: the
//                  defender frozen at its pose of clip frame 70 (the example's full hold), the
//                  rest pose and the example's five holds authored against that pose
//                  (full_nelson_keyframes: writhe targets, guard margin 0.04 m), a hold that is
//                  not Reached dropped (K4 "both hook deeper": Unreachable, AL-DL w +0.427 for
//                  +0.50); the attacker's 16 arm coordinates planned; 4 queries; 10 contact
//                  pairs, the tangle pairs the six tracked arm / defender-path pairs. Its topology
//                  synthesis is the example's loop (full_nelson_topology) with the defender
//                  constant.
//
// RRT-Connect (OMPL defaults but for what is stated): a RealVectorStateSpace of the planned
// coordinates, bounds = their joint limits; a state is valid when it is inside the limits and
// every contact pair the scene names keeps its capsules apart on the forward kinematics
// (topocoords::chain_distance of the two chains > r_a + r_b); edges are checked by OMPL's
// DiscreteMotionValidator at the stated resolution (setLongestValidSegmentFraction(R /
// maximum extent): states at most R apart, Euclidean); the range is OMPL's default (0.2 x the
// maximum extent). One planning query per consecutive keyframe pair; a seed is one run of all
// queries of a scene (ompl::RNG::setSeed(seed) first), within the cap for the whole seed; no
// path simplification. rrt_solved = seeds that solved every query within the cap; rrt_median_ms
// = the median over the solved seeds of the total planning time (planner setup and solve of
// every query).
//
// Measured on each solved path, never from the planner: the path drawn at the resolution
// (joint-space linear interpolation, states at most R apart) and checked with the library's
// swept check (topocoords::swept_contact through Motion::count_contacts: a frame pair whose
// linear point motion cannot be certified to keep a pair's capsules apart is a contact); the
// tangle: for each tangle pair the scene names, the writhe along the path against the interval
// its two keyframes span, excursion = the largest distance outside it (0: the writhe never
// leaves the keyframes' range), the same measure on the topology motion; "preserved" =
// excursion <= 0.1 on every query and pair. The midpoint writhe of the scene's first tangle pair
// in each query is printed for both. topology_ms = the scene's topology-space synthesis of the
// same keyframes (the example's motion, recording included), median of 5, in this binary;
// ratio = rrt_median_ms / topology_ms.
//
// What each method guarantees: RRT-Connect returns a path whose states at the resolution are
// collision-free and inside the limits (between them: unchecked, hence the swept check) and
// knows nothing of the tangle; the topology-space motion follows the keyframes' topology
// coordinates, contact-free by the step's distance guard (every step certified on the forward
// kinematics).
//
// Last lines, one per scene: RESULT planner_baseline scene=.. rrt_solved=k/N rrt_median_ms=..
//   topology_ms=.. ratio=.. queries=.. rrt_contacts=.. tangle_preserved=k/solved
//   rrt_excursion=.. topology_excursion=.. seeds=N cap_s=S resolution_rad=..
// (rrt_median_ms and ratio "none" when no seed solved.)
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include <ompl/base/DiscreteMotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include "common/chair_motion.hpp"
#include "common/chair_scene.hpp"
#include "common/crossing_arms_scene.hpp"
#include "common/full_nelson_scene.hpp"
#include "common/motion.hpp"
#include "common/piggyback_scene.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/writhe.hpp"

namespace {

namespace ex = topocoords_examples;
namespace ob = ompl::base;
namespace og = ompl::geometric;
using VecX = Eigen::VectorXd;
using Pairs = std::vector<std::pair<std::size_t, std::size_t>>;
using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// The topology-space motion of a scene: its frames and, for each frame f, the query (keyframe
/// pair) of the motion from frame f - 1 to f (frame 0: 0).
struct TopologyOutput {
  ex::Motion motion;
  std::vector<int> query;
};

/// One scene of the comparison: everything the planner and the measurements need.
struct PlannerScene {
  std::string name;
  Eigen::Index nq = 0;
  VecX lower, upper;                 // joint limits, nq each
  std::vector<Eigen::Index> moving;  // the planned coordinates; the others stay at the keyframe's
  std::vector<VecX> keyframes;       // nq each; one query per consecutive pair
  /// The scene's chains at q (every chain the contact and tangle pairs name).
  std::function<std::vector<Eigen::Matrix3Xd>(const VecX&)> points;
  std::vector<double> radii;  // one capsule radius per chain
  Pairs contact_pairs;        // validity: these pairs' capsules never touch
  Pairs tangle_pairs;         // the pairs whose writhe the tangle measure follows
  std::pair<std::size_t, std::size_t> main_pair;  // the pair whose midpoint writhe is printed
  std::vector<std::string> chain_names;
  std::string setup;  // how the keyframes were made (printed)
  /// Runs the scene's topology-space motion through the keyframes; returns its wall time in ms
  /// and, when out is not null, the motion.
  std::function<double(TopologyOutput*)> topology_synthesis;
};

PlannerScene crossing_arms_scene() {
  auto body = std::make_shared<ex::CrossingArmsBody>(ex::make_crossing_arms_body());
  PlannerScene s;
  s.name = "crossing_arms";
  s.nq = body->tree.num_coordinates();
  s.lower = body->tree.lower_limits();
  s.upper = body->tree.upper_limits();
  for (Eigen::Index i = 0; i < s.nq; ++i) s.moving.push_back(i);
  s.keyframes = {ex::crossing_arms_keyframe_a(), ex::crossing_arms_keyframe_b()};
  s.setup = "keyframes A, B as crossing_arms";
  s.points = [body](const VecX& q) { return body->points(q); };
  s.radii = ex::kCrossingArmsRadii;
  s.contact_pairs = ex::kCrossingArmsPairs;
  s.tangle_pairs = {{0, 1}};
  s.main_pair = {0, 1};
  s.chain_names = {"left arm", "right arm", "torso"};
  const VecX qA = s.keyframes[0], qB = s.keyframes[1];
  s.topology_synthesis = [body, qA, qB](TopologyOutput* out) {
    const auto t0 = Clock::now();
    ex::CrossingArmsTopologyRun run = ex::run_crossing_arms_topology(*body, qA, qB, true);
    const double ms = ms_since(t0);
    if (out != nullptr) {
      out->motion = std::move(run.motion);
      out->query.assign(out->motion.frames(), 0);
    }
    return ms;
  };
  return s;
}

PlannerScene chair_scene() {
  auto body = std::make_shared<ex::ChairBody>(ex::make_chair());
  PlannerScene s;
  s.name = "chair";
  s.nq = body->nq();
  s.lower = body->tree.lower_limits();
  s.upper = body->tree.upper_limits();
  // The arms: ChairStep freezes every coordinate before the left clavicle and from the left hip.
  for (Eigen::Index i = body->coordinate("l_clavicle", 0); i < body->coordinate("l_hip", 0); ++i)
    s.moving.push_back(i);
  const ex::ChairKeyframes authored = ex::author_chair_keyframes(*body);
  s.keyframes = authored.q;
  s.setup = "rest pose + 5 keyframes authored as chair (make_keyframe), " +
            std::to_string(authored.reached) + "/5 Reached";
  s.points = [body](const VecX& q) { return body->points(q); };
  s.radii = ex::chair_radii(body->num_pipes());
  s.contact_pairs = ex::chair_pairs(body->num_pipes());
  s.tangle_pairs.assign(s.contact_pairs.begin() + 3, s.contact_pairs.end());  // arm-pipe
  s.main_pair = {0, 3 + static_cast<std::size_t>(ex::kChairRailTop)};         // left arm, top rail
  s.chain_names = body->names;
  const std::vector<VecX> keys = s.keyframes;
  const Pairs pairs = s.contact_pairs;
  s.topology_synthesis = [body, keys, pairs](TopologyOutput* out) {
    const auto t0 = Clock::now();
    ex::ChairTopologyRun run = ex::run_chair_topology(*body, keys, pairs);
    const double ms = ms_since(t0);
    if (out != nullptr) {
      out->motion = std::move(run.motion);
      out->query = std::move(run.segment);
    }
    return ms;
  };
  return s;
}

PlannerScene piggyback_scene() {
  auto scene = std::make_shared<ex::PiggyScene>();
  PlannerScene s;
  s.name = "piggyback";
  s.nq = scene->nq();
  s.lower = scene->lower_limits();
  s.upper = scene->upper_limits();
  s.moving = scene->moving_coordinates();  // 46: both characters' arms, the rider's legs
  const ex::PiggyKeys authored = ex::piggy_keyframes(*scene);
  s.keyframes = authored.q;
  s.setup =
      "rest pose + 4 keyframes authored as piggyback (make_keyframe, one character at a time), " +
      std::to_string(authored.reached) + "/4 Reached";
  s.points = [scene](const VecX& q) { return scene->points(q); };
  s.radii = ex::piggy_radii();
  s.contact_pairs = ex::piggy_pairs();
  s.tangle_pairs = ex::piggy_hold_pairs();
  s.main_pair = {ex::kCarrierLeftArm, ex::kRiderLeftThigh};
  s.chain_names = ex::piggy_chain_names();
  const std::vector<VecX> keys = s.keyframes;
  s.topology_synthesis = [scene, keys](TopologyOutput* out) {
    const auto t0 = Clock::now();
    ex::PiggyTopology run = ex::piggy_topology(*scene, keys);
    const double ms = ms_since(t0);
    if (out != nullptr) {
      out->motion = std::move(run.motion);
      out->query = std::move(run.segment);
    }
    return ms;
  };
  return s;
}

/// The clip frame of the frozen defender: the full hold (K2 of the example, clip frame 70).
constexpr Eigen::Index kNelsonFrozenFrame = 70;

/// full_nelson without the captured partner: the defender frozen at its pose of clip frame 70
/// (the example's full hold), every keyframe authored against it (the example's holds), the
/// attacker's 16 arm coordinates planned. Empty name if the clip cannot be read.
PlannerScene full_nelson_scene() {
  PlannerScene s;
  ex::FullNelsonPartner partner;
  std::string error;
  if (!partner.load(std::string(TOPOCOORDS_EXAMPLES_DATA_DIR) + "/cmu_002_05_excerpt.bvh", error) ||
      partner.frames() <= kNelsonFrozenFrame) {
    std::fprintf(stderr, "planner_baseline: full_nelson: %s\n",
                 error.empty() ? "clip too short" : error.c_str());
    return s;
  }
  const std::vector<Eigen::Matrix3Xd> frozen = partner.chains(kNelsonFrozenFrame);
  const ex::NelsonPartnerAt partner_at = [frozen](double) { return frozen; };
  auto body = std::make_shared<ex::FullNelsonBody>(frozen);
  s.name = "full_nelson";
  s.nq = body->nq();
  s.lower = body->tree.lower_limits();
  s.upper = body->tree.upper_limits();
  // The arms: FullNelsonStep freezes every coordinate before the left clavicle and from the left
  // hip.
  for (Eigen::Index i = body->coordinate("l_clavicle", 0); i < body->coordinate("l_hip", 0); ++i)
    s.moving.push_back(i);
  const ex::NelsonKeys authored = ex::full_nelson_keyframes(*body, partner_at);
  const std::vector<ex::NelsonHold> holds = ex::full_nelson_holds();
  // A hold the frozen pose does not let make_keyframe reach is dropped (its query with it): the
  // keyframes are the rest pose and the Reached holds.
  std::string missed;
  s.keyframes = {authored.q[0]};
  for (std::size_t k = 0; k < authored.authored.size(); ++k) {
    const auto& a = authored.authored[k];
    if (a.status == topocoords::KeyframeStatus::Reached) {
      s.keyframes.push_back(authored.q[k + 1]);
      continue;
    }
    char one[160];
    std::snprintf(
        one, sizeof one,
        "; K%zu %s dropped: %s, max error %.2f bars (target %zu: w %+.3f for %+.2f)", k + 1,
        holds[k].name, topocoords::to_string(a.status), a.max_error,
        static_cast<std::size_t>(a.worst_target),
        a.worst_target >= 0 ? a.reached[static_cast<std::size_t>(a.worst_target)].writhe : 0.0,
        a.worst_target >= 0 ? holds[k].targets[static_cast<std::size_t>(a.worst_target)].second
                            : 0.0);
    missed += one;
  }
  s.setup =
      "defender frozen at clip frame 70; rest pose + the 5 holds authored as full_nelson against "
      "it "
      "(make_keyframe), " +
      std::to_string(authored.reached) + "/5 Reached" + missed;
  body->set_partner(frozen);
  s.points = [body](const VecX& q) { return body->points(q); };
  s.radii = ex::full_nelson_radii();
  s.contact_pairs = ex::full_nelson_pairs();
  s.tangle_pairs = ex::full_nelson_tracked();
  s.main_pair = {0, 3};  // attacker left arm, defender head-left hand
  s.chain_names = body->names;
  const std::vector<VecX> keys = s.keyframes;
  s.topology_synthesis = [body, partner_at, keys](TopologyOutput* out) {
    const auto t0 = Clock::now();
    ex::NelsonTopology run = ex::full_nelson_topology(*body, partner_at, keys);
    const double ms = ms_since(t0);
    if (out != nullptr) {
      out->motion = std::move(run.motion);
      out->query = std::move(run.segment);
    }
    return ms;
  };
  return s;
}

/// The scenes of the comparison (full_nelson left out if its clip cannot be read).
std::vector<PlannerScene> make_scenes() {
  std::vector<PlannerScene> scenes;
  scenes.push_back(crossing_arms_scene());
  scenes.push_back(chair_scene());
  scenes.push_back(piggyback_scene());
  PlannerScene fn = full_nelson_scene();
  if (!fn.name.empty()) scenes.push_back(std::move(fn));
  return scenes;
}

/// Validity of a full q: inside the limits (the planned coordinates; the frozen ones are the
/// keyframes') and no contact pair's capsules touching.
bool valid_q(const PlannerScene& s, const VecX& q) {
  for (Eigen::Index i : s.moving)
    if (!(q(i) >= s.lower(i) && q(i) <= s.upper(i))) return false;
  const auto P = s.points(q);
  for (const auto& p : s.contact_pairs) {
    const double r = s.radii[p.first] + s.radii[p.second];
    if (topocoords::chain_box_distance(P[p.first], P[p.second]) > r) continue;
    if (!(topocoords::chain_distance(P[p.first], P[p.second]) > r)) return false;  // NaN: invalid
  }
  return true;
}

struct QueryResult {
  bool solved = false;
  double ms = 0;
  std::vector<VecX> waypoints;  // full q, start to goal
};

/// One RRT-Connect query from qa to qb (the frozen coordinates at qa's values) within `seconds`.
QueryResult plan_query(const PlannerScene& s, const VecX& qa, const VecX& qb, double seconds,
                       double resolution, long& checks, double& range) {
  const auto t0 = Clock::now();
  const auto dim = static_cast<unsigned>(s.moving.size());
  auto space = std::make_shared<ob::RealVectorStateSpace>(dim);
  ob::RealVectorBounds bounds(dim);
  for (unsigned i = 0; i < dim; ++i) {
    bounds.setLow(i, s.lower(s.moving[i]));
    bounds.setHigh(i, s.upper(s.moving[i]));
  }
  space->setBounds(bounds);
  space->setLongestValidSegmentFraction(resolution / space->getMaximumExtent());
  auto si = std::make_shared<ob::SpaceInformation>(space);
  auto q = std::make_shared<VecX>(qa);
  si->setStateValidityChecker([&s, &checks, q, dim](const ob::State* state) {
    const double* x = state->as<ob::RealVectorStateSpace::StateType>()->values;
    for (unsigned i = 0; i < dim; ++i) (*q)(s.moving[i]) = x[i];
    ++checks;
    return valid_q(s, *q);
  });
  si->setMotionValidator(std::make_shared<ob::DiscreteMotionValidator>(si));
  si->setup();
  ob::ScopedState<ob::RealVectorStateSpace> start(space), goal(space);
  for (unsigned i = 0; i < dim; ++i) {
    start[i] = qa(s.moving[i]);
    goal[i] = qb(s.moving[i]);
  }
  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  pdef->setStartAndGoalStates(start, goal);
  auto planner = std::make_shared<og::RRTConnect>(si);
  planner->setProblemDefinition(pdef);
  planner->setup();
  range = planner->getRange();
  const ob::PlannerStatus status = planner->solve(ob::timedPlannerTerminationCondition(seconds));
  QueryResult r;
  r.ms = ms_since(t0);
  r.solved = status == ob::PlannerStatus::EXACT_SOLUTION;
  if (r.solved) {
    const auto& path = *pdef->getSolutionPath()->as<og::PathGeometric>();
    for (std::size_t k = 0; k < path.getStateCount(); ++k) {
      const double* x = path.getState(static_cast<unsigned>(k))
                            ->as<ob::RealVectorStateSpace::StateType>()
                            ->values;
      VecX w = qa;
      for (unsigned i = 0; i < dim; ++i) w(s.moving[i]) = x[i];
      r.waypoints.push_back(w);
    }
  }
  return r;
}

/// A path drawn for the checks: joint-space linear interpolation of the waypoints, frames at
/// most `resolution` apart (Euclidean in the planned coordinates), the query of each frame.
struct DrawnPath {
  ex::Motion motion;
  std::vector<int> query;
  double length = 0;  // rad, Euclidean in the planned coordinates
};

void draw_query(const PlannerScene& s, const std::vector<VecX>& w, int query, double resolution,
                DrawnPath& out) {
  if (out.motion.frames() == 0) {
    out.motion.add_frame(s.points(w.front()));
    out.query.push_back(0);
  }
  for (std::size_t k = 0; k + 1 < w.size(); ++k) {
    double d2 = 0;
    for (Eigen::Index i : s.moving) d2 += (w[k + 1](i) - w[k](i)) * (w[k + 1](i) - w[k](i));
    const double d = std::sqrt(d2);
    out.length += d;
    const int n = std::max(1, static_cast<int>(std::ceil(d / resolution)));
    for (int j = 1; j <= n; ++j) {
      const double t = static_cast<double>(j) / n;
      out.motion.add_frame(s.points(w[k] + t * (w[k + 1] - w[k])));
      out.query.push_back(query);
    }
  }
}

/// The tangle measure of a motion: the largest distance of a tangle pair's writhe outside the
/// interval of its query's two keyframes; the total variation of the tangle pairs' writhes
/// (sum over frames and pairs of |w(f) - w(f - 1)|; the keyframes' own changes are its floor);
/// the main pair's writhe at each query's middle frame.
struct Tangle {
  double excursion = 0, variation = 0;
  std::size_t worst = 0, worst_query = 0;  // the tangle pair and query of the largest excursion
  std::vector<double> mid_w;
};

Tangle tangle(const PlannerScene& s, const ex::Motion& m, const std::vector<int>& query) {
  const std::size_t nk = s.keyframes.size();
  std::vector<std::vector<double>> kw(nk);
  for (std::size_t k = 0; k < nk; ++k) {
    const auto P = s.points(s.keyframes[k]);
    for (const auto& p : s.tangle_pairs)
      kw[k].push_back(topocoords::writhe(P[p.first], P[p.second]));
  }
  Tangle t;
  t.mid_w.assign(nk - 1, std::numeric_limits<double>::quiet_NaN());
  std::vector<std::size_t> first(nk - 1, m.frames()), last(nk - 1, 0);
  std::vector<double> prev(s.tangle_pairs.size());
  for (std::size_t f = 0; f < m.frames(); ++f) {
    const auto q = static_cast<std::size_t>(query[f]);
    first[q] = std::min(first[q], f);
    last[q] = std::max(last[q], f);
    for (std::size_t p = 0; p < s.tangle_pairs.size(); ++p) {
      const auto& pr = s.tangle_pairs[p];
      const double w = topocoords::writhe(m.chain(f, pr.first), m.chain(f, pr.second));
      const double lo = std::min(kw[q][p], kw[q + 1][p]), hi = std::max(kw[q][p], kw[q + 1][p]);
      const double out = w < lo ? lo - w : w > hi ? w - hi : 0.0;
      const double e = out != out ? 1.0 : out;
      if (e > t.excursion) t.excursion = e, t.worst = p, t.worst_query = q;
      if (f > 0) t.variation += std::abs(w - prev[p]);
      prev[p] = w;
    }
  }
  const auto& p0 = s.main_pair;
  for (std::size_t q = 0; q + 1 < nk; ++q)
    if (first[q] <= last[q]) {
      const std::size_t f = (first[q] + last[q]) / 2;
      t.mid_w[q] = topocoords::writhe(m.chain(f, p0.first), m.chain(f, p0.second));
    }
  return t;
}

constexpr double kTanglePreserved = 0.1;
/// The frozen coordinates of consecutive keyframes must agree to this (rad): the planner keeps
/// the start keyframe's.
constexpr double kFrozenTolerance = 1e-9;

struct SeedResult {
  long seed = 0;
  bool solved = false;
  double ms = 0;
  int solved_queries = 0;
  std::vector<double> query_ms;  // per query attempted
  long checks = 0;
  std::size_t waypoints = 0, frames = 0;
  double length = 0;
  int contacts = 0;
  double min_clearance = 0;
  Tangle tangle;
};

struct SceneResult {
  std::vector<SeedResult> seeds;
  double topology_ms = 0;
  int topology_contacts = 0;
  double topology_min_clearance = 0;
  Tangle topology_tangle;
  double keyframe_variation = 0;  // the floor of Tangle::variation: the keyframes' own changes
  std::size_t topology_frames = 0;
  double range = 0, max_frozen_gap = 0;
  bool keyframes_valid = true;
};

double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

SceneResult run_scene(const PlannerScene& s, long seeds, double cap_s, double resolution,
                      bool quiet) {
  SceneResult res;
  for (const VecX& k : s.keyframes) res.keyframes_valid = res.keyframes_valid && valid_q(s, k);
  for (std::size_t k = 0; k + 1 < s.keyframes.size(); ++k) {
    VecX frozen = s.keyframes[k + 1] - s.keyframes[k];
    for (Eigen::Index i : s.moving) frozen(i) = 0;
    res.max_frozen_gap = std::max(res.max_frozen_gap, frozen.cwiseAbs().maxCoeff());
    const auto P0 = s.points(s.keyframes[k]), P1 = s.points(s.keyframes[k + 1]);
    for (const auto& p : s.tangle_pairs)
      res.keyframe_variation += std::abs(topocoords::writhe(P1[p.first], P1[p.second]) -
                                         topocoords::writhe(P0[p.first], P0[p.second]));
  }
  // The topology-space synthesis: median of 5, the last run's motion measured.
  std::vector<double> ms;
  TopologyOutput topo;
  for (int r = 0; r < 5; ++r) ms.push_back(s.topology_synthesis(r == 4 ? &topo : nullptr));
  res.topology_ms = median(ms);
  res.topology_contacts = topo.motion.count_contacts(s.contact_pairs, s.radii);
  res.topology_min_clearance = topo.motion.min_swept_clearance(s.contact_pairs, s.radii);
  res.topology_tangle = tangle(s, topo.motion, topo.query);
  res.topology_frames = topo.motion.frames();

  for (long seed = 1; seed <= seeds; ++seed) {
    ompl::RNG::setSeed(static_cast<std::uint_fast32_t>(seed));
    SeedResult sr;
    sr.seed = seed;
    std::vector<std::vector<VecX>> paths;
    bool all = true;
    for (std::size_t k = 0; k + 1 < s.keyframes.size() && all; ++k) {
      const double left_s = cap_s - sr.ms / 1000;
      if (left_s <= 0) {
        all = false;
        break;
      }
      const QueryResult q = plan_query(s, s.keyframes[k], s.keyframes[k + 1], left_s, resolution,
                                       sr.checks, res.range);
      sr.ms += q.ms;
      sr.query_ms.push_back(q.ms);
      all = q.solved && sr.ms <= cap_s * 1000;
      if (q.solved) {
        ++sr.solved_queries;
        paths.push_back(q.waypoints);
      }
    }
    sr.solved = all;
    if (all) {
      DrawnPath d;
      for (std::size_t k = 0; k < paths.size(); ++k) {
        sr.waypoints += paths[k].size();
        draw_query(s, paths[k], static_cast<int>(k), resolution, d);
      }
      sr.frames = d.motion.frames();
      sr.length = d.length;
      sr.contacts = d.motion.count_contacts(s.contact_pairs, s.radii);
      sr.min_clearance = d.motion.min_swept_clearance(s.contact_pairs, s.radii);
      sr.tangle = tangle(s, d.motion, d.query);
    }
    if (!quiet) {
      std::printf("  %-14s seed %2ld: %s %d/%zu queries, %9.1f ms, %8ld validity checks",
                  s.name.c_str(), seed, sr.solved ? "solved" : "FAILED", sr.solved_queries,
                  s.keyframes.size() - 1, sr.ms, sr.checks);
      if (sr.solved)
        std::printf(
            ", %3zu waypoints, %6.2f rad, %6zu frames drawn, %d swept contacts (min clearance "
            "%+.4f m), "
            "tangle excursion %.3f (%s / %s, query %zu)",
            sr.waypoints, sr.length, sr.frames, sr.contacts, sr.min_clearance, sr.tangle.excursion,
            s.chain_names[s.tangle_pairs[sr.tangle.worst].first].c_str(),
            s.chain_names[s.tangle_pairs[sr.tangle.worst].second].c_str(),
            sr.tangle.worst_query + 1);
      std::printf("; ms per query:");
      for (double t : sr.query_ms) std::printf(" %.1f", t);
      std::printf("\n");
      std::fflush(stdout);
    }
    res.seeds.push_back(sr);
  }
  return res;
}

}  // namespace

int main(int argc, char** argv) {
  long seeds = 10, cap = 120, resolution_mrad = 10;
  const ex::Options opt = ex::parse_options(
      argc, argv, "[--seeds N] [--cap SECONDS] [--resolution-mrad R] [--quiet]",
      {{"--seeds", &seeds}, {"--cap", &cap}, {"--resolution-mrad", &resolution_mrad}});
  if (opt.help) return 0;
  if (!opt.ok) return 2;
  if (seeds < 1 || cap < 1 || resolution_mrad < 1) {
    std::fprintf(stderr, "--seeds, --cap and --resolution-mrad must be at least 1\n");
    return 2;
  }
  if (!opt.frames_path.empty() || !opt.svg_path.empty())
    std::fprintf(stderr, "planner_baseline writes no frames or SVG; --frames / --svg ignored\n");
  ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
  const double resolution = static_cast<double>(resolution_mrad) / 1000;
  const double cap_s = static_cast<double>(cap);

  const std::vector<PlannerScene> scenes = make_scenes();
  if (!opt.quiet)
    std::printf(
        "planner_baseline: OMPL RRT-Connect in joint space vs topology-space synthesis, the same "
        "keyframes (Ho & Komura 2009, Fig. 13c: < 2 s vs > 1000 s)\n"
        "%ld seeds, a %ld s cap per seed (all queries of a scene), motion resolution %.3f rad, no "
        "path simplification\n\n",
        seeds, cap, resolution);
  std::vector<SceneResult> results;
  for (const PlannerScene& s : scenes)
    results.push_back(run_scene(s, seeds, cap_s, resolution, opt.quiet));

  bool ok = true;
  std::vector<std::string> lines;
  if (!opt.quiet) {
    std::printf(
        "\nscene          planned/nq queries solved  rrt median ms (min .. max)      topology ms   "
        " ratio  "
        "rrt contacts  tangle excursion rrt (max) / topology  preserved\n");
  }
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const PlannerScene& s = scenes[i];
    const SceneResult& r = results[i];
    std::vector<double> ms, exc;
    int contacts = 0, preserved = 0;
    for (const SeedResult& sr : r.seeds)
      if (sr.solved) {
        ms.push_back(sr.ms);
        exc.push_back(sr.tangle.excursion);
        contacts += sr.contacts;
        if (sr.tangle.excursion <= kTanglePreserved) ++preserved;
      }
    const int solved = static_cast<int>(ms.size());
    const double med = median(ms);
    const double ratio = med / r.topology_ms;
    const std::size_t queries = s.keyframes.size() - 1;
    char med_s[32] = "none", ratio_s[32] = "none", exc_s[32] = "none";
    if (solved > 0) {
      std::snprintf(med_s, sizeof med_s, "%.1f", med);
      std::snprintf(ratio_s, sizeof ratio_s, "%.3g", ratio);
      std::snprintf(exc_s, sizeof exc_s, "%.3f", *std::max_element(exc.begin(), exc.end()));
    }
    if (!opt.quiet) {
      const double lo = solved > 0 ? *std::min_element(ms.begin(), ms.end()) : 0;
      const double hi = solved > 0 ? *std::max_element(ms.begin(), ms.end()) : 0;
      std::printf(
          "%-14s %4zu/%-4ld %7zu %3d/%-3ld %10s (%9.1f .. %9.1f) %12.1f %8s  %12d  %14s / %-8.3f  "
          "%9d/%d\n",
          s.name.c_str(), s.moving.size(), static_cast<long>(s.nq), queries, solved, seeds, med_s,
          lo, hi, r.topology_ms, ratio_s, contacts, exc_s, r.topology_tangle.excursion, preserved,
          solved);
    }
    ok =
        ok && r.keyframes_valid && r.topology_contacts == 0 && r.max_frozen_gap <= kFrozenTolerance;
    char line[512];
    std::snprintf(line, sizeof line,
                  "RESULT planner_baseline scene=%s rrt_solved=%d/%ld rrt_median_ms=%s "
                  "topology_ms=%.1f ratio=%s "
                  "queries=%zu rrt_contacts=%d tangle_preserved=%d/%d rrt_excursion=%s "
                  "topology_excursion=%.3f "
                  "seeds=%ld cap_s=%ld resolution_rad=%.3f",
                  s.name.c_str(), solved, seeds, med_s, r.topology_ms, ratio_s, queries, contacts,
                  preserved, solved, exc_s, r.topology_tangle.excursion, seeds, cap, resolution);
    lines.push_back(line);
  }
  if (!opt.quiet) {
    std::printf(
        "\nper scene: RRT-Connect range (OMPL default, 0.2 x maximum extent), keyframes, the "
        "topology motion\n");
    for (std::size_t i = 0; i < scenes.size(); ++i) {
      const PlannerScene& s = scenes[i];
      const SceneResult& r = results[i];
      std::printf(
          "  %-14s range %.3f rad; keyframes %s (limits, %zu contact pairs); frozen coordinates "
          "equal "
          "across keyframes to %.1e rad: %s\n",
          s.name.c_str(), r.range, r.keyframes_valid ? "valid" : "INVALID", s.contact_pairs.size(),
          r.max_frozen_gap, r.max_frozen_gap <= kFrozenTolerance ? "yes" : "NO");
      std::vector<double> clear;
      for (const SeedResult& sr : r.seeds)
        if (sr.solved) clear.push_back(sr.min_clearance);
      std::printf(
          "  %-14s %s; topology motion %zu frames, %d swept contacts, min clearance %+.4f m; rrt "
          "min "
          "clearance (median over solved seeds) %+.4f m\n",
          "", s.setup.c_str(), r.topology_frames, r.topology_contacts, r.topology_min_clearance,
          median(clear));
      std::vector<double> var;
      for (const SeedResult& sr : r.seeds)
        if (sr.solved) var.push_back(sr.tangle.variation);
      std::printf(
          "  %-14s writhe total variation over the %zu tangle pairs: keyframes %.3f, topology "
          "%.3f, rrt "
          "median %.3f\n",
          "", s.tangle_pairs.size(), r.keyframe_variation, r.topology_tangle.variation,
          median(var));
      const auto& p0 = s.main_pair;
      std::printf("  %-14s midpoint writhe of %s / %s per query: topology", "",
                  s.chain_names[p0.first].c_str(), s.chain_names[p0.second].c_str());
      for (double w : r.topology_tangle.mid_w) std::printf(" %+.3f", w);
      std::printf("; rrt per solved seed:");
      for (const SeedResult& sr : r.seeds)
        if (sr.solved) {
          std::printf(" [");
          for (std::size_t q = 0; q < sr.tangle.mid_w.size(); ++q)
            std::printf("%s%+.3f", q ? " " : "", sr.tangle.mid_w[q]);
          std::printf("]");
        }
      std::printf("\n");
    }
    std::printf(
        "\nRRT-Connect guarantees states collision-free and inside the limits at the resolution "
        "(the swept "
        "check measures between them) and ignores the tangle; the topology-space motion follows "
        "the "
        "keyframes' topology coordinates, contact-free by the step's guard.\n");
  }
  for (const std::string& l : lines) std::printf("%s\n", l.c_str());
  return ok ? 0 : 1;
}
