// Tests of topocoords/keyframe.hpp: keyframe authoring (make_keyframe) on serial chains of
// universal joints standing along z (tests/support/serial_chains.hpp).
//
// Oracles: the writhe matrix, self-writhe and topology coordinates of the chains' points from
// forward kinematics at the returned pose (the step's own values are not trusted); the swept
// distance of every guarded pair between consecutive frames (swept_contact); the bound |w| < 2
// of two chains of two segments each (four segment pairs, each |GLI| < 1/2) for a target that
// no motion reaches; bit equality with q_rest where nothing may move.
#include <catch2/catch.hpp>

#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "support/serial_chains.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/keyframe.hpp"
#include "topocoords/writhe.hpp"

namespace {

using topocoords::KeyframeAuthoringOptions;
using topocoords::KeyframeResult;
using topocoords::KeyframeStatus;
using topocoords::KeyframeTarget;
using topocoords::TopologyStep;
using topocoords_test::SerialChains;
using VecX = Eigen::VectorXd;
using P3 = Eigen::Matrix3Xd;

/// A step with one chain per SerialChains chain; load(q) sets their points and Jacobians.
struct Scene {
  SerialChains sc;
  TopologyStep<double> step;
  std::vector<int> chain;
  int loads = 0;

  Scene(const std::vector<int>& segments, const std::vector<Eigen::Vector3d>& roots)
      : sc(segments, roots), step(sc.nq()) {
    for (const auto& c : sc.chains) chain.push_back(step.add_chain(c.size()));
  }
  void load(const VecX& q) {
    ++loads;
    sc.fk(q);
    for (std::size_t k = 0; k < chain.size(); ++k) step.set_chain(chain[k], sc.points(k), sc.jacobian(k));
  }
  auto loader() {
    return [this](const VecX& q) { load(q); };
  }
  std::vector<P3> points_at(const VecX& q) {
    sc.fk(q);
    std::vector<P3> out;
    for (std::size_t k = 0; k < chain.size(); ++k) out.push_back(sc.points(k));
    return out;
  }
  double writhe(std::size_t a, std::size_t b, const VecX& q) {
    const std::vector<P3> p = points_at(q);
    return topocoords::writhe(p[a], p[b]);
  }
};

/// Every frame's pose, and the swept contacts of chains a, b between consecutive frames.
struct FrameLog {
  std::vector<VecX> q;
  void operator()(int, const VecX& qf) { q.push_back(qf); }
};

int swept_contacts(Scene& s, std::size_t a, std::size_t b, const VecX& q_rest, const FrameLog& log) {
  int contacts = 0;
  std::vector<P3> before = s.points_at(q_rest);
  for (const VecX& q : log.q) {
    const std::vector<P3> after = s.points_at(q);
    if (topocoords::swept_contact(before[a], after[a], before[b], after[b]).contact) ++contacts;
    before = after;
  }
  return contacts;
}

}  // namespace

TEST_CASE("make_keyframe: a writhe target between two chains is reached without contact") {
  Scene s({8, 8}, {{0, 0, 0}, {0.06, 0, 0}});
  const int w = s.step.add_writhe_tracking({{s.chain[0], s.chain[1]}}, {1.0}, 10.0);
  const VecX q_rest = VecX::Constant(s.sc.nq(), 0.01);
  for (double target : {0.6, -0.6}) {
    FrameLog log;
    const KeyframeResult<double> r = topocoords::make_keyframe(
        s.step, {KeyframeTarget<double>::writhe(w, target)}, q_rest, s.loader(),
        KeyframeAuthoringOptions<double>(), log);
    const double oracle = s.writhe(0, 1, r.q);
    CAPTURE(target, r.frames, r.steps, r.max_error, r.reached[0].writhe, oracle);
    REQUIRE(r.status == KeyframeStatus::Reached);
    CHECK(r.max_error <= 1.0);
    CHECK(std::abs(oracle - target) <= 0.05);
    CHECK(std::abs(r.reached[0].writhe - oracle) <= 1e-12);  // measured at the returned pose
    CHECK(r.writhe_error[0] == Approx(std::abs(oracle - target)).margin(1e-12));
    CHECK(r.frames >= KeyframeAuthoringOptions<double>().ramp_frames);
    CHECK(r.frames <= static_cast<int>(log.q.size()));
    CHECK(log.q[static_cast<std::size_t>(r.frames) - 1] == r.q);  // the pose after r.frames steps
    CHECK(r.failed_steps == 0);
    CHECK(swept_contacts(s, 0, 1, q_rest, log) == 0);
  }
}

TEST_CASE("make_keyframe: full (w, d, c) of a pair tracking task, from the coordinates of a made pose") {
  // The target: the coordinates of a pose the chains can take (a writhe-authored keyframe), so
  // it is reachable; the pair task then has to find (w, d, c) from the straight rest pose.
  Scene made({8, 8}, {{0, 0, 0}, {0.06, 0, 0}});
  const int w = made.step.add_writhe_tracking({{made.chain[0], made.chain[1]}}, {1.0}, 10.0);
  const VecX q_rest = VecX::Constant(made.sc.nq(), 0.01);
  const auto first = topocoords::make_keyframe(made.step, {KeyframeTarget<double>::writhe(w, 0.5)},
                                               q_rest, made.loader());
  REQUIRE(first.status == KeyframeStatus::Reached);
  const std::vector<P3> p = made.points_at(first.q);
  const auto target = topocoords::topology_coordinates(topocoords::writhe_matrix(p[0], p[1]));

  for (bool certified_on_fk : {false, true}) {
    Scene s({8, 8}, {{0, 0, 0}, {0.06, 0, 0}});
    const int task = s.step.add_pair_tracking(s.chain[0], s.chain[1]);
    FrameLog log;
    KeyframeResult<double> r;
    if (certified_on_fk) {
      auto points_at = [&s](const VecX& q, std::vector<P3>& out) { out = s.points_at(q); };
      r = topocoords::make_keyframe(s.step, {KeyframeTarget<double>::pair(task, target)}, q_rest,
                                    s.loader(), KeyframeAuthoringOptions<double>(), log, points_at);
    } else {
      r = topocoords::make_keyframe(s.step, {KeyframeTarget<double>::pair(task, target)}, q_rest,
                                    s.loader(), KeyframeAuthoringOptions<double>(), log);
    }
    const std::vector<P3> pr = s.points_at(r.q);
    const auto got = topocoords::topology_coordinates(topocoords::writhe_matrix(pr[0], pr[1]));
    CAPTURE(certified_on_fk, target.writhe, target.density, target.center.transpose(), got.writhe,
            got.density, got.center.transpose(), r.frames, r.max_error);
    REQUIRE(r.status == KeyframeStatus::Reached);
    CHECK(std::abs(got.writhe - target.writhe) <= 0.05);
    CHECK(std::abs(topocoords::density_difference(got.density, target.density)) <= 0.2);
    CHECK((got.center - target.center).cwiseAbs().maxCoeff() <= 1.0);
    CHECK(std::abs(r.reached[0].writhe - got.writhe) <= 1e-12);
    CHECK(swept_contacts(s, 0, 1, q_rest, log) == 0);
  }
}

TEST_CASE("make_keyframe: two pairs at once, and a self-writhe target") {
  SECTION("two writhe targets of opposite signs on chain a against b and c") {
    Scene s({8, 8, 8}, {{0, 0, 0}, {0.06, 0, 0}, {-0.06, 0, 0}});
    const int ab = s.step.add_writhe_tracking({{s.chain[0], s.chain[1]}}, {1.0}, 10.0);
    const int ac = s.step.add_writhe_tracking({{s.chain[0], s.chain[2]}}, {1.0}, 10.0);
    s.step.add_guard_pair(s.chain[1], s.chain[2]);
    const VecX q_rest = VecX::Constant(s.sc.nq(), 0.01);
    FrameLog log;
    const auto r = topocoords::make_keyframe(
        s.step, {KeyframeTarget<double>::writhe(ab, 0.4), KeyframeTarget<double>::writhe(ac, -0.3)},
        q_rest, s.loader(), KeyframeAuthoringOptions<double>(), log);
    CAPTURE(r.frames, r.max_error, s.writhe(0, 1, r.q), s.writhe(0, 2, r.q));
    REQUIRE(r.status == KeyframeStatus::Reached);
    CHECK(std::abs(s.writhe(0, 1, r.q) - 0.4) <= 0.05);
    CHECK(std::abs(s.writhe(0, 2, r.q) + 0.3) <= 0.05);
    CHECK(swept_contacts(s, 0, 1, q_rest, log) == 0);
    CHECK(swept_contacts(s, 0, 2, q_rest, log) == 0);
    CHECK(swept_contacts(s, 1, 2, q_rest, log) == 0);
  }
  SECTION("one chain coiled to a self-writhe of 0.5") {
    Scene s({12}, {{0, 0, 0}});
    const int self = s.step.add_self_writhe_tracking(s.chain[0], 10.0);
    const VecX q_rest = VecX::Constant(s.sc.nq(), 0.02);
    const auto r = topocoords::make_keyframe(s.step, {KeyframeTarget<double>::writhe(self, 0.5)},
                                             q_rest, s.loader());
    const double oracle = topocoords::self_writhe(s.points_at(r.q)[0]) / 2;  // one triangle
    CAPTURE(r.frames, r.max_error, oracle);
    REQUIRE(r.status == KeyframeStatus::Reached);
    CHECK(std::abs(oracle - 0.5) <= 0.05);
  }
}

TEST_CASE("make_keyframe: a rest pose already within the bars is the keyframe (no step applied)") {
  Scene s({6, 6}, {{0, 0, 0}, {0.06, 0, 0}});
  const int w = s.step.add_writhe_tracking({{s.chain[0], s.chain[1]}}, {1.0});
  const VecX q_rest = VecX::Constant(s.sc.nq(), 0.01);
  const double w0 = s.writhe(0, 1, q_rest);
  const auto r = topocoords::make_keyframe(s.step, {KeyframeTarget<double>::writhe(w, w0 + 0.01)},
                                           q_rest, s.loader());
  CHECK(r.status == KeyframeStatus::Reached);
  CHECK(r.frames == 0);
  CHECK(r.steps == 1);
  CHECK(r.q == q_rest);
}

TEST_CASE("make_keyframe: an unreachable target is reported, with the closest pose") {
  SECTION("w = 2.5 between two chains of two segments (|w| < 2 for any pose)") {
    Scene s({2, 2}, {{0, 0, 0}, {0.06, 0, 0}});
    const int w = s.step.add_writhe_tracking({{s.chain[0], s.chain[1]}}, {1.0}, 10.0);
    const VecX q_rest = VecX::Constant(s.sc.nq(), 0.01);
    KeyframeAuthoringOptions<double> options;
    FrameLog log;
    const auto r = topocoords::make_keyframe(s.step, {KeyframeTarget<double>::writhe(w, 2.5)}, q_rest,
                                             s.loader(), options, log);
    const double oracle = s.writhe(0, 1, r.q);
    CAPTURE(r.frames, r.steps, r.max_error, oracle, log.q.size());
    CHECK(r.status == KeyframeStatus::Unreachable);
    CHECK(r.worst_target == 0);
    CHECK(r.writhe_error[0] >= 0.5);
    CHECK(r.max_error >= 10.0);  // 0.5 / 0.05
    CHECK(std::abs(r.reached[0].writhe - oracle) <= 1e-12);
    CHECK(r.q.allFinite());
    CHECK(static_cast<int>(log.q.size()) <= options.max_frames);
    CHECK(swept_contacts(s, 0, 1, q_rest, log) == 0);
  }
  SECTION("every coordinate frozen by step limits: stops after the ramp and the stall frames") {
    Scene s({6, 6}, {{0, 0, 0}, {0.06, 0, 0}});
    const int w = s.step.add_writhe_tracking({{s.chain[0], s.chain[1]}}, {1.0}, 10.0);
    const VecX zero = VecX::Zero(s.sc.nq());
    REQUIRE(s.step.set_step_limits(zero, zero));
    const VecX q_rest = VecX::Constant(s.sc.nq(), 0.01);
    KeyframeAuthoringOptions<double> options;
    options.ramp_frames = 10;
    options.stall_frames = 15;
    const auto r = topocoords::make_keyframe(s.step, {KeyframeTarget<double>::writhe(w, 0.5)}, q_rest,
                                             s.loader(), options);
    CAPTURE(r.frames, r.steps);
    CHECK(r.status == KeyframeStatus::Unreachable);
    CHECK(r.q == q_rest);  // bit for bit: nothing moved
    CHECK(r.frames == 0);
    // f = 0 (two solves), then frames 1 .. ramp + 1 + stall
    CHECK(r.steps == 2 + options.ramp_frames + 1 + options.stall_frames);
  }
}

TEST_CASE("make_keyframe: bad input") {
  Scene s({4, 4}, {{0, 0, 0}, {0.06, 0, 0}});
  const int w = s.step.add_writhe_tracking({{s.chain[0], s.chain[1]}}, {1.0});
  const int pair = s.step.add_pair_tracking(s.chain[0], s.chain[1]);
  const VecX q_rest = VecX::Constant(s.sc.nq(), 0.01);
  const auto good = KeyframeTarget<double>::writhe(w, 0.3);
  // programming errors: TOPOCOORDS_ENSURE (the test main's handler throws), before any load
  CHECK_THROWS_AS(topocoords::make_keyframe(s.step, {}, q_rest, s.loader()), topocoords::EnsureFailure);
  CHECK_THROWS_AS(topocoords::make_keyframe(s.step, {good}, VecX(VecX::Zero(3)), s.loader()),
                  topocoords::EnsureFailure);
  auto zero_bar = good;
  zero_bar.writhe_tolerance = 0;
  CHECK_THROWS_AS(topocoords::make_keyframe(s.step, {zero_bar}, q_rest, s.loader()), topocoords::EnsureFailure);
  auto nan_target = KeyframeTarget<double>::pair(pair, {0.2, std::nan(""), Eigen::Vector2d::Zero()});
  CHECK_THROWS_AS(topocoords::make_keyframe(s.step, {nan_target}, q_rest, s.loader()), topocoords::EnsureFailure);
  KeyframeAuthoringOptions<double> bad;
  bad.ramp_frames = 0;
  CHECK_THROWS_AS(topocoords::make_keyframe(s.step, {good}, q_rest, s.loader(), bad), topocoords::EnsureFailure);
  bad = KeyframeAuthoringOptions<double>();
  bad.stall_improvement = 1.0;
  CHECK_THROWS_AS(topocoords::make_keyframe(s.step, {good}, q_rest, s.loader(), bad), topocoords::EnsureFailure);
  CHECK(s.loads == 0);
  // a pair target naming a writhe task: the step's set_target refuses it (precondition)
  CHECK_THROWS_AS(topocoords::make_keyframe(s.step, {KeyframeTarget<double>::pair(w, {0.2, 0.0, Eigen::Vector2d::Zero()})},
                                            q_rest, s.loader()),
                  topocoords::EnsureFailure);
  // bad data is the step's InvalidInput: q = q_rest, nothing else
  VecX nan_q = q_rest;
  nan_q(2) = std::numeric_limits<double>::quiet_NaN();
  const auto r = topocoords::make_keyframe(s.step, {good}, nan_q, [&s](const VecX& q) {
    s.load(VecX(VecX::Constant(q.size(), 0.01)));  // finite chains, NaN q
  });
  CHECK(r.status == KeyframeStatus::InvalidInput);
  CHECK(r.steps == 1);
  CHECK(std::isnan(r.q(2)));
  CHECK(std::string(topocoords::to_string(r.status)) == "InvalidInput");
}

TEST_CASE("authored keyframes in sequence: three keyframes, two pairs tracked at once, every pair guarded") {
  // Section 4.1's workflow: keyframes authored by make_keyframe (chain a against b, then also
  // against c), then track_keyframes through them with both pairs' coordinates interpolated.
  const std::vector<Eigen::Vector3d> roots = {{0, 0, 0}, {0.06, 0, 0}, {-0.06, 0, 0}};
  Scene author({8, 8, 8}, roots);
  const int ab = author.step.add_writhe_tracking({{author.chain[0], author.chain[1]}}, {1.0}, 10.0);
  const int ac = author.step.add_writhe_tracking({{author.chain[0], author.chain[2]}}, {1.0}, 10.0);
  author.step.add_guard_pair(author.chain[1], author.chain[2]);
  std::vector<VecX> keys = {VecX::Constant(author.sc.nq(), 0.01)};
  for (const auto& w : std::vector<std::pair<double, double>>{{0.4, 0.0}, {0.4, -0.3}}) {
    const auto r = topocoords::make_keyframe(
        author.step, {KeyframeTarget<double>::writhe(ab, w.first), KeyframeTarget<double>::writhe(ac, w.second)},
        keys.back(), author.loader());
    REQUIRE(r.status == KeyframeStatus::Reached);
    keys.push_back(r.q);
  }
  Scene seq({8, 8, 8}, roots);
  const std::vector<int> tasks = {seq.step.add_pair_tracking(seq.chain[0], seq.chain[1]),
                                  seq.step.add_pair_tracking(seq.chain[0], seq.chain[2])};
  seq.step.add_guard_pair(seq.chain[1], seq.chain[2]);
  topocoords::KeyframeTrackingOptions<double> options;
  options.frames = 40;
  options.pose_task = seq.step.add_kinematic_rows(seq.sc.nq(), topocoords::KinematicMode::Soft, 0.0);
  options.pose_weight = 10.0;
  options.settle_frames = 40;
  std::vector<std::vector<topocoords::TopologyCoordinates<double>>> coordinates;
  for (const VecX& q : keys) {
    const std::vector<P3> p = seq.points_at(q);
    coordinates.push_back({topocoords::topology_coordinates(topocoords::writhe_matrix(p[0], p[1])),
                           topocoords::topology_coordinates(topocoords::writhe_matrix(p[0], p[2]))});
    options.keyframe_matrices.push_back({topocoords::writhe_matrix(p[0], p[1]), topocoords::writhe_matrix(p[0], p[2])});
  }
  FrameLog log;
  std::vector<VecX> last(keys.size() - 1);
  const auto results = topocoords::track_keyframes(
      seq.step, tasks, keys, coordinates, seq.loader(), options, [&](int segment, int, const VecX& q) {
        log(0, q);
        last[static_cast<std::size_t>(segment)] = q;
      });
  REQUIRE(results.size() == 2);
  for (std::size_t k = 0; k < results.size(); ++k) {
    // the last stepped pose of each segment is at its keyframe's writhes (before the snap)
    CAPTURE(k, results[k].frames, results[k].max_pose_gap, seq.writhe(0, 1, last[k]), seq.writhe(0, 2, last[k]));
    CHECK(results[k].ok);
    CHECK(results[k].failed_steps == 0);
    CHECK(std::abs(seq.writhe(0, 1, last[k]) - coordinates[k + 1][0].writhe) <= 0.05);
    CHECK(std::abs(seq.writhe(0, 2, last[k]) - coordinates[k + 1][1].writhe) <= 0.05);
  }
  CHECK(swept_contacts(seq, 0, 1, keys[0], log) == 0);
  CHECK(swept_contacts(seq, 0, 2, keys[0], log) == 0);
  CHECK(swept_contacts(seq, 1, 2, keys[0], log) == 0);
}
