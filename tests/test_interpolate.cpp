// Tests of topocoords/interpolate.hpp: coordinate interpolation (writhe and centre linear, the
// density the short way round), joint interpolation, and a keyframe segment tracked by steps of
// eq. (9) on two crossing serial chains; keyframes on a configuration space
// (configuration_space.hpp): a chain of ball joints stored as unit quaternions against a bar.
#include <catch2/catch.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "topocoords/configuration_space.hpp"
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

/// VectorSpace's functions in a type of its own: track_keyframes takes its generic path.
struct FlatSpace {
  static Eigen::Index tangent_size(const Eigen::VectorXd& q) { return q.size(); }
  static Eigen::VectorXd retract(const Eigen::VectorXd& q, const Eigen::VectorXd& dq) { return q + dq; }
  static Eigen::VectorXd difference(const Eigen::VectorXd& q_b, const Eigen::VectorXd& q_a) {
    return q_b - q_a;
  }
};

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

TEST_CASE("track_keyframes: defaults equal track_keyframe_segment, keyframe matrices make the "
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
    // An explicit VectorSpace, and the same functions through the generic path of any other
    // space (the step solved at the chart origin; no joint limits here): the same q, bit for bit.
    auto run = [&](auto space) {
      KeyframeStep k3(s);
      topocoords::KeyframeTrackingOptions<double> o = opt;
      o.pose_task = k3.pose;
      std::vector<Eigen::VectorXd> seen;
      auto load3 = make_load(k3);
      auto rec3 = [&](const Eigen::VectorXd& q) {
        seen.push_back(q);
        load3(q);
      };
      const auto r = topocoords::track_keyframes(
          k3.step, std::vector<int>{k3.pair}, std::vector<Eigen::VectorXd>{q0, q1}, {{c0}, {c1}},
          rec3, o, [](int, int, const Eigen::VectorXd&) {}, nullptr, space);
      REQUIRE(r.size() == 1);
      CHECK(r[0].max_pose_gap == r2[0].max_pose_gap);
      return seen;
    };
    for (const auto& seen : {run(topocoords::VectorSpace()), run(FlatSpace())}) {
      REQUIRE(seen.size() == via_keyframes.size());
      for (std::size_t f = 0; f < seen.size(); ++f) {
        CAPTURE(f);
        CHECK((seen[f] - via_keyframes[f]).norm() == 0);
      }
    }
    // track_keyframe_segment with an explicit VectorSpace: the same result.
    KeyframeStep k4(s);
    const auto r4 = topocoords::track_keyframe_segment(
        k4.step, std::vector<int>{k4.pair}, std::vector<TopologyCoordinates<double>>{c0},
        std::vector<TopologyCoordinates<double>>{c1}, q0, q1, 25, make_load(k4), k4.pose, 100.0,
        topocoords::VectorSpace());
    CHECK(r4.frames == r1.frames);
    CHECK(r4.max_pose_gap == r1.max_pose_gap);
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

TEST_CASE("track_keyframes with points_at: every step certified on the caller's kinematics, "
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

namespace {

/// A chain of J ball joints, each a unit quaternion stored as (x, y, z, w) (Eigen's coeffs()
/// order): ambient nx = 4 J, tangent nq = 3 J. Joint j turns link j against link j - 1 (the
/// base frame for j = 0); every link has length `length` along its own x axis. Points: p_0 =
/// base, p_{j+1} = p_j + R_j length e_x with R_j = base_rotation q_0 ... q_j (J + 1 points).
/// The configuration space: retract q_j <- normalised(q_j Exp(dq_j)) (body-frame increments,
/// Exp(v) = (sin(|v|/2) v / |v|, cos(|v|/2))); difference Log(q_a^-1 q_b) of the representative
/// of q_a^-1 q_b with w >= 0 (q and -q are one rotation: the shorter way round, |v| <= pi).
struct BallJointChain {
  using Vector = Eigen::VectorXd;
  using Index = Eigen::Index;
  int joints = 4;
  double length = 0.25;
  Eigen::Vector3d base = Eigen::Vector3d::Zero();
  Eigen::Matrix3d base_rotation = Eigen::Matrix3d::Identity();

  Index ambient_size() const { return 4 * joints; }
  Index tangent_size(const Vector& q) const { return q.size() == ambient_size() ? 3 * joints : -1; }

  static Eigen::Quaterniond quaternion(const Vector& q, int j) {
    return Eigen::Quaterniond(Eigen::Vector4d(q.segment<4>(4 * j)));
  }
  static Eigen::Quaterniond exp(const Eigen::Vector3d& v) {
    const double angle = v.norm();
    // sin(angle / 2) / angle, its series below 1e-6 (the next term is angle^4 / 3840).
    const double s = angle > 1e-6 ? std::sin(angle / 2) / angle : 0.5 - angle * angle / 48;
    const Eigen::Vector3d xyz = s * v;
    return Eigen::Quaterniond(std::cos(angle / 2), xyz.x(), xyz.y(), xyz.z());
  }
  static Eigen::Vector3d log(Eigen::Quaterniond d) {
    if (d.w() < 0) d.coeffs() = -d.coeffs();  // the shorter way round
    const double n = d.vec().norm();
    // 2 atan2(n, w) / n, its series below 1e-6 (the next term is of order n^4).
    const double scale =
        n > 1e-6 ? 2 * std::atan2(n, d.w()) / n : 2 / d.w() - 2 * n * n / (3 * d.w() * d.w() * d.w());
    return scale * d.vec();
  }

  Vector retract(const Vector& q, const Vector& dq) const {
    if (q.size() != ambient_size() || dq.size() != 3 * joints) return Vector();
    Vector out(q.size());
    for (int j = 0; j < joints; ++j) {
      const Eigen::Quaterniond r =
          (quaternion(q, j) * exp(Eigen::Vector3d(dq.segment<3>(3 * j)))).normalized();
      out.segment<4>(4 * j) = r.coeffs();
    }
    return out;
  }
  Vector difference(const Vector& q_b, const Vector& q_a) const {
    if (q_b.size() != ambient_size() || q_a.size() != ambient_size()) return Vector();
    Vector v(3 * joints);
    for (int j = 0; j < joints; ++j)
      v.segment<3>(3 * j) = log(quaternion(q_a, j).conjugate() * quaternion(q_b, j));
    return v;
  }

  /// The world rotation of every link, R_j (j = 0 .. J - 1).
  std::vector<Eigen::Matrix3d> rotations(const Vector& q) const {
    std::vector<Eigen::Matrix3d> R;
    Eigen::Matrix3d Rj = base_rotation;
    for (int j = 0; j < joints; ++j) {
      Rj = Rj * quaternion(q, j).normalized().toRotationMatrix();
      R.push_back(Rj);
    }
    return R;
  }
  /// 3 x (J + 1).
  Eigen::Matrix3Xd points(const Vector& q) const {
    const auto R = rotations(q);
    Eigen::Matrix3Xd P(3, joints + 1);
    P.col(0) = base;
    for (int j = 0; j < joints; ++j)
      P.col(j + 1) = P.col(j) + R[static_cast<std::size_t>(j)] * Eigen::Vector3d(length, 0, 0);
    return P;
  }
  /// d points / d dq at dq = 0 through retract, 3 (J + 1) x 3 J (row 3k + i: coordinate i of
  /// point k): a body-frame increment dq_j of joint j turns every later point about p_j by the
  /// world vector R_j dq_j, dp_k = -[p_k - p_j]_x R_j dq_j.
  Eigen::MatrixXd jacobian(const Vector& q) const {
    const auto R = rotations(q);
    const Eigen::Matrix3Xd P = points(q);
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(3 * (joints + 1), 3 * joints);
    for (int j = 0; j < joints; ++j)
      for (int k = j + 1; k <= joints; ++k) {
        const Eigen::Vector3d r = P.col(k) - P.col(j);
        Eigen::Matrix3d cross;
        cross << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
        J.block<3, 3>(3 * k, 3 * j) = -cross * R[static_cast<std::size_t>(j)];
      }
    return J;
  }

  /// A random configuration: every joint a unit quaternion uniform on the sphere (seeded rng).
  Vector random(std::mt19937_64& rng) const {
    std::normal_distribution<double> g;
    Vector q(ambient_size());
    for (int j = 0; j < joints; ++j) {
      const Eigen::Vector4d c(g(rng), g(rng), g(rng), g(rng));
      q.segment<4>(4 * j) = c.normalized();
    }
    return q;
  }
  /// The identity at every joint.
  Vector identity() const {
    Vector q = Vector::Zero(ambient_size());
    for (int j = 0; j < joints; ++j) q(4 * j + 3) = 1;
    return q;
  }
  /// max_j | |q_j| - 1 |.
  double norm_error(const Vector& q) const {
    double e = 0;
    for (int j = 0; j < joints; ++j) e = std::max(e, std::abs(q.segment<4>(4 * j).norm() - 1));
    return e;
  }
};

static_assert(topocoords::is_configuration_space_v<BallJointChain, double>,
              "the test rig models the configuration space concept");
static_assert(topocoords::is_configuration_space_v<topocoords::VectorSpace, double>,
              "VectorSpace models the configuration space concept");
static_assert(!topocoords::is_configuration_space_v<int, double>, "int does not");

}  // namespace

TEST_CASE("BallJointChain: the point Jacobian matches central differences through retract") {
  BallJointChain rig;
  std::mt19937_64 rng(41);
  const double h = 1e-6;
  double worst = 0;
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd q = rig.random(rng);
    const Eigen::MatrixXd J = rig.jacobian(q);
    REQUIRE(J.rows() == 3 * (rig.joints + 1));
    REQUIRE(J.cols() == 3 * rig.joints);
    for (Eigen::Index i = 0; i < J.cols(); ++i) {
      const Eigen::VectorXd e = Eigen::VectorXd::Unit(J.cols(), i);
      const Eigen::Matrix3Xd d =
          (rig.points(rig.retract(q, h * e)) - rig.points(rig.retract(q, -h * e))) / (2 * h);
      const Eigen::VectorXd column = Eigen::Map<const Eigen::VectorXd>(d.data(), d.size());
      worst = std::max(worst, (column - J.col(i)).cwiseAbs().maxCoeff());
    }
  }
  CAPTURE(worst);
  CHECK(worst <= 1e-8);
}

TEST_CASE("BallJointChain: difference(retract(q, v), q) == v, q and -q are one rotation") {
  BallJointChain rig;
  std::mt19937_64 rng(43);
  std::uniform_real_distribution<double> angle(0.0, kPi - 1e-3);
  std::normal_distribution<double> g;
  auto draw = [&](double norm) {
    Eigen::VectorXd v(3 * rig.joints);
    for (int j = 0; j < rig.joints; ++j) {
      const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
      v.segment<3>(3 * j) = (norm < 0 ? angle(rng) : norm) * axis;
    }
    return v;
  };
  double round_trip = 0, unit = 0, tiny = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::VectorXd q = rig.random(rng);
    const Eigen::VectorXd v = draw(-1);
    const Eigen::VectorXd p = rig.retract(q, v);
    round_trip = std::max(round_trip, (rig.difference(p, q) - v).cwiseAbs().maxCoeff());
    unit = std::max(unit, rig.norm_error(p));
    const Eigen::VectorXd small = draw(1e-9);  // the series branches of Exp and Log
    tiny = std::max(tiny, (rig.difference(rig.retract(q, small), q) - small).cwiseAbs().maxCoeff());
  }
  CAPTURE(round_trip, unit, tiny);
  CHECK(round_trip <= 1e-12);
  CHECK(unit <= 1e-15);
  CHECK(tiny <= 1e-15);
  // The series branches themselves: Log(Exp(v)) = v to rounding relative to |v|.
  for (double norm : {1e-3, 1e-7, 1e-12}) {
    const Eigen::Vector3d w = norm * Eigen::Vector3d(0.48, -0.6, 0.64);
    CAPTURE(norm);
    CHECK((BallJointChain::log(BallJointChain::exp(w)) - w).norm() <= 1e-15 * norm);
  }
  // Antipodal representatives: -q is q's rotation, differences do not see the sign.
  const Eigen::VectorXd q = rig.random(rng), p = rig.random(rng);
  CHECK(rig.difference(Eigen::VectorXd(-q), q).cwiseAbs().maxCoeff() <= 1e-15);
  CHECK((rig.difference(p, Eigen::VectorXd(-q)) - rig.difference(p, q)).cwiseAbs().maxCoeff() <= 1e-15);
  CHECK((rig.difference(Eigen::VectorXd(-p), q) - rig.difference(p, q)).cwiseAbs().maxCoeff() <= 1e-15);
  // Beyond pi the difference goes the shorter way: v - 2 pi v / |v|; a full turn is -q.
  const Eigen::VectorXd v = draw(kPi + 0.5);
  Eigen::VectorXd shorter = v;
  for (int j = 0; j < rig.joints; ++j) shorter.segment<3>(3 * j) *= -(kPi - 0.5) / (kPi + 0.5);
  const Eigen::VectorXd back = rig.difference(rig.retract(q, v), q);
  CAPTURE(back.transpose(), shorter.transpose());
  CHECK((back - shorter).cwiseAbs().maxCoeff() <= 1e-12);
  const Eigen::VectorXd full_turn = rig.retract(q, draw(2 * kPi));
  CHECK((full_turn + q).cwiseAbs().maxCoeff() <= 1e-14);
  CHECK(rig.difference(full_turn, q).cwiseAbs().maxCoeff() <= 1e-14);
  // interpolate_joints on the space: the slerp of every joint, ends on q0 and on q1's rotation.
  const Eigen::VectorXd q1 = rig.retract(q, draw(-1));
  const Eigen::VectorXd flipped = -q1;
  const Eigen::VectorXd at0 = topocoords::interpolate_joints(q, flipped, 0.0, rig);
  const Eigen::VectorXd at1 = topocoords::interpolate_joints(q, flipped, 1.0, rig);
  const Eigen::VectorXd half = topocoords::interpolate_joints(q, flipped, 0.5, rig);
  CHECK(rig.difference(at0, q).cwiseAbs().maxCoeff() <= 1e-15);
  CHECK(rig.difference(at1, q1).cwiseAbs().maxCoeff() <= 1e-12);
  CHECK((rig.difference(half, q) - rig.difference(q1, half)).cwiseAbs().maxCoeff() <= 1e-12);
  CHECK(rig.norm_error(half) <= 1e-15);
  // Sizes the space does not accept: the precondition, an empty vector.
  REQUIRE_THROWS_AS(topocoords::interpolate_joints(q, Eigen::VectorXd(q.head(3 * rig.joints)), 0.5, rig),
                    topocoords::EnsureFailure);
}

namespace {

/// The ball-joint rig (4 joints, 1 m along x from the origin) against a fixed bar of 6 points
/// across it (along y at x = 0.45, 0.15 above), in a step over the rig's tangent (nq = 12): the
/// pair tracked and bounded, a soft nq-row pose task.
struct BallJointScene {
  BallJointChain rig;
  Eigen::Matrix3Xd bar;
  topocoords::TopologyStep<double> step;
  int chain, fixed, pair, pose;
  explicit BallJointScene(double tracking_weight = 10.0)
      : bar(3, 6), step(3 * rig.joints) {
    for (int i = 0; i < 6; ++i) bar.col(i) = Eigen::Vector3d(0.45, -0.5 + 0.2 * i, 0.15);
    chain = step.add_chain(rig.joints + 1);
    fixed = step.add_constant_chain(bar.cols());
    pair = step.add_pair_tracking(chain, fixed, tracking_weight);
    pose = step.add_kinematic_rows(3 * rig.joints, topocoords::KinematicMode::Soft, 0.0);
    step.settings().max_step = 0.05;
  }
  Eigen::MatrixXd writhe_at(const Eigen::VectorXd& q) const {
    return topocoords::writhe_matrix(rig.points(q), bar);
  }
  /// The frame loader: the rig's points and Jacobian at the ambient q, the bar.
  void load(const Eigen::VectorXd& q) {
    step.set_chain(chain, rig.points(q), rig.jacobian(q));
    step.set_chain_points(fixed, bar);
  }
  /// Three keyframes that keep the rig below the bar (no pass through it): every joint turned
  /// from the identity by a seeded tangent vector (roll, pitch, yaw) with roll in [-0.15, 0.15],
  /// pitch in [0, 0.3] (the tip bends down, away from the bar), yaw in [-0.3, 0.3]; keyframes 1
  /// and 2 store some joints as -q (the same rotation).
  std::vector<Eigen::VectorXd> keyframes(unsigned seed) const {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::vector<Eigen::VectorXd> keys;
    for (int k = 0; k < 3; ++k) {
      Eigen::VectorXd v(3 * rig.joints);
      for (int j = 0; j < rig.joints; ++j)
        v.segment<3>(3 * j) = Eigen::Vector3d(0.15 * u(rng), 0.15 * (u(rng) + 1), 0.3 * u(rng));
      keys.push_back(rig.retract(rig.identity(), v));
    }
    keys[1].segment<4>(4) *= -1;
    keys[2].segment<4>(0) *= -1;
    keys[2].segment<4>(12) *= -1;
    return keys;
  }
};

/// A space whose difference has one entry too many.
struct BrokenDifference : BallJointChain {
  Vector difference(const Vector& q_b, const Vector& q_a) const {
    Vector v = BallJointChain::difference(q_b, q_a);
    v.conservativeResize(v.size() + 1);
    v(v.size() - 1) = 0;
    return v;
  }
};

/// Installs a precondition handler that returns (the caller continues), restores on exit.
struct ReturningEnsureHandler {
  topocoords::EnsureHandler previous;
  static void ignore(const char*, const char*, const char*, int) {}
  ReturningEnsureHandler() : previous(topocoords::set_ensure_handler(&ignore)) {}
  ~ReturningEnsureHandler() { topocoords::set_ensure_handler(previous); }
  ReturningEnsureHandler(const ReturningEnsureHandler&) = delete;
  ReturningEnsureHandler& operator=(const ReturningEnsureHandler&) = delete;
};

}  // namespace

TEST_CASE("track_keyframes on unit quaternions: unit norm on every frame, every keyframe reached, "
          "the writhe follows") {
  BallJointScene s;
  const std::vector<Eigen::VectorXd> keys = s.keyframes(47);
  std::vector<std::vector<TopologyCoordinates<double>>> coords;
  topocoords::KeyframeTrackingOptions<double> opt;
  opt.frames = 30;
  opt.pose_task = s.pose;
  opt.pose_weight = 10.0;
  opt.settle_frames = 40;
  opt.settle_tolerance = 1e-6;
  for (const auto& q : keys) {
    coords.push_back({topocoords::topology_coordinates(s.writhe_at(q))});
    opt.keyframe_matrices.push_back({s.writhe_at(q)});
  }
  double max_norm_error = 0, max_writhe_dev = 0, max_step = 0, max_apply_error = 0;
  Eigen::VectorXd previous = keys[0];
  std::vector<Eigen::VectorXd> last_stepped(keys.size() - 1);
  auto load = [&s](const Eigen::VectorXd& q) { s.load(q); };
  const auto res = topocoords::track_keyframes(
      s.step, std::vector<int>{s.pair}, keys, coords, load, opt,
      [&](int seg, int f, const Eigen::VectorXd& q) {
        const auto k = static_cast<std::size_t>(seg);
        if (f == 1) previous = keys[k];  // every segment starts on its keyframe
        max_norm_error = std::max(max_norm_error, s.rig.norm_error(q));
        // q after the step is q_before ⊕ dq: the step's dq comes back through difference.
        const Eigen::VectorXd moved = s.rig.difference(q, previous);
        max_apply_error = std::max(max_apply_error, (moved - s.step.dq()).cwiseAbs().maxCoeff());
        max_step = std::max(max_step, moved.cwiseAbs().maxCoeff());
        const double t = std::min(1.0, static_cast<double>(f) / opt.frames);
        const double target = topocoords::interpolate_coordinates(coords[k][0], coords[k + 1][0], t).writhe;
        max_writhe_dev = std::max(max_writhe_dev, std::abs(s.writhe_at(q).sum() - target));
        previous = q;
        last_stepped[k] = q;
      },
      nullptr, s.rig);
  REQUIRE(res.size() == keys.size() - 1);
  CAPTURE(coords[0][0].writhe, coords[1][0].writhe, coords[2][0].writhe);
  double total_writhe_change = 0;
  for (std::size_t seg = 0; seg < res.size(); ++seg) {
    const auto& r = res[seg];
    CAPTURE(seg, r.frames, r.settle_frames, r.failed_steps, r.max_pose_gap);
    CHECK(r.ok);
    CHECK(r.failed_steps == 0);
    CHECK(r.frames == opt.frames + r.settle_frames);
    CHECK(r.max_pose_gap <= opt.settle_tolerance);
    // The snap: the keyframe exactly, in the keyframe's own representatives (-q kept).
    CHECK((r.q - keys[seg + 1]).norm() == 0);
    CHECK((s.writhe_at(r.q) - opt.keyframe_matrices[seg + 1][0]).norm() == 0);
    total_writhe_change += std::abs(coords[seg + 1][0].writhe - coords[seg][0].writhe);
  }
  // The joint-space interpolation on the space (each joint's slerp), for the record.
  double slerp_dev = 0;
  for (std::size_t seg = 0; seg + 1 < keys.size(); ++seg)
    for (int f = 1; f <= opt.frames; ++f) {
      const double t = static_cast<double>(f) / opt.frames;
      const double target =
          topocoords::interpolate_coordinates(coords[seg][0], coords[seg + 1][0], t).writhe;
      const Eigen::VectorXd qj = topocoords::interpolate_joints(keys[seg], keys[seg + 1], t, s.rig);
      slerp_dev = std::max(slerp_dev, std::abs(s.writhe_at(qj).sum() - target));
    }
  CAPTURE(max_norm_error, max_apply_error, max_step, max_writhe_dev, total_writhe_change, slerp_dev);
  CHECK(max_norm_error <= 1e-12);
  CHECK(max_apply_error <= 1e-12);
  CHECK(max_step <= 0.05 + 1e-12);  // the trust region, on the tangent
  CHECK((res[0].settle_frames > 0 || res[1].settle_frames > 0));  // settling ran on the tangent
  // The steps track the whole matrix (shape and writhe), so the writhe may lead or lag the
  // linear one: within half of what the keyframes change it.
  REQUIRE(total_writhe_change > 0.05);
  CHECK(max_writhe_dev < 0.5 * total_writhe_change);
  // The last stepped frame of each segment (before the snap) has the keyframe's writhe, up to
  // what a settle gap of <= 1e-6 rad per tangent component can change.
  for (std::size_t seg = 0; seg < res.size(); ++seg) {
    const double w = s.writhe_at(last_stepped[seg]).sum();
    CAPTURE(seg, w, coords[seg + 1][0].writhe);
    CHECK(std::abs(w - coords[seg + 1][0].writhe) <= 1e-5);
  }

  SECTION("with points_at: the caller's kinematics sees ambient unit quaternions") {
    BallJointScene c;
    auto load_c = [&c](const Eigen::VectorXd& q) { c.load(q); };
    int calls = 0, certified = 0, frames = 0;
    double trial_norm_error = 0;
    bool ambient = true;
    auto points_at = [&](const Eigen::VectorXd& q_trial, std::vector<Eigen::Matrix3Xd>& points) {
      ++calls;
      ambient = ambient && q_trial.size() == c.rig.ambient_size();
      if (q_trial.size() != c.rig.ambient_size()) return;
      trial_norm_error = std::max(trial_norm_error, c.rig.norm_error(q_trial));
      points[static_cast<std::size_t>(c.chain)] = c.rig.points(q_trial);
    };
    topocoords::KeyframeTrackingOptions<double> o = opt;
    o.pose_task = c.pose;
    const auto rc = topocoords::track_keyframes(
        c.step, std::vector<int>{c.pair}, keys, coords, load_c, o,
        [&](int, int, const Eigen::VectorXd&) {
          ++frames;
          if (c.step.report().certified) ++certified;
        },
        points_at, c.rig);
    REQUIRE(rc.size() == keys.size() - 1);
    CAPTURE(calls, certified, frames, trial_norm_error);
    for (const auto& r : rc) {
      CHECK(r.ok);
      CHECK(r.max_pose_gap <= o.settle_tolerance);
    }
    CHECK(ambient);
    CHECK(trial_norm_error <= 1e-12);
    CHECK(calls >= frames);
    CHECK(certified == frames);
  }
}

TEST_CASE("track_keyframes on a configuration space: wrong sizes fail the precondition, nothing "
          "is called") {
  BallJointScene s;
  const std::vector<Eigen::VectorXd> keys = s.keyframes(53);
  const TopologyCoordinates<double> c = topocoords::topology_coordinates(s.writhe_at(keys[0]));
  const std::vector<std::vector<TopologyCoordinates<double>>> coords{{c}, {c}, {c}};
  const std::vector<int> tasks{s.pair};
  topocoords::KeyframeTrackingOptions<double> opt;
  opt.pose_task = s.pose;
  int loads = 0, frames = 0;
  auto load = [&](const Eigen::VectorXd& q) {
    ++loads;
    s.load(q);
  };
  auto on_frame = [&](int, int, const Eigen::VectorXd&) { ++frames; };
  const Eigen::Index nq = 3 * s.rig.joints;
  // Tangent-sized keyframes (nq entries) where the space wants ambient ones (4 J).
  std::vector<Eigen::VectorXd> tangent_keys;
  for (const auto& q : keys) tangent_keys.push_back(q.head(nq));
  REQUIRE_THROWS_AS(topocoords::track_keyframes(s.step, tasks, tangent_keys, coords, load, opt,
                                                on_frame, nullptr, s.rig),
                    topocoords::EnsureFailure);
  // Ambient keyframes without the space: VectorSpace wants nq entries.
  REQUIRE_THROWS_AS(topocoords::track_keyframes(s.step, tasks, keys, coords, load, opt, on_frame),
                    topocoords::EnsureFailure);
  // A step over the ambient size (nq = 4 J) with the space (tangent 3 J).
  topocoords::TopologyStep<double> ambient_step(s.rig.ambient_size());
  REQUIRE_THROWS_AS(topocoords::track_keyframes(ambient_step, std::vector<int>{}, keys,
                                                {{}, {}, {}}, load, opt, on_frame, nullptr, s.rig),
                    topocoords::EnsureFailure);
  // Keyframes of different sizes.
  std::vector<Eigen::VectorXd> mixed = keys;
  mixed[1] = keys[1].head(nq);
  REQUIRE_THROWS_AS(topocoords::track_keyframes(s.step, tasks, mixed, coords, load, opt, on_frame,
                                                nullptr, s.rig),
                    topocoords::EnsureFailure);
  // A space whose difference does not return tangent_size(q) entries.
  const BrokenDifference broken;
  REQUIRE_THROWS_AS(topocoords::track_keyframes(s.step, tasks, keys, coords, load, opt, on_frame,
                                                nullptr, broken),
                    topocoords::EnsureFailure);
  REQUIRE_THROWS_AS(topocoords::track_keyframe_segment(s.step, tasks, {c}, {c}, keys[0], keys[1], 5,
                                                       load, s.pose, 1.0, broken),
                    topocoords::EnsureFailure);
  CHECK(loads == 0);
  CHECK(frames == 0);
  // With a handler that returns: no result (a segment: ok false, q_start, no frame), nothing
  // called, and the step never solved.
  {
    const ReturningEnsureHandler returning;
    const auto none = topocoords::track_keyframes(s.step, tasks, tangent_keys, coords, load, opt,
                                                  on_frame, nullptr, s.rig);
    CHECK(none.empty());
    const auto segment = topocoords::track_keyframe_segment(s.step, tasks, {c}, {c}, keys[0],
                                                            tangent_keys[1], 5, load, s.pose, 1.0,
                                                            s.rig);
    CHECK_FALSE(segment.ok);
    CHECK(segment.frames == 0);
    CHECK((segment.q - keys[0]).norm() == 0);
    const auto broken_segment = topocoords::track_keyframe_segment(
        s.step, tasks, {c}, {c}, keys[0], keys[1], 5, load, s.pose, 1.0, broken);
    CHECK_FALSE(broken_segment.ok);
    CHECK(broken_segment.frames == 0);
  }
  CHECK(loads == 0);
  CHECK(frames == 0);
  CHECK(std::isnan(s.step.writhe_value(s.pair)));  // no solve() yet
}
