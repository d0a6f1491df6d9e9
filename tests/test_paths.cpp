// Tests of topocoords/paths.hpp: paths across two kinematic models in one q, a user's skeleton
// given only as point positions and point Jacobians, objects, and paths as the step's chains.
//
// Oracles: each tree's own forward kinematics (chain_points), central differences of the
// paths' points over every coordinate of q (the full Jacobian, zero outside columns(p)), the
// same arm built as a KinematicTree and as a user function, and the points of update(q + dq)
// for trial_points.
#include <catch2/catch.hpp>

#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "topocoords/ensure.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/paths.hpp"
#include "topocoords/step.hpp"

namespace {

using topocoords::PathPoint;
using topocoords::Paths;
using VecX = Eigen::VectorXd;
using MatX = Eigen::MatrixXd;
using P3 = Eigen::Matrix3Xd;
using Vec3 = Eigen::Vector3d;

/// The full 3N x nq Jacobian of path p from its compact one.
MatX full_jacobian(const Paths<double>& paths, int p) {
  const MatX& J = paths.jacobian(p);
  MatX full = MatX::Zero(J.rows(), paths.num_coordinates());
  for (std::size_t j = 0; j < paths.columns(p).size(); ++j) full.col(paths.columns(p)[j]) = J.col(static_cast<Eigen::Index>(j));
  return full;
}

/// Central differences of path p's points over every coordinate of q.
MatX numeric_jacobian(Paths<double>& paths, int p, const VecX& q, double h = 1e-6) {
  const Eigen::Index n = paths.points(p).cols();
  MatX J(3 * n, q.size());
  for (Eigen::Index i = 0; i < q.size(); ++i) {
    VecX a = q, b = q;
    a(i) += h;
    b(i) -= h;
    paths.update(a);
    const P3 pa = paths.points(p);
    paths.update(b);
    const P3 pb = paths.points(p);
    const P3 d = (pa - pb) / (2 * h);
    J.col(i) = Eigen::Map<const VecX>(d.data(), 3 * n);
  }
  paths.update(q);
  return J;
}

VecX random_q(std::mt19937_64& rng, Eigen::Index n, double amplitude) {
  std::uniform_real_distribution<double> u(-amplitude, amplitude);
  VecX q(n);
  for (Eigen::Index i = 0; i < n; ++i) q(i) = u(rng);
  return q;
}

/// A planar arm of three revolute joints about z at the origin (links 0.3, 0.25, 0.2), as a
/// user function: points 0 .. 3 are the joint centres and the tip.
void planar_arm(const VecX& q, int id, Vec3& x, MatX* J) {
  const double len[3] = {0.3, 0.25, 0.2};
  x.setZero();
  double angle = 0;
  std::vector<Vec3> joints(1, Vec3::Zero());
  for (int k = 0; k < id; ++k) {
    angle += q(k);
    x += len[k] * Vec3(std::cos(angle), std::sin(angle), 0);
    joints.push_back(x);
  }
  if (J == nullptr) return;
  J->setZero(3, 3);
  for (int k = 0; k < id; ++k) {  // d x / d q_k = z x (x - joint_k)
    const Vec3 r = x - joints[static_cast<std::size_t>(k)];
    J->col(k) = Vec3(-r.y(), r.x(), 0);
  }
}

}  // namespace

TEST_CASE("paths: across two humanoids in one q, points from each tree, Jacobian by central differences") {
  topocoords::KinematicTree<double> a = topocoords::make_humanoid<double>();
  topocoords::KinematicTree<double> b;
  topocoords::add_humanoid<double>(b, topocoords::kRootLink, Eigen::Matrix3d::Identity(), Vec3(0.6, 0, 0.95));
  const Eigen::Index na = a.num_coordinates(), nb = b.num_coordinates();
  Paths<double> paths(na + nb);
  const int ma = paths.add_model(a, 0), mb = paths.add_model(b, na);
  REQUIRE(ma == 0);
  REQUIRE(mb == 1);
  // a's left shoulder - left hand (one model), and a's right hand tip - b's head top - b's left
  // hand tip (across the two characters)
  const auto arm = topocoords::point_path(a, a.find_link("l_shoulder"), a.find_link("l_hand_tip"));
  const int p_arm = paths.add_path(ma, arm);
  const int p_across = paths.add_path({PathPoint<double>{ma, a.find_link("r_hand_tip")},
                                       PathPoint<double>{mb, b.find_link("head_top"), Vec3(0, 0, 0.02)},
                                       PathPoint<double>{mb, b.find_link("l_hand_tip")}});
  REQUIRE(p_arm >= 0);
  REQUIRE(p_across >= 0);
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 3; ++trial) {
    const VecX q = random_q(rng, na + nb, 0.5);
    REQUIRE(paths.update(q));
    const auto sa = topocoords::forward_kinematics(a, VecX(q.head(na)));
    const auto sb = topocoords::forward_kinematics(b, VecX(q.tail(nb)));
    CHECK(paths.points(p_arm).isApprox(topocoords::chain_points(sa, arm), 1e-15));
    const P3& across = paths.points(p_across);
    CHECK((across.col(0) - sa.origin[static_cast<std::size_t>(a.find_link("r_hand_tip"))]).norm() <= 1e-15);
    const int head = b.find_link("head_top");
    CHECK((across.col(1) - (sb.origin[static_cast<std::size_t>(head)] +
                            sb.rotation[static_cast<std::size_t>(head)] * Vec3(0, 0, 0.02))).norm() <= 1e-15);
    for (int p : {p_arm, p_across}) {
      const MatX numeric = numeric_jacobian(paths, p, q);
      const MatX analytic = full_jacobian(paths, p);
      CAPTURE(trial, p, (numeric - analytic).cwiseAbs().maxCoeff());
      CHECK((numeric - analytic).cwiseAbs().maxCoeff() <= 1e-8);
    }
    // the across path moves with coordinates of both characters, the arm with a's only
    const auto& cols = paths.columns(p_across);
    CHECK(std::any_of(cols.begin(), cols.end(), [&](int c) { return c < na; }));
    CHECK(std::any_of(cols.begin(), cols.end(), [&](int c) { return c >= na; }));
    for (int c : paths.columns(p_arm)) CHECK(c < na);
  }
}

TEST_CASE("paths: a user's skeleton given as points and point Jacobians equals the same arm as a tree") {
  topocoords::KinematicTree<double> tree;
  const int l0 = tree.add_revolute(topocoords::kRootLink, Vec3::Zero(), Vec3::UnitZ(), "j0");
  const int l1 = tree.add_revolute(l0, Vec3(0.3, 0, 0), Vec3::UnitZ(), "j1");
  const int l2 = tree.add_revolute(l1, Vec3(0.25, 0, 0), Vec3::UnitZ(), "j2");
  const int tip = tree.add_fixed(l2, Vec3(0.2, 0, 0), "tip");
  // q = [tree arm (3) | user arm (3)]
  Paths<double> paths(6);
  const int mt = paths.add_model(tree, 0);
  const int mu = paths.add_model(3, 3, planar_arm);
  const int pt = paths.add_path(mt, topocoords::link_chain(tree, {l0, l1, l2, tip}));
  const int pu = paths.add_path(mu, std::vector<int>{0, 1, 2, 3});
  REQUIRE(pt >= 0);
  REQUIRE(pu >= 0);
  CHECK(paths.columns(pu) == std::vector<int>{3, 4, 5});
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 4; ++trial) {
    VecX q(6);
    q.head(3) = random_q(rng, 3, 1.5);
    q.tail(3) = q.head(3);
    REQUIRE(paths.update(q));
    CHECK((paths.points(pt) - paths.points(pu)).cwiseAbs().maxCoeff() <= 1e-15);
    CHECK((paths.jacobian(pt) - paths.jacobian(pu)).cwiseAbs().maxCoeff() <= 1e-14);
    CHECK((numeric_jacobian(paths, pu, q) - full_jacobian(paths, pu)).cwiseAbs().maxCoeff() <= 1e-8);
  }
}

TEST_CASE("paths: as the step's chains, with an object, trial_points certify on the paths' kinematics") {
  // two serial bodies side by side in one q, and a rigid rod across in front of them
  topocoords::KinematicTree<double> left = topocoords::make_serial_body<double>(6, topocoords::JointType::Universal);
  topocoords::KinematicTree<double> right = topocoords::make_serial_body<double>(6, topocoords::JointType::Universal);
  const Eigen::Index n = left.num_coordinates();
  Paths<double> paths(2 * n);
  const int ml = paths.add_model(left, 0), mr = paths.add_model(right, n);
  const auto chain_of = [](const topocoords::KinematicTree<double>& t) {
    return topocoords::point_path(t, 0, t.num_links() - 1);
  };
  const int pl = paths.add_path(ml, chain_of(left));
  // the right body is shifted by its points' local offset: the same links, 0.08 m aside in y
  std::vector<PathPoint<double>> shifted;
  const auto right_chain = chain_of(right);
  for (const auto& p : right_chain.points()) shifted.push_back({mr, p.link, p.local + Vec3(0, 0.08, 0)});
  const int pr = paths.add_path(shifted);
  P3 rod(3, 2);
  rod << 0.3, 0.3, -0.2, 0.3, 0.1, 0.1;
  const int po = paths.add_object(rod);
  REQUIRE(po >= 0);
  CHECK(paths.columns(po).empty());

  topocoords::TopologyStep<double> step(2 * n);
  const int cl = paths.add_chain_to(step, pl), cr = paths.add_chain_to(step, pr), co = paths.add_chain_to(step, po);
  const int task = step.add_pair_tracking(cl, cr);
  step.add_guard_pair(cl, co);
  VecX q = VecX::Constant(2 * n, 0.05);
  REQUIRE(paths.update(q));
  paths.set_chains(step);
  step.set_target(task, topocoords::TopologyCoordinates<double>{0.3, 0.0, Eigen::Vector2d::Zero()});
  auto points_at = [&paths](const VecX& qt, std::vector<P3>& points) { paths.trial_points(qt, points); };
  const VecX dq = step.solve(q, points_at);
  CAPTURE(topocoords::to_string(step.report().status));
  REQUIRE(step.report().status == topocoords::StepStatus::Solved);
  CHECK(step.report().certified);
  CHECK(dq.norm() > 0);
  // trial_points is update's points at q + dq, and leaves the paths' own points as they were
  std::vector<P3> trial(3);
  const P3 before = paths.points(pl);
  paths.trial_points(q + dq, trial);
  CHECK(paths.points(pl) == before);
  REQUIRE(paths.update(q + dq));
  CHECK(trial[static_cast<std::size_t>(cl)] == paths.points(pl));
  CHECK(trial[static_cast<std::size_t>(cr)] == paths.points(pr));
  CHECK(trial[static_cast<std::size_t>(co)] == rod);
  // a caller-moved object
  P3 moved = rod;
  moved.row(2).array() += 0.05;
  REQUIRE(paths.set_object_points(po, moved));
  paths.set_chains(step);
  step.solve(q + dq);
  CHECK(step.report().status == topocoords::StepStatus::Solved);
}

TEST_CASE("paths: bad input") {
  topocoords::KinematicTree<double> tree = topocoords::make_serial_body<double>(3, topocoords::JointType::Revolute);
  const Eigen::Index n = tree.num_coordinates();
  Paths<double> paths(n);
  // programming errors: TOPOCOORDS_ENSURE (the test main's handler throws)
  CHECK_THROWS_AS(paths.add_model(tree, 1), topocoords::EnsureFailure);  // does not fit in q
  CHECK_THROWS_AS(paths.add_model(2, n - 1, planar_arm), topocoords::EnsureFailure);
  CHECK_THROWS_AS(paths.add_model(1, 0, Paths<double>::PointFunction()), topocoords::EnsureFailure);
  const int m = paths.add_model(tree, 0);
  CHECK_THROWS_AS(paths.add_path({PathPoint<double>{m, 0}}), topocoords::EnsureFailure);  // one point
  CHECK_THROWS_AS(paths.add_path({PathPoint<double>{m, 0}, PathPoint<double>{m, 99}}), topocoords::EnsureFailure);
  CHECK_THROWS_AS(paths.add_path({PathPoint<double>{m, 0}, PathPoint<double>{7, 1}}), topocoords::EnsureFailure);
  CHECK_THROWS_AS(paths.add_path({PathPoint<double>{m, 0}, PathPoint<double>{m, 1, Vec3(0, std::nan(""), 0)}}),
                  topocoords::EnsureFailure);
  CHECK_THROWS_AS(paths.add_object(P3::Zero(3, 1)), topocoords::EnsureFailure);
  const int p = paths.add_path(m, topocoords::point_path(tree, 0, tree.num_links() - 1));
  const int o = paths.add_object(P3::Zero(3, 2));
  CHECK_THROWS_AS(paths.set_object_points(p, P3::Zero(3, 2)), topocoords::EnsureFailure);  // not an object
  CHECK_THROWS_AS(paths.set_object_points(o, P3::Zero(3, 3)), topocoords::EnsureFailure);  // shape
  // a q of another size changes nothing
  const VecX q = VecX::Constant(n, 0.1);
  REQUIRE(paths.update(q));
  const P3 before = paths.points(p);
  CHECK_FALSE(paths.update(VecX::Zero(n + 1)));
  CHECK(paths.points(p) == before);
  // a user function's NaN reaches the step as bad data: InvalidInput, dq = 0
  Paths<double> user(3);
  const int mu = user.add_model(3, 0, [](const VecX& qm, int id, Vec3& x, MatX* J) {
    planar_arm(qm, id, x, J);
    if (id == 2) x.x() = std::numeric_limits<double>::quiet_NaN();
  });
  const int pu = user.add_path(mu, std::vector<int>{0, 1, 2, 3});
  const int po = user.add_object(P3::Constant(3, 2, 1.0));
  topocoords::TopologyStep<double> step(3);
  const int ca = user.add_chain_to(step, pu), cb = user.add_chain_to(step, po);
  step.add_guard_pair(ca, cb);
  REQUIRE(user.update(VecX::Zero(3)));
  user.set_chains(step);
  const VecX dq = step.solve(VecX::Zero(3));
  CHECK(step.report().status == topocoords::StepStatus::InvalidInput);
  CHECK(dq.isZero(0));
}
