// Tests of the contact safety of topocoords/step.hpp: general inequality rows, the distance
// guard (safe by default on every pair a task names), capsule radii, the certification of each
// step on the real motion (forward kinematics through solve(q, points_at)), StartsInContact, bad
// input, no allocation after warm-up, a randomised sweep of 500 scenes, and self pairs (one chain
// against itself: self-writhe tracking and bounds, the guard on its non-neighbouring segments).
//
// Oracles: the chains' points from forward kinematics after applying dq (never the step's own
// values), swept_contact between consecutive frames (a certified lower bound of the distance of
// the linearly interpolated motion), writhe_matrix of those points, a counting operator new.
#include <catch2/catch.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>
#include <vector>

#include "support/counting_new.hpp"
#include "support/serial_chains.hpp"
#include "support/test_counts.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

using topocoords::KinematicMode;
using topocoords::StepStatus;
using topocoords::TopologyCoordinates;
using topocoords::TopologyStep;
using topocoords_test::SerialChains;
using MatX = Eigen::MatrixXd;
using VecX = Eigen::VectorXd;
using Vec3 = Eigen::Vector3d;
using P3 = Eigen::Matrix3Xd;

VecX random_q(std::mt19937_64& rng, Eigen::Index n, double amplitude) {
  std::uniform_real_distribution<double> u(-amplitude, amplitude);
  VecX q(n);
  for (Eigen::Index i = 0; i < n; ++i) q(i) = u(rng);
  return q;
}

/// The forward kinematics of a scene as the step's points_at callback.
struct SceneKinematics {
  SerialChains* scene;
  void operator()(const VecX& q, std::vector<P3>& points) const {
    scene->fk(q);
    for (std::size_t k = 0; k < scene->chains.size(); ++k) points[k] = scene->points(k);
  }
};

/// Runs `frames` steps of two straight, parallel, coplanar chains tracking a twisted target whose
/// writhe is ramped up (the situation of issue 13); returns swept contacts (lower bound of the
/// swept distance below `contact`) and the smallest lower bound.
struct CoplanarRun {
  int contacts = 0;
  int not_solved = 0;
  double min_distance = std::numeric_limits<double>::infinity();
};
CoplanarRun coplanar_twist(unsigned seed, bool guarded, int frames, double contact = 1e-6) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  SerialChains sc({10, 10}, {Vec3(0, 0, 0), Vec3(0.05, 0, 0)});
  VecX q = VecX::Zero(sc.nq());
  TopologyStep<double> step(sc.nq());
  step.settings().guard.enabled = guarded;
  step.settings().certify.enabled = guarded;
  const int a = step.add_chain(sc.chains[0].size()), b = step.add_chain(sc.chains[1].size());
  const int task = step.add_pair_tracking(a, b);
  TopologyCoordinates<double> target;
  target.writhe = 1.0 + 0.5 * u(rng);
  target.density = 0.5 * u(rng);
  target.center = Eigen::Vector2d(2 * u(rng), 2 * u(rng));
  sc.fk(q);
  P3 A0 = sc.points(0), B0 = sc.points(1);
  CoplanarRun out;
  for (int f = 1; f <= frames; ++f) {
    TopologyCoordinates<double> c = target;
    c.writhe *= static_cast<double>(f) / frames;
    step.set_chain(a, A0, sc.jacobian(0));
    step.set_chain(b, B0, sc.jacobian(1));
    step.set_target(task, c);
    q += step.solve(q);
    if (step.report().status != StepStatus::Solved) ++out.not_solved;
    sc.fk(q);
    const P3 A1 = sc.points(0), B1 = sc.points(1);
    const auto r = topocoords::swept_contact(A0, A1, B0, B1, contact);
    out.min_distance = std::min(out.min_distance, r.lower_bound);
    if (r.contact) ++out.contacts;
    A0 = A1;
    B0 = B1;
  }
  return out;
}

/// Swept motion of one chain from A0 to A1 (3 x N each) against itself over the non-neighbouring
/// segment pairs (i, j), j >= i + 2: segment i against the sub-chain from segment i + 2 on, by
/// swept_contact (an oracle independent of the step). Returns the smallest certified lower bound
/// of the distance and counts the segments i with a contact (lower bound <= radius).
double self_swept_clearance(const P3& A0, const P3& A1, double radius, int& contacts) {
  const Eigen::Index N = A0.cols();
  double lower = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i + 3 < N; ++i) {
    const auto r = topocoords::swept_contact(A0.middleCols(i, 2), A1.middleCols(i, 2), A0.middleCols(i + 2, N - i - 2),
                                             A1.middleCols(i + 2, N - i - 2), radius);
    lower = std::min(lower, r.lower_bound);
    if (r.contact) ++contacts;
  }
  return lower;
}

/// One chain of `segments` universal joints standing along z from a gently curved start (seeded),
/// its self-writhe tracked towards `target` (weight 10) with the self guard on or opted out,
/// solved with the forward kinematics as points_at, until |w_self - target| < 0.02 or `frames`
/// frames. w_self = self_writhe / 2: each non-neighbouring segment pair once.
struct SelfRun {
  int frames = 0, contacts = 0, not_solved = 0;
  double writhe = 0, clearance = std::numeric_limits<double>::infinity();
};
SelfRun self_writhe_run(int segments, double target, bool guarded, int frames, double radius = 0) {
  SerialChains sc({segments}, {Vec3(0, 0, 0)});
  std::mt19937_64 rng(5);
  VecX q = random_q(rng, sc.nq(), 0.05);
  TopologyStep<double> step(sc.nq());
  const int c = step.add_chain(sc.chains[0].size());
  step.set_chain_radius(c, radius);
  const int task = step.add_self_writhe_tracking(c, 10.0);
  CHECK(step.distance_guarded(c, c));  // safe by default
  if (!guarded) step.set_distance_guard(c, c, false);
  CHECK(step.distance_guarded(c, c) == guarded);
  sc.fk(q);
  P3 A0 = sc.points(0);
  SelfRun out;
  for (int f = 0; f < frames; ++f) {
    out.frames = f + 1;  // frames solved
    step.set_chain(c, A0, sc.jacobian(0));
    step.set_writhe_target(task, target);
    q += step.solve(q, SceneKinematics{&sc});
    if (step.report().status != StepStatus::Solved) ++out.not_solved;
    sc.fk(q);
    const P3 A1 = sc.points(0);
    out.clearance = std::min(out.clearance, self_swept_clearance(A0, A1, 2 * radius + 1e-6, out.contacts));
    A0 = A1;
    out.writhe = topocoords::self_writhe(A0) / 2;
    if (std::abs(out.writhe - target) < 0.02) break;
  }
  return out;
}

}  // namespace

TEST_CASE("step guard: coplanar parallel chains twisted by pair tracking never pass through") {
  // 40 runs; TOPOCOORDS_TEST_COPLANAR_RUNS overrides the count (CI's sanitizer build runs fewer).
  const auto runs =
      static_cast<unsigned>(topocoords_test::env_count("TOPOCOORDS_TEST_COPLANAR_RUNS", 40, 1, 40));
  int unguarded = 0, guarded = 0;
  double min_guarded = std::numeric_limits<double>::infinity();
  for (unsigned seed = 0; seed < runs; ++seed) {
    unguarded += coplanar_twist(seed, false, 300).contacts;
    const CoplanarRun g = coplanar_twist(seed, true, 300);
    guarded += g.contacts;
    min_guarded = std::min(min_guarded, g.min_distance);
    CHECK(g.not_solved == 0);
  }
  CAPTURE(unguarded, guarded, min_guarded);
  // the situation is real: without the guard the chains cross (9 contacts in the 40 runs; a
  // shortened run may have none)
  if (runs >= 40) CHECK(unguarded > 0);
  CHECK(guarded == 0);
  // the swept motion keeps r_a + r_b + clearance * margin = 0.005 (default margin 0.01)
  CHECK(min_guarded >= 0.005 * (1 - 1e-4));
}

TEST_CASE("step guard: a writhe task and a writhe bound on a pair no guard names hold on actual values") {
  // Writhe tracking pulls the pair towards w = 1.5 while a writhe bound of 0.5 holds it back; no
  // add_guard_pair: the pair is guarded because a task names it (safe by default).
  for (bool opt_out : {false, true}) {
    SerialChains sc({8, 8}, {Vec3(0, 0, 0), Vec3(0.05, 0, 0)});
    std::mt19937_64 rng(11);
    TopologyStep<double> step(sc.nq());
    const int a = step.add_chain(sc.chains[0].size()), b = step.add_chain(sc.chains[1].size());
    const int w = step.add_writhe_tracking({{a, b}}, {1.0});
    step.add_writhe_bound(a, b, 0.5);
    if (opt_out) {
      step.settings().guard.enabled = false;
      step.settings().certify.enabled = false;
    }
    CHECK(step.distance_guarded(a, b) == !opt_out);
    VecX q = random_q(rng, sc.nq(), 0.02);
    sc.fk(q);
    P3 A0 = sc.points(0), B0 = sc.points(1);
    double worst = 0;
    int contacts = 0;
    for (int f = 0; f < 150; ++f) {
      step.set_chain(a, A0, sc.jacobian(0));
      step.set_chain(b, B0, sc.jacobian(1));
      step.set_writhe_target(w, 1.5);
      q += step.solve(q, SceneKinematics{&sc});
      sc.fk(q);
      const P3 A1 = sc.points(0), B1 = sc.points(1);
      worst = std::max(worst, std::abs(topocoords::writhe_matrix(A1, B1).sum()));
      if (topocoords::swept_contact(A0, A1, B0, B1, 1e-6).contact) ++contacts;
      A0 = A1;
      B0 = B1;
    }
    CAPTURE(opt_out, worst, contacts);
    if (!opt_out) {
      CHECK(worst <= 0.5);  // exactly: certified on the actual points
      CHECK(worst >= 0.45);
      CHECK(contacts == 0);
    } else {
      CHECK(worst > 0.5);  // linearised only: second-order slack (or worse) above the bound
    }
  }
}

TEST_CASE("step guard: capsules of radius r keep r_a + r_b + margin apart, certified on the swept motion") {
  SerialChains sc({8, 8}, {Vec3(0, 0, 0), Vec3(0.12, 0, 0)});
  TopologyStep<double> step(sc.nq());
  const int a = step.add_chain(sc.chains[0].size()), b = step.add_chain(sc.chains[1].size());
  step.set_chain_radius(a, 0.03);
  step.set_chain_radius(b, 0.02);
  CHECK(step.chain_radius(a) == 0.03);
  const int w = step.add_writhe_tracking({{a, b}}, {1.0}, 10.0);
  VecX q = VecX::Zero(sc.nq());
  sc.fk(q);
  P3 A0 = sc.points(0), B0 = sc.points(1);
  double min_lower = std::numeric_limits<double>::infinity();
  double final_w = 0;
  for (int f = 0; f < 200; ++f) {
    step.set_chain(a, A0, sc.jacobian(0));
    step.set_chain(b, B0, sc.jacobian(1));
    step.set_writhe_target(w, std::min(1.0, 0.01 * f));
    q += step.solve(q, SceneKinematics{&sc});
    CHECK(step.report().certified);
    sc.fk(q);
    const P3 A1 = sc.points(0), B1 = sc.points(1);
    min_lower = std::min(min_lower, topocoords::swept_contact(A0, A1, B0, B1).lower_bound);
    final_w = topocoords::writhe_matrix(A1, B1).sum();
    A0 = A1;
    B0 = B1;
  }
  CAPTURE(min_lower, final_w);
  CHECK(min_lower >= 0.05 + 0.5 * 0.01 - 1e-9);  // r_a + r_b + clearance * margin
  CHECK(final_w >= 0.5);                          // and the task still twisted them
}

TEST_CASE("step guard: inequality rows, hard and soft, with infinite sides") {
  // One chain standing along z; a soft kinematic row drags its tip down and sideways; a hard
  // inequality row keeps the tip above z = 0.6 ("a floor"), a row with both sides infinite
  // constrains nothing.
  SerialChains sc({8}, {Vec3(0, 0, 0)});
  const Eigen::Index n = sc.nq();
  for (KinematicMode mode : {KinematicMode::Hard, KinematicMode::Soft}) {
    TopologyStep<double> step(n);
    step.settings().max_step = 0.02;  // the row is linear: keep the second-order error small
    const int c = step.add_chain(sc.chains[0].size());
    const int pull = step.add_kinematic_rows(3, KinematicMode::Soft, 100.0);
    const int floor = step.add_inequality_rows(2, mode, 1e3);
    VecX q = VecX::Constant(n, 0.05);
    double lowest = 1e9, worst_linear = -1e9;
    int active = 0;
    for (int f = 0; f < 80; ++f) {
      sc.fk(q);
      const P3 P = sc.points(0);
      const MatX J = sc.jacobian(0);
      step.set_chain(c, P, J);
      const Eigen::Index tip = P.cols() - 1;
      const MatX Jtip = J.middleRows(3 * tip, 3);
      step.set_kinematic_rows(pull, Jtip, Vec3(0.3, 0.0, -0.3));
      MatX K(2, n);
      K.row(0) = Jtip.row(2);
      K.row(1) = Jtip.row(0);
      Eigen::Vector2d lo(0.6 - P(2, tip), -std::numeric_limits<double>::infinity());
      Eigen::Vector2d hi(std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity());
      step.set_inequality_rows(floor, K, lo, hi);
      const VecX dq = step.solve(q);
      REQUIRE(step.report().status == StepStatus::Solved);
      worst_linear = std::max(worst_linear, lo(0) - K.row(0).dot(dq));
      active += static_cast<int>(step.report().active_inequality);
      q += dq;
      sc.fk(q);
      lowest = std::min(lowest, sc.points(0)(2, tip));
    }
    CAPTURE(static_cast<int>(mode), lowest, worst_linear, active);
    if (mode == KinematicMode::Hard) {
      CHECK(worst_linear <= 1e-9);  // the linear row holds
      CHECK(lowest >= 0.6 - 0.01);  // and the real tip stays near the floor (second order)
      CHECK(active > 0);
      CHECK(step.report().inequality_residual <= 1e-9);
    } else {
      CHECK(lowest < 0.6);    // a penalty, not a wall
      CHECK(lowest > 0.45);   // but a strong one
    }
  }
}

TEST_CASE("step guard: hard inequality rows that cannot hold relax the frame (KinematicsRelaxed)") {
  SerialChains sc({4}, {Vec3(0, 0, 0)});
  TopologyStep<double> step(sc.nq());
  const int c = step.add_chain(sc.chains[0].size());
  const int rows = step.add_inequality_rows(1);
  sc.fk(VecX::Zero(sc.nq()));
  step.set_chain(c, sc.points(0), sc.jacobian(0));
  MatX K = MatX::Zero(1, sc.nq());
  K(0, 0) = 1;
  step.set_inequality_rows(rows, K, Eigen::VectorXd::Constant(1, 5.0), Eigen::VectorXd::Constant(1, 6.0));
  const VecX dq = step.solve(VecX::Zero(sc.nq()));
  CHECK(step.report().status == StepStatus::KinematicsRelaxed);
  CHECK(dq(0) == Approx(step.settings().max_step));  // as far towards the row as the box allows
}

TEST_CASE("step guard: chains that start in contact get StartsInContact and are pushed apart") {
  // Two chains crossing: chain 1 is bent so that it passes through chain 0.
  SerialChains sc({6, 6}, {Vec3(0, 0, 0), Vec3(0.15, 0, 0)});
  VecX q = VecX::Zero(sc.nq());
  // bend chain 1's first joint towards chain 0 until its segments cross chain 0's line
  q(sc.chains[1].coordinates().front()) = 0.0;
  q(sc.chains[1].coordinates().front() + 1) = -0.5;
  sc.fk(q);
  double d0 = topocoords::chain_distance(sc.points(0), sc.points(1));
  for (double bend = -0.5; d0 > 1e-3 && bend > -1.5; bend -= 0.05) {
    q(sc.chains[1].coordinates().front() + 1) = bend;
    sc.fk(q);
    d0 = topocoords::chain_distance(sc.points(0), sc.points(1));
  }
  if (d0 > 1e-3) {
    q(sc.chains[1].coordinates().front() + 1) = 0.5;
    sc.fk(q);
    d0 = topocoords::chain_distance(sc.points(0), sc.points(1));
  }
  TopologyStep<double> step(sc.nq());
  const int a = step.add_chain(sc.chains[0].size()), b = step.add_chain(sc.chains[1].size());
  step.set_chain_radius(a, 0.02);
  step.set_chain_radius(b, 0.02);
  step.add_guard_pair(a, b);
  double previous = d0;
  for (int f = 0; f < 30; ++f) {
    sc.fk(q);
    step.set_chain(a, sc.points(0), sc.jacobian(0));
    step.set_chain(b, sc.points(1), sc.jacobian(1));
    q += step.solve(q, SceneKinematics{&sc});
    if (f == 0) {
      CHECK(step.report().status == StepStatus::StartsInContact);
      CHECK(step.report().contacts_at_start > 0);
    }
    sc.fk(q);
    const double d = topocoords::chain_distance(sc.points(0), sc.points(1));
    CHECK(d >= previous - 1e-9);  // never closer
    previous = d;
  }
  CAPTURE(d0, previous);
  CHECK(previous >= 0.04);  // pushed out of contact (r_a + r_b)
}

namespace {

/// A chain standing up (6 segments of 0.1 m, capsules 0.02 m) and a bar (a constant chain, the
/// same radius) across it at height 0.45 m that moves in by 2 mm a frame from 0.10 m to 0.01 m
/// (in front of the chain's line: it must bend away), then stays. The bar's points are set at
/// the end of each frame's motion (docs/step.md, "Partners that move on their own"). Returns
/// the smallest gap (distance - 0.04) at the frames' ends and the swept contacts.
struct PushedRun {
  double min_gap = 1e9;
  int contacts = 0;
};
PushedRun pushed_by_partner(double recover) {
  SerialChains sc({6}, {Vec3(0, 0, 0)});
  VecX q = VecX::Zero(sc.nq());
  TopologyStep<double> step(sc.nq());
  const int a = step.add_chain(sc.chains[0].size()), bar = step.add_constant_chain(2);
  step.set_chain_radius(a, 0.02);
  step.set_chain_radius(bar, 0.02);
  step.add_guard_pair(a, bar);
  step.settings().guard.recover = recover;
  sc.fk(q);
  // the chain's line, and the bar across it
  const P3 P0 = sc.points(0);
  const Vec3 along = (P0.col(P0.cols() - 1) - P0.col(0)).normalized();
  const Vec3 side = along.unitOrthogonal(), away = along.cross(side);
  const Vec3 at = P0.col(0) + 0.45 * along;
  const auto bar_at = [&](double x) {
    P3 B(3, 2);
    B.col(0) = at + x * away - 0.2 * side;
    B.col(1) = at + x * away + 0.2 * side;
    return B;
  };
  PushedRun out;
  double x = 0.10;
  P3 chain_prev = P0, bar_prev = bar_at(x);
  for (int f = 0; f < 80; ++f) {
    x = std::max(0.01, x - 0.002);
    const P3 B = bar_at(x);
    sc.fk(q);
    step.set_chain(a, sc.points(0), sc.jacobian(0));
    step.set_chain_points(bar, B);
    q += step.solve(q, SceneKinematics{&sc});
    sc.fk(q);
    const P3 now = sc.points(0);
    out.min_gap = std::min(out.min_gap, topocoords::chain_distance(now, B) - 0.04);
    out.contacts += topocoords::swept_contact(chain_prev, now, bar_prev, B, 0.04).contact ? 1 : 0;
    chain_prev = now;
    bar_prev = B;
  }
  return out;
}

}  // namespace

TEST_CASE("step guard: a partner that moves in erodes the margin under 'not closer', recover keeps it") {
  // GuardSettings::recover = 0 (the default): each frame the bar comes 2 mm closer and the row
  // only forbids the chain to close in further, so the gap shrinks by the bar's motion until
  // the capsules touch. recover = 0.5: the row asks the chain to step back by half the deficit,
  // and the gap settles near margin - 2 mm with no contact.
  const PushedRun eroded = pushed_by_partner(0.0), kept = pushed_by_partner(0.5);
  INFO("not closer: min gap " << eroded.min_gap << ", contacts " << eroded.contacts << "; recover 0.5: min gap "
                              << kept.min_gap << ", contacts " << kept.contacts);
  CHECK(eroded.min_gap < 0.003);
  CHECK(kept.min_gap > 0.006);
  CHECK(kept.contacts == 0);
}

TEST_CASE("step guard: bad radii, rows and bounds are InvalidInput and change nothing") {
  SerialChains sc({4, 4}, {Vec3(0, 0, 0), Vec3(0.2, 0, 0)});
  const VecX q = VecX::Zero(sc.nq());
  sc.fk(q);
  auto fresh = [&](TopologyStep<double>& step) {
    const int a = step.add_chain(sc.chains[0].size()), b = step.add_chain(sc.chains[1].size());
    step.set_chain(a, sc.points(0), sc.jacobian(0));
    step.set_chain(b, sc.points(1), sc.jacobian(1));
    step.add_guard_pair(a, b);
    return a;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  {
    TopologyStep<double> step(sc.nq());
    const int a = fresh(step);
    step.set_chain_radius(a, nan);
    CHECK(step.solve(q).isZero());
    CHECK(step.report().status == StepStatus::InvalidInput);
    step.set_chain_radius(a, -0.1);
    step.solve(q);
    CHECK(step.report().status == StepStatus::InvalidInput);
    step.set_chain_radius(a, 0.01);
    step.solve(q);
    CHECK(step.report().status == StepStatus::Solved);
  }
  {
    TopologyStep<double> step(sc.nq());
    fresh(step);
    const int rows = step.add_inequality_rows(1);
    MatX K = MatX::Zero(1, sc.nq());
    step.set_inequality_rows(rows, K, VecX::Constant(1, nan), VecX::Constant(1, 1.0));
    CHECK(step.solve(q).isZero());
    CHECK(step.report().status == StepStatus::InvalidInput);
    step.set_inequality_rows(rows, K, VecX::Constant(1, 2.0), VecX::Constant(1, 1.0));  // lower > upper
    step.solve(q);
    CHECK(step.report().status == StepStatus::InvalidInput);
    K(0, 0) = nan;
    step.set_inequality_rows(rows, K, VecX::Constant(1, -1.0), VecX::Constant(1, 1.0));
    step.solve(q);
    CHECK(step.report().status == StepStatus::InvalidInput);
    K(0, 0) = 1;
    step.set_inequality_rows(rows, K, VecX::Constant(1, -1.0), VecX::Constant(1, 1.0));
    step.solve(q);
    CHECK(step.report().status == StepStatus::Solved);
  }
  {
    TopologyStep<double> step(sc.nq());
    fresh(step);
    step.settings().guard.margin = nan;
    step.solve(q);
    CHECK(step.report().status == StepStatus::InvalidInput);
    step.settings().guard.margin = 0.01;
    step.settings().guard.damping = 0;
    step.solve(q);
    CHECK(step.report().status == StepStatus::InvalidInput);
    step.settings().guard.damping = 0.5;
    for (const double recover : {-0.1, 1.5, nan}) {
      step.settings().guard.recover = recover;
      step.solve(q);
      CHECK(step.report().status == StepStatus::InvalidInput);
    }
    step.settings().guard.recover = 0;
    step.solve(q);
    CHECK(step.report().status == StepStatus::Solved);
  }
}

TEST_CASE("step guard: a callback that returns bad points shrinks the step to zero, never passes it") {
  SerialChains sc({4, 4}, {Vec3(0, 0, 0), Vec3(0.2, 0, 0)});
  VecX q = VecX::Zero(sc.nq());
  sc.fk(q);
  TopologyStep<double> step(sc.nq());
  const int a = step.add_chain(sc.chains[0].size()), b = step.add_chain(sc.chains[1].size());
  const int w = step.add_writhe_tracking({{a, b}}, {1.0});
  step.set_chain(a, sc.points(0), sc.jacobian(0));
  step.set_chain(b, sc.points(1), sc.jacobian(1));
  step.set_writhe_target(w, 1.0);
  const VecX dq = step.solve(q, [](const VecX&, std::vector<P3>& points) {
    points[0](0, 0) = std::numeric_limits<double>::quiet_NaN();
  });
  CHECK(step.report().status == StepStatus::NoSafeStep);
  CHECK(dq.isZero());
  CHECK(step.report().step_scale == 0);
}

TEST_CASE("step guard: no allocation after warm-up with guards, inequality rows and certification") {
  SerialChains sc({8, 8}, {Vec3(0, 0, 0), Vec3(0.06, 0, 0)});
  std::mt19937_64 rng(3);
  VecX q = random_q(rng, sc.nq(), 0.05);
  TopologyStep<double> step(sc.nq());
  const int a = step.add_chain(sc.chains[0].size()), b = step.add_chain(sc.chains[1].size());
  step.set_chain_radius(a, 0.01);
  const int w = step.add_writhe_tracking({{a, b}}, {1.0}, 5.0);
  step.add_writhe_bound(a, b, 0.8);
  const int rows = step.add_inequality_rows(1, KinematicMode::Soft, 10.0);
  MatX K = MatX::Zero(1, sc.nq());
  K(0, 0) = 1;
  const VecX lo = VecX::Constant(1, -0.01), hi = VecX::Constant(1, 0.01);
  MatX Ja, Jb;
  P3 Pa, Pb;
  std::vector<P3> scratch;
  auto frame = [&](bool callback) {
    sc.fk(q);
    Pa = sc.points(0);
    Pb = sc.points(1);
    Ja = sc.jacobian(0);
    Jb = sc.jacobian(1);
    step.set_chain(a, Pa, Ja);
    step.set_chain(b, Pb, Jb);
    step.set_writhe_target(w, 1.0);
    step.set_inequality_rows(rows, K, lo, hi);
    const long before = g_new_calls;
    if (callback) {
      q += step.solve(q, [](const VecX&, std::vector<P3>&) {});  // points unchanged: dq is certified on them
    } else {
      q += step.solve(q);
    }
    return g_new_calls - before;
  };
  for (int f = 0; f < 5; ++f) frame(f % 2 == 1);
  long allocations = 0;
  for (int f = 0; f < 20; ++f) allocations += frame(f % 2 == 1);
  CHECK(allocations == 0);
}

TEST_CASE("step guard: 500 random scenes, 300 steps each: no swept contact, every hard bound on actual values") {
  // Two or three serial chains of 6-16 segments from random non-intersecting starts (a third of
  // them straight, parallel and coplanar), random tasks: pair tracking to random coordinates,
  // writhe tracking against writhe bounds, random radii. TOPOCOORDS_TEST_SCENES overrides the
  // count (the sanitizer preset runs fewer).
  const int scenes = topocoords_test::env_count("TOPOCOORDS_TEST_SCENES", 500, 1, 500);
  int contacts = 0, bound_violations = 0, penetration_violations = 0, stalls = 0, no_safe = 0;
  long steps = 0, failed_swept = 0, failed_penetration = 0, failed_bound = 0, resolves = 0;
  double min_clearance = std::numeric_limits<double>::infinity();
  for (int scene = 0; scene < scenes; ++scene) {
    std::mt19937_64 rng(static_cast<unsigned>(1000 + scene));
    std::uniform_real_distribution<double> u(0, 1);
    const int count = u(rng) < 0.5 ? 2 : 3;
    const bool coplanar = scene % 3 == 0;
    std::vector<int> segments;
    std::vector<Vec3> roots;
    for (int k = 0; k < count; ++k) {
      segments.push_back(6 + static_cast<int>(u(rng) * 11));
      roots.push_back(coplanar ? Vec3(0.06 * k, 0, 0)
                               : Vec3(0.08 * k + 0.04 * u(rng), 0.08 * u(rng), 0));
    }
    SerialChains sc(segments, roots);
    VecX q = coplanar ? VecX::Zero(sc.nq()) : random_q(rng, sc.nq(), 0.05);
    sc.fk(q);
    std::vector<P3> P0(static_cast<std::size_t>(count));
    for (int k = 0; k < count; ++k) P0[static_cast<std::size_t>(k)] = sc.points(static_cast<std::size_t>(k));
    // non-intersecting start (with radii)
    std::vector<double> radius(static_cast<std::size_t>(count));
    for (auto& r : radius) r = u(rng) < 0.5 ? 0.0 : 0.005 + 0.01 * u(rng);
    bool clear = true;
    for (int i = 0; i < count; ++i)
      for (int j = i + 1; j < count; ++j)
        clear = clear && topocoords::chain_distance(P0[static_cast<std::size_t>(i)], P0[static_cast<std::size_t>(j)]) >
                             radius[static_cast<std::size_t>(i)] + radius[static_cast<std::size_t>(j)] + 0.012;
    if (!clear) continue;
    TopologyStep<double> step(sc.nq());
    std::vector<int> ch;
    for (int k = 0; k < count; ++k) {
      ch.push_back(step.add_chain(sc.chains[static_cast<std::size_t>(k)].size()));
      step.set_chain_radius(ch.back(), radius[static_cast<std::size_t>(k)]);
    }
    // tasks: pair (0, 1) tracks random coordinates; pair (0, 2) (if any) writhe tracking with a bound
    const int pair_task = step.add_pair_tracking(ch[0], ch[1]);
    TopologyCoordinates<double> target;
    target.writhe = (u(rng) < 0.5 ? -1 : 1) * (0.3 + u(rng));
    target.density = (u(rng) - 0.5) * 1.5;
    target.center = Eigen::Vector2d(4 * (u(rng) - 0.5), 4 * (u(rng) - 0.5));
    int writhe_task = -1;
    double limit = 0;
    if (count == 3) {
      writhe_task = step.add_writhe_tracking({{ch[0], ch[2]}, {ch[1], ch[2]}}, {1.0, 1.0});
      limit = 0.3 + 0.4 * u(rng);
      step.add_writhe_bound(ch[1], ch[2], limit);
    }
    const int frames = 300;
    for (int f = 1; f <= frames; ++f) {
      for (int k = 0; k < count; ++k) step.set_chain(ch[static_cast<std::size_t>(k)], P0[static_cast<std::size_t>(k)], sc.jacobian(static_cast<std::size_t>(k)));
      TopologyCoordinates<double> c = target;
      c.writhe *= std::min(1.0, 2.0 * f / frames);
      step.set_target(pair_task, c);
      if (writhe_task >= 0) step.set_writhe_target(writhe_task, 1.5);
      const VecX dq = step.solve(q, SceneKinematics{&sc});
      ++steps;
      const StepStatus st = step.report().status;
      REQUIRE(st != StepStatus::InvalidInput);
      REQUIRE(st != StepStatus::QpFailed);
      if (st == StepStatus::NoSafeStep) ++no_safe;
      if (step.report().step_scale < 1) ++stalls;
      failed_swept += step.report().certify_failed_swept;
      failed_penetration += step.report().certify_failed_penetration;
      failed_bound += step.report().certify_failed_writhe_bound;
      resolves += step.report().certify_resolves;
      q += dq;
      sc.fk(q);
      std::vector<P3> P1(static_cast<std::size_t>(count));
      for (int k = 0; k < count; ++k) P1[static_cast<std::size_t>(k)] = sc.points(static_cast<std::size_t>(k));
      for (int i = 0; i < count; ++i) {
        for (int j = i + 1; j < count; ++j) {
          const auto si = static_cast<std::size_t>(i), sj = static_cast<std::size_t>(j);
          const double rr = radius[si] + radius[sj];
          const auto r = topocoords::swept_contact(P0[si], P1[si], P0[sj], P1[sj], rr);
          min_clearance = std::min(min_clearance, r.lower_bound - rr);
          if (r.contact) ++contacts;
        }
      }
      // the eq. (7) bound on the tracked pair, actual values: |T1| <= max(s, |T0|) (+1e-9 relaxed)
      const MatX T0 = topocoords::writhe_matrix(P0[0], P0[1]), T1 = topocoords::writhe_matrix(P1[0], P1[1]);
      for (Eigen::Index k = 0; k < T0.size(); ++k) {
        const double allowed = std::abs(T0(k)) > 0.2 ? std::abs(T0(k)) + 1e-9 : 0.2;
        if (std::abs(T1(k)) > allowed) ++penetration_violations;
      }
      if (count == 3) {
        const double w0 = std::abs(topocoords::writhe_matrix(P0[1], P0[2]).sum());
        const double w1 = std::abs(topocoords::writhe_matrix(P1[1], P1[2]).sum());
        const double allowed = w0 > limit ? w0 + 1e-9 : limit;
        if (w1 > allowed) ++bound_violations;
      }
      P0 = P1;
    }
  }
  CAPTURE(scenes, steps, contacts, bound_violations, penetration_violations, stalls, no_safe, min_clearance);
  WARN("random scenes: " << steps << " steps, " << stalls << " shortened, " << no_safe
                         << " without a safe step, min clearance " << min_clearance
                         << "; failed checks: swept " << failed_swept << ", penetration "
                         << failed_penetration << ", writhe bound " << failed_bound
                         << "; re-solves " << resolves);
  CHECK(steps > 0);
  CHECK(contacts == 0);
  CHECK(bound_violations == 0);
  CHECK(penetration_violations == 0);
}

TEST_CASE("step guard: self-writhe tracking coils one chain to +-0.5 and +-1 without touching itself") {
  // 12 segments of 0.1. The oracle: self_writhe of the points from forward kinematics and the
  // swept distance of every non-neighbouring segment pair between consecutive frames. At +-0.5
  // the coil never comes within the margin (the opted-out run is the same motion); at +-1 it
  // would pass through itself without the guard.
  for (double target : {0.5, -0.5, 1.0, -1.0}) {
    const SelfRun guarded = self_writhe_run(12, target, true, 300);
    const SelfRun unguarded = self_writhe_run(12, target, false, 300);
    CAPTURE(target, guarded.frames, guarded.writhe, guarded.clearance, guarded.contacts,
            unguarded.frames, unguarded.writhe, unguarded.clearance, unguarded.contacts);
    CHECK(std::abs(guarded.writhe - target) < 0.02);
    CHECK(guarded.frames <= 60);
    CHECK(guarded.not_solved == 0);
    CHECK(guarded.contacts == 0);
    // the swept motion keeps 2r + clearance * margin = 0.005 (r = 0, default margin 0.01)
    CHECK(guarded.clearance >= 0.005 * (1 - 1e-4));
    if (std::abs(target) == 1.0) {
      // the situation is real: opted out of the guard, the same task makes the chain pass
      // through itself on its way to +-1
      CHECK(unguarded.contacts > 0);
      CHECK(unguarded.clearance < 1e-6);
    }
  }
}

TEST_CASE("step guard: a self guard of capsules keeps 2r + margin between non-neighbouring segments") {
  const double r = 0.02;
  const SelfRun run = self_writhe_run(12, 1.0, true, 300, r);
  CAPTURE(run.frames, run.writhe, run.clearance, run.contacts);
  CHECK(std::abs(run.writhe - 1.0) < 0.02);
  CHECK(run.contacts == 0);
  CHECK(run.clearance >= 2 * r + 0.5 * 0.01 - 1e-9);  // 2r + clearance * margin
}

TEST_CASE("step guard: set_distance_guard(c, c, true) keeps a folding chain off itself with no self task") {
  // A soft kinematic row pulls the tip of a 10-segment chain onto the midpoint of its own
  // segment 2; the only self pair is the guard (no writhe matrix is needed for it).
  for (bool guarded : {true, false}) {
    SerialChains sc({10}, {Vec3(0, 0, 0)});
    std::mt19937_64 rng(7);
    VecX q = random_q(rng, sc.nq(), 0.05);
    TopologyStep<double> step(sc.nq());
    const int c = step.add_chain(sc.chains[0].size());
    const int tip_task = step.add_kinematic_rows(3, KinematicMode::Soft, 10.0);
    CHECK_FALSE(step.distance_guarded(c, c));  // no task names the self pair
    if (guarded) step.set_distance_guard(c, c, true);
    CHECK(step.distance_guarded(c, c) == guarded);
    sc.fk(q);
    P3 A0 = sc.points(0);
    const Eigen::Index tip = A0.cols() - 1;
    int contacts = 0;
    double clearance = std::numeric_limits<double>::infinity();
    for (int f = 0; f < 200; ++f) {
      const MatX J = sc.jacobian(0);
      step.set_chain(c, A0, J);
      Vec3 r = 0.5 * (A0.col(2) + A0.col(3)) - A0.col(tip);
      if (r.norm() > 0.05) r *= 0.05 / r.norm();
      step.set_kinematic_rows(tip_task, J.middleRows(3 * tip, 3), r);
      q += step.solve(q, SceneKinematics{&sc});
      REQUIRE(step.report().status == StepStatus::Solved);
      sc.fk(q);
      const P3 A1 = sc.points(0);
      clearance = std::min(clearance, self_swept_clearance(A0, A1, 1e-6, contacts));
      A0 = A1;
    }
    const double gap = (A0.col(tip) - 0.5 * (A0.col(2) + A0.col(3))).norm();
    CAPTURE(guarded, contacts, clearance, gap);
    if (guarded) {
      CHECK(contacts == 0);
      CHECK(clearance >= 0.005 * (1 - 1e-4));
      CHECK(gap < 0.05);  // the tip got as close as the guard allows
    } else {
      CHECK(contacts > 0);  // without the guard the tip goes right through segment 2
      CHECK(gap < 1e-3);
    }
  }
}

TEST_CASE("step guard: a self-writhe bound holds on actual values against a self-writhe target") {
  // Self-writhe tracking pulls towards w_self = 1.5; add_writhe_bound(c, c, 0.5) holds it back.
  // The oracle: self_writhe / 2 of the points from forward kinematics after every frame.
  for (bool bounded : {true, false}) {
    SerialChains sc({12}, {Vec3(0, 0, 0)});
    std::mt19937_64 rng(5);
    VecX q = random_q(rng, sc.nq(), 0.05);
    TopologyStep<double> step(sc.nq());
    const int c = step.add_chain(sc.chains[0].size());
    const int task = step.add_self_writhe_tracking(c, 10.0);
    const int bound = bounded ? step.add_writhe_bound(c, c, 0.5) : -1;
    double worst = 0, excess = -1;
    for (int f = 0; f < 100; ++f) {
      sc.fk(q);
      const P3 A = sc.points(0);
      step.set_chain(c, A, sc.jacobian(0));
      step.set_writhe_target(task, 1.5);
      q += step.solve(q, SceneKinematics{&sc});
      REQUIRE(step.report().status == StepStatus::Solved);
      CHECK(std::abs(step.writhe_value(task) - topocoords::self_writhe(A) / 2) <= 1e-12);
      if (bounded) {
        CHECK(step.writhe_value(bound) == step.writhe_value(task));  // one self pair
        CHECK(step.report().certified);
        excess = std::max(excess, step.report().writhe_bound_actual_excess);
      }
      sc.fk(q);
      worst = std::max(worst, std::abs(topocoords::self_writhe(sc.points(0)) / 2));
    }
    CAPTURE(bounded, worst, excess);
    if (bounded) {
      CHECK(worst <= 0.5);   // on the actual points, every frame
      CHECK(worst >= 0.45);  // and the target pushed it there
      CHECK(excess <= 0);
    } else {
      CHECK(worst > 1.0);  // without the bound the same target coils the chain further
    }
  }
}
