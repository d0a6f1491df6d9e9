// Tests of topocoords/interpolate.hpp: coordinate interpolation (writhe and centre linear, the
// density the short way round), joint interpolation, and a keyframe segment tracked by steps of
// eq. (9) on two crossing serial chains.
#include <catch2/catch.hpp>

#include <Eigen/Core>

#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "topocoords/interpolate.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"

namespace {
using topocoords::JointType;
using topocoords::TopologyCoordinates;
constexpr double kPi = 3.14159265358979323846;
}  // namespace

TEST_CASE("interpolate_coordinates: endpoints, linearity, density wrap-around") {
  TopologyCoordinates<double> a{0.2, 1.4, Eigen::Vector2d(-1, 0.5)};
  TopologyCoordinates<double> b{1.0, -1.4, Eigen::Vector2d(1, -0.5)};
  const auto c0 = topocoords::interpolate_coordinates(a, b, 0.0);
  const auto c1 = topocoords::interpolate_coordinates(a, b, 1.0);
  const auto ch = topocoords::interpolate_coordinates(a, b, 0.5);
  CHECK(c0.writhe == a.writhe);
  CHECK(std::abs(c0.density - a.density) <= 4e-16);
  CHECK(std::abs(c1.writhe - b.writhe) <= 4e-16);
  CHECK(std::abs(topocoords::density_difference(c1.density, b.density)) <= 1e-15);
  CHECK((c1.center - b.center).norm() <= 1e-15);
  CHECK(std::abs(ch.writhe - 0.6) <= 1e-15);
  CHECK(ch.center.norm() <= 1e-15);
  // 1.4 -> -1.4 the short way passes pi/2 (0.34 rad apart), not 0 (2.8 rad apart).
  CAPTURE(ch.density);
  CHECK(std::abs(std::abs(ch.density) - kPi / 2) <= 1e-12);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-kPi / 2, kPi / 2);
  for (int k = 0; k < 200; ++k) {
    TopologyCoordinates<double> p{u(rng), u(rng), Eigen::Vector2d(u(rng), u(rng))};
    TopologyCoordinates<double> r{u(rng), u(rng), Eigen::Vector2d(u(rng), u(rng))};
    const double t = (u(rng) + kPi / 2) / kPi;
    const auto c = topocoords::interpolate_coordinates(p, r, t);
    const double total = std::abs(topocoords::density_difference(r.density, p.density));
    const double part = std::abs(topocoords::density_difference(c.density, p.density));
    CAPTURE(k, t, p.density, r.density, c.density);
    CHECK(c.density > -kPi / 2);
    CHECK(c.density <= kPi / 2);
    CHECK(std::abs(part - t * total) <= 1e-12);
    CHECK(std::abs(c.writhe - ((1 - t) * p.writhe + t * r.writhe)) <= 1e-15);
  }
}

TEST_CASE("interpolate_joints: linear") {
  const Eigen::VectorXd q0 = Eigen::VectorXd::LinSpaced(5, 0, 1);
  const Eigen::VectorXd q1 = Eigen::VectorXd::Constant(5, 2);
  CHECK((topocoords::interpolate_joints(q0, q1, 0.0) - q0).norm() == 0);
  CHECK((topocoords::interpolate_joints(q0, q1, 1.0) - q1).norm() == 0);
  CHECK((topocoords::interpolate_joints(q0, q1, 0.25) - (0.75 * q0 + 0.25 * q1)).norm() <= 1e-15);
}

TEST_CASE("track_keyframe_segment: follows the coordinates and reaches the final keyframe") {
  using topocoords::kRootLink;
  topocoords::KinematicTree<double> tree;
  const int tip_a = topocoords::add_serial_body<double>(tree, kRootLink, Eigen::Vector3d::Zero(), 5,
                                                        JointType::Universal, 0.1, "a");
  Eigen::Matrix3d rz;
  rz << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  const int base_b = tree.add_fixed(kRootLink, Eigen::Vector3d(0.25, -0.25, 0.04), "base_b");
  tree.set_offset_rotation(base_b, rz);
  const int tip_b = topocoords::add_serial_body<double>(tree, base_b, Eigen::Vector3d::Zero(), 5,
                                                        JointType::Universal, 0.1, "b");
  const auto A = topocoords::point_path(tree, tree.find_link("a0"), tip_a);
  const auto B = topocoords::point_path(tree, tree.find_link("b0"), tip_b);
  const Eigen::Index nq = tree.num_coordinates();
  topocoords::KinematicState<double> ks;
  topocoords::TopologyStep<double> step(nq);
  step.settings().max_step = 0.05;
  const int ca = step.add_chain(A.size(), A.coordinates());
  const int cb = step.add_chain(B.size(), B.coordinates());
  const int pair = step.add_pair_tracking(ca, cb);
  const int pose = step.add_kinematic_rows(nq, topocoords::KinematicMode::Soft, 0.0);
  auto load = [&](const Eigen::VectorXd& q) {
    topocoords::forward_kinematics_into(tree, q, ks);
    step.set_chain(ca, topocoords::chain_points(ks, A), topocoords::chain_jacobian_compact(tree, ks, A));
    step.set_chain(cb, topocoords::chain_points(ks, B), topocoords::chain_jacobian_compact(tree, ks, B));
  };
  auto coords = [&](const Eigen::VectorXd& q) {
    topocoords::forward_kinematics_into(tree, q, ks);
    return topocoords::topology_coordinates(
        topocoords::writhe_matrix(topocoords::chain_points(ks, A), topocoords::chain_points(ks, B)));
  };
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  Eigen::VectorXd q0(nq), q1(nq);
  for (Eigen::Index i = 0; i < nq; ++i) {
    q0(i) = u(rng);
    q1(i) = q0(i) + u(rng);
  }
  const auto c0 = coords(q0), c1 = coords(q1);
  const auto res = topocoords::track_keyframe_segment(step, std::vector<int>{pair},
                                                      std::vector<TopologyCoordinates<double>>{c0},
                                                      std::vector<TopologyCoordinates<double>>{c1},
                                                      q0, q1, 40, load, pose, 100.0);
  CAPTURE(res.frames, res.failed_steps, res.max_pose_gap, c0.writhe, c1.writhe);
  REQUIRE(res.ok);
  CHECK(res.frames == 40);
  CHECK(res.failed_steps == 0);
  CHECK((res.q - q1).norm() == 0);
  // The steps end close to the keyframe (the final snap then closes the gap). They cannot end
  // on it when the keyframe has |T_ij| above both s and the current |T_ij| (the relaxed bound
  // lets such entries shrink only), so the gap is checked against the distance travelled.
  const double distance = (q1 - q0).cwiseAbs().maxCoeff();
  CAPTURE(distance);
  CHECK(res.max_pose_gap < 0.2 * distance);
  const auto ce = coords(res.q);
  CHECK(std::abs(ce.writhe - c1.writhe) <= 1e-12);
}

namespace {

/// Two crossing serial chains of 5 universal joints (as in the segment test above), a step with
/// their pair tracked and bounded and a soft nq-row pose task, and helpers for the coordinates
/// and writhe matrix of a configuration.
struct KeyframeScene {
  topocoords::KinematicTree<double> tree;
  topocoords::PointChain<double> A, B;
  topocoords::KinematicState<double> ks;
  Eigen::Index nq = 0;

  KeyframeScene() {
    using topocoords::kRootLink;
    const int tip_a = topocoords::add_serial_body<double>(tree, kRootLink, Eigen::Vector3d::Zero(),
                                                          5, JointType::Universal, 0.1, "a");
    Eigen::Matrix3d rz;
    rz << 0, -1, 0, 1, 0, 0, 0, 0, 1;
    const int base_b = tree.add_fixed(kRootLink, Eigen::Vector3d(0.25, -0.25, 0.04), "base_b");
    tree.set_offset_rotation(base_b, rz);
    const int tip_b = topocoords::add_serial_body<double>(tree, base_b, Eigen::Vector3d::Zero(), 5,
                                                          JointType::Universal, 0.1, "b");
    A = topocoords::point_path(tree, tree.find_link("a0"), tip_a);
    B = topocoords::point_path(tree, tree.find_link("b0"), tip_b);
    nq = tree.num_coordinates();
  }
  Eigen::MatrixXd writhe_at(const Eigen::VectorXd& q) {
    topocoords::forward_kinematics_into(tree, q, ks);
    return topocoords::writhe_matrix(topocoords::chain_points(ks, A), topocoords::chain_points(ks, B));
  }
  TopologyCoordinates<double> coords(const Eigen::VectorXd& q) {
    return topocoords::topology_coordinates(writhe_at(q));
  }
};

struct KeyframeStep {
  topocoords::TopologyStep<double> step;
  int ca, cb, pair, pose;
  explicit KeyframeStep(KeyframeScene& s, double tracking_weight = 1.0)
      : step(s.nq),
        ca(step.add_chain(s.A.size(), s.A.coordinates())),
        cb(step.add_chain(s.B.size(), s.B.coordinates())),
        pair(step.add_pair_tracking(ca, cb, tracking_weight)),
        pose(step.add_kinematic_rows(s.nq, topocoords::KinematicMode::Soft, 0.0)) {
    step.settings().max_step = 0.05;
  }
  /// The frame loader of track_keyframes: forward kinematics at q, both chains into the step.
  auto loader(KeyframeScene& s) {
    return [&s, this](const Eigen::VectorXd& q) {
      topocoords::forward_kinematics_into(s.tree, q, s.ks);
      step.set_chain(ca, topocoords::chain_points(s.ks, s.A),
                     topocoords::chain_jacobian_compact(s.tree, s.ks, s.A));
      step.set_chain(cb, topocoords::chain_points(s.ks, s.B),
                     topocoords::chain_jacobian_compact(s.tree, s.ks, s.B));
    };
  }
};

/// Two keyframes of the scene: q0 uniform in [-0.25, 0.25], q1 = q0 + the same (seeded).
std::pair<Eigen::VectorXd, Eigen::VectorXd> random_keyframe_pair(Eigen::Index nq, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.25, 0.25);
  Eigen::VectorXd q0(nq), q1(nq);
  for (Eigen::Index i = 0; i < nq; ++i) {
    q0(i) = u(rng);
    q1(i) = q0(i) + u(rng);
  }
  return {q0, q1};
}

}  // namespace

TEST_CASE("track_keyframes: reaches every keyframe, follows the interpolated coordinates") {
  KeyframeScene s;
  KeyframeStep k(s, 10.0);
  auto load = [&](const Eigen::VectorXd& q) {
    topocoords::forward_kinematics_into(s.tree, q, s.ks);
    k.step.set_chain(k.ca, topocoords::chain_points(s.ks, s.A),
                     topocoords::chain_jacobian_compact(s.tree, s.ks, s.A));
    k.step.set_chain(k.cb, topocoords::chain_points(s.ks, s.B),
                     topocoords::chain_jacobian_compact(s.tree, s.ks, s.B));
  };
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> u(-0.25, 0.25);
  std::vector<Eigen::VectorXd> keys(4, Eigen::VectorXd(s.nq));
  for (Eigen::Index i = 0; i < s.nq; ++i) keys[0](i) = u(rng);
  for (std::size_t f = 1; f < keys.size(); ++f)
    for (Eigen::Index i = 0; i < s.nq; ++i) keys[f](i) = keys[f - 1](i) + u(rng);
  std::vector<std::vector<TopologyCoordinates<double>>> coords;
  topocoords::KeyframeTrackingOptions<double> opt;
  opt.frames = 30;
  opt.pose_task = k.pose;
  opt.pose_weight = 10.0;
  opt.settle_frames = 40;
  opt.settle_tolerance = 1e-4;
  for (const auto& q : keys) {
    coords.push_back({s.coords(q)});
    opt.keyframe_matrices.push_back({s.writhe_at(q)});
  }
  // Every frame: (segment, frame, q); the writhe there against the interpolated target.
  std::vector<int> seen_segment, seen_frame;
  double max_writhe_dev = 0, max_step_dev = 0;
  Eigen::VectorXd previous = keys[0];
  std::vector<Eigen::VectorXd> last_stepped(keys.size() - 1);
  const auto res = topocoords::track_keyframes(
      k.step, std::vector<int>{k.pair}, keys, coords, load, opt,
      [&](int seg, int f, const Eigen::VectorXd& q) {
        seen_segment.push_back(seg);
        seen_frame.push_back(f);
        const double t = std::min(1.0, static_cast<double>(f) / opt.frames);
        const double target = topocoords::interpolate_coordinates(
                                  coords[static_cast<std::size_t>(seg)][0],
                                  coords[static_cast<std::size_t>(seg) + 1][0], t)
                                  .writhe;
        max_writhe_dev = std::max(max_writhe_dev, std::abs(s.writhe_at(q).sum() - target));
        if (f > 1) max_step_dev = std::max(max_step_dev, (q - previous).cwiseAbs().maxCoeff());
        previous = q;
        last_stepped[static_cast<std::size_t>(seg)] = q;
      });
  REQUIRE(res.size() == keys.size() - 1);
  double total_writhe_change = 0;
  std::size_t calls = 0;
  for (std::size_t seg = 0; seg < res.size(); ++seg) {
    const auto& r = res[seg];
    CAPTURE(seg, r.frames, r.settle_frames, r.failed_steps, r.max_pose_gap);
    CHECK(r.ok);
    CHECK(r.failed_steps == 0);
    CHECK(r.frames >= opt.frames);
    CHECK(r.frames <= opt.frames + opt.settle_frames);
    CHECK(r.frames == opt.frames + r.settle_frames);
    // The settling steps close the gap before the snap (it is not hidden by it).
    CHECK(r.max_pose_gap <= opt.settle_tolerance);
    CHECK((r.q - keys[seg + 1]).norm() == 0);
    calls += static_cast<std::size_t>(r.frames);
    total_writhe_change += std::abs(coords[seg + 1][0].writhe - coords[seg][0].writhe);
  }
  // The callback saw every step, segment by segment, frames 1 .. frames.
  REQUIRE(seen_segment.size() == calls);
  std::size_t at = 0;
  for (std::size_t seg = 0; seg < res.size(); ++seg)
    for (int f = 1; f <= res[seg].frames; ++f, ++at) {
      CHECK(seen_segment[at] == static_cast<int>(seg));
      CHECK(seen_frame[at] == f);
    }
  // The trust region holds on every step within a segment.
  CHECK(max_step_dev <= 0.05 + 1e-12);
  // The writhe follows the interpolation: within a fraction of the writhe the keyframes move
  // (measured 0.032 of 0.229; the steps lag the moving target). For these small random moves the
  // joint-space interpolation happens to follow the linear writhe closely too (measured 0.005):
  // it is computed for the record, not compared.
  double joint_dev = 0;
  for (std::size_t seg = 0; seg + 1 < keys.size(); ++seg)
    for (int f = 1; f <= opt.frames; ++f) {
      const double t = static_cast<double>(f) / opt.frames;
      const double target =
          topocoords::interpolate_coordinates(coords[seg][0], coords[seg + 1][0], t).writhe;
      const Eigen::VectorXd qj = topocoords::interpolate_joints(keys[seg], keys[seg + 1], t);
      joint_dev = std::max(joint_dev, std::abs(s.writhe_at(qj).sum() - target));
    }
  CAPTURE(max_writhe_dev, total_writhe_change, joint_dev);
  REQUIRE(total_writhe_change > 0.05);
  CHECK(max_writhe_dev < 0.25 * total_writhe_change);
  // Each segment's last stepped frame (before the snap) has the keyframe's coordinates, up to
  // what the settle gap of <= 1e-4 rad can change.
  for (std::size_t seg = 0; seg < res.size(); ++seg) {
    const auto ce = s.coords(last_stepped[seg]);
    const auto& ck = coords[seg + 1][0];
    CAPTURE(seg, ce.writhe, ck.writhe, ce.density, ck.density);
    CHECK(std::abs(ce.writhe - ck.writhe) <= 1e-3);
    CHECK(std::abs(topocoords::density_difference(ce.density, ck.density)) <= 1e-2);
    CHECK((ce.center - ck.center).norm() <= 1e-2);
  }
}

TEST_CASE("track_keyframes: defaults equal track_keyframe_segment; keyframe matrices make the "
          "keyframe a fixed point") {
  KeyframeScene s;
  const auto keyframes = random_keyframe_pair(s.nq, 29);  // no structured binding: lambdas capture them
  const Eigen::VectorXd &q0 = keyframes.first, &q1 = keyframes.second;
  const auto c0 = s.coords(q0), c1 = s.coords(q1);
  auto make_load = [&s](KeyframeStep& k) { return k.loader(s); };
  SECTION("defaults: the same steps as track_keyframe_segment") {
    KeyframeStep k1(s), k2(s);
    std::vector<Eigen::VectorXd> via_segment, via_keyframes;
    auto load1 = make_load(k1);
    auto rec1 = [&](const Eigen::VectorXd& q) {
      via_segment.push_back(q);
      load1(q);
    };
    const auto r1 = topocoords::track_keyframe_segment(
        k1.step, std::vector<int>{k1.pair}, std::vector<TopologyCoordinates<double>>{c0},
        std::vector<TopologyCoordinates<double>>{c1}, q0, q1, 25, rec1, k1.pose, 100.0);
    topocoords::KeyframeTrackingOptions<double> opt;
    opt.frames = 25;
    opt.pose_task = k2.pose;
    auto load2 = make_load(k2);
    auto rec2 = [&](const Eigen::VectorXd& q) {
      via_keyframes.push_back(q);
      load2(q);
    };
    const auto r2 = topocoords::track_keyframes(k2.step, std::vector<int>{k2.pair},
                                                std::vector<Eigen::VectorXd>{q0, q1},
                                                {{c0}, {c1}}, rec2, opt);
    REQUIRE(r2.size() == 1);
    CHECK(r2[0].frames == r1.frames);
    CHECK(r2[0].settle_frames == 0);
    CHECK(r2[0].max_pose_gap == r1.max_pose_gap);
    REQUIRE(via_segment.size() == via_keyframes.size());
    for (std::size_t f = 0; f < via_segment.size(); ++f) {
      CAPTURE(f);
      CHECK((via_segment[f] - via_keyframes[f]).norm() == 0);
    }
  }
  SECTION("a segment from a keyframe to itself: with its matrix the steps stay put") {
    double drift[2] = {0, 0};
    for (int with = 0; with < 2; ++with) {
      KeyframeStep k(s);
      topocoords::KeyframeTrackingOptions<double> opt;
      opt.frames = 20;
      opt.pose_task = k.pose;
      opt.pose_weight = 1.0;
      if (with == 1) opt.keyframe_matrices = {{s.writhe_at(q1)}, {s.writhe_at(q1)}};
      double d = 0;
      const auto r = topocoords::track_keyframes(
          k.step, std::vector<int>{k.pair}, std::vector<Eigen::VectorXd>{q1, q1}, {{c1}, {c1}},
          make_load(k), opt,
          [&](int, int, const Eigen::VectorXd& q) { d = std::max(d, (q - q1).cwiseAbs().maxCoeff()); });
      REQUIRE(r.size() == 1);
      CHECK(r[0].ok);
      drift[with] = d;
    }
    CAPTURE(drift[0], drift[1]);
    // T(q1) is the target and r = q1 - q = 0: dq = 0 is optimal (up to the QP's rounding).
    CHECK(drift[1] <= 1e-10);
    // eq. (4)'s matrix of c1 is not T(q1): without the keyframe's matrix the steps move away.
    CHECK(drift[0] > 1e-4);
  }
}

TEST_CASE("track_keyframes with points_at: every step certified on the caller's kinematics; "
          "nullptr is solve(q)") {
  KeyframeScene s;
  const auto keyframes = random_keyframe_pair(s.nq, 31);  // no structured binding: lambdas capture them
  const Eigen::VectorXd &q0 = keyframes.first, &q1 = keyframes.second;
  const auto c0 = s.coords(q0), c1 = s.coords(q1);
  auto make_load = [&s](KeyframeStep& k) { return k.loader(s); };
  topocoords::KeyframeTrackingOptions<double> opt;
  opt.frames = 25;
  opt.settle_frames = 10;
  // Without a callback (the 7-argument form) and with nullptr: the same steps.
  std::vector<Eigen::VectorXd> plain, with_null, with_fk;
  {
    KeyframeStep k(s);
    opt.pose_task = k.pose;
    topocoords::track_keyframes(k.step, std::vector<int>{k.pair}, std::vector<Eigen::VectorXd>{q0, q1},
                                {{c0}, {c1}}, make_load(k), opt,
                                [&](int, int, const Eigen::VectorXd& q) { plain.push_back(q); });
  }
  {
    KeyframeStep k(s);
    opt.pose_task = k.pose;
    topocoords::track_keyframes(k.step, std::vector<int>{k.pair}, std::vector<Eigen::VectorXd>{q0, q1},
                                {{c0}, {c1}}, make_load(k), opt,
                                [&](int, int, const Eigen::VectorXd& q) { with_null.push_back(q); },
                                nullptr);
  }
  REQUIRE(plain.size() == with_null.size());
  for (std::size_t f = 0; f < plain.size(); ++f) CHECK((plain[f] - with_null[f]).norm() == 0);
  // With the forward kinematics: called at least once per step, every step certified.
  KeyframeStep k(s);
  opt.pose_task = k.pose;
  topocoords::KinematicState<double> ks_trial;
  int calls = 0;
  auto points_at = [&](const Eigen::VectorXd& q_trial, std::vector<Eigen::Matrix3Xd>& points) {
    ++calls;
    topocoords::forward_kinematics_into(s.tree, q_trial, ks_trial);
    topocoords::chain_points_into(ks_trial, s.A, points[static_cast<std::size_t>(k.ca)]);
    topocoords::chain_points_into(ks_trial, s.B, points[static_cast<std::size_t>(k.cb)]);
  };
  int certified = 0;
  const auto res = topocoords::track_keyframes(
      k.step, std::vector<int>{k.pair}, std::vector<Eigen::VectorXd>{q0, q1}, {{c0}, {c1}},
      make_load(k), opt,
      [&](int, int, const Eigen::VectorXd& q) {
        with_fk.push_back(q);
        if (k.step.report().certified) ++certified;
      },
      points_at);
  REQUIRE(res.size() == 1);
  CAPTURE(res[0].frames, calls, certified);
  CHECK(res[0].ok);
  CHECK(res[0].failed_steps == 0);
  CHECK(calls >= res[0].frames);
  CHECK(certified == res[0].frames);
  CHECK(static_cast<int>(with_fk.size()) == res[0].frames);
}

TEST_CASE("track_keyframes: mismatched sizes fail the precondition") {
  KeyframeScene s;
  KeyframeStep k(s);
  auto load = [](const Eigen::VectorXd&) {};
  const Eigen::VectorXd q = Eigen::VectorXd::Zero(s.nq);
  const TopologyCoordinates<double> c{0.1, 0.0, Eigen::Vector2d::Zero()};
  const std::vector<int> tasks{k.pair};
  topocoords::KeyframeTrackingOptions<double> opt;
  // One keyframe only.
  REQUIRE_THROWS_AS(topocoords::track_keyframes(k.step, tasks, std::vector<Eigen::VectorXd>{q},
                                                {{c}}, load, opt),
                    topocoords::EnsureFailure);
  // A coordinate list per keyframe of the wrong length.
  REQUIRE_THROWS_AS(topocoords::track_keyframes(k.step, tasks, std::vector<Eigen::VectorXd>{q, q},
                                                {{c}, {c, c}}, load, opt),
                    topocoords::EnsureFailure);
  // A keyframe of the wrong size.
  REQUIRE_THROWS_AS(
      topocoords::track_keyframes(k.step, tasks,
                                  std::vector<Eigen::VectorXd>{q, Eigen::VectorXd::Zero(s.nq + 1)},
                                  {{c}, {c}}, load, opt),
      topocoords::EnsureFailure);
  // Keyframe matrices for only one keyframe, or of different shapes.
  opt.keyframe_matrices = {{Eigen::MatrixXd::Zero(5, 5)}};
  REQUIRE_THROWS_AS(topocoords::track_keyframes(k.step, tasks, std::vector<Eigen::VectorXd>{q, q},
                                                {{c}, {c}}, load, opt),
                    topocoords::EnsureFailure);
  opt.keyframe_matrices = {{Eigen::MatrixXd::Zero(5, 5)}, {Eigen::MatrixXd::Zero(4, 5)}};
  REQUIRE_THROWS_AS(topocoords::track_keyframes(k.step, tasks, std::vector<Eigen::VectorXd>{q, q},
                                                {{c}, {c}}, load, opt),
                    topocoords::EnsureFailure);
  // frames < 1.
  opt.keyframe_matrices.clear();
  opt.frames = 0;
  REQUIRE_THROWS_AS(topocoords::track_keyframes(k.step, tasks, std::vector<Eigen::VectorXd>{q, q},
                                                {{c}, {c}}, load, opt),
                    topocoords::EnsureFailure);
}
