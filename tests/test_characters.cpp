// Tests of topocoords/characters.hpp: two humanoids in one step (one q of 84 coordinates), the
// first moving by default, the active one switched, both moving; a captured partner (a constant
// chain set every frame from a scripted motion) against which the active character keeps its
// pair's topology coordinates.
//
// Oracles: the constrained block's coordinates are bit-identical after every step; the captured
// partner's pair is measured on the recorded frames (writhe of the points, swept contact between
// consecutive frames, topocoords::swept_contact), against the same partner motion with the
// active character frozen (which must lose the coordinates, or the test proves nothing).
#include <catch2/catch.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <string>
#include <vector>

#include "support/two_humanoids.hpp"
#include "topocoords/characters.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/paths.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

using two_humanoids::Duo;
using two_humanoids::DuoStep;
using two_humanoids::kArmRadius;
using two_humanoids::kPi;
using two_humanoids::pair_writhe;
using VecX = Eigen::VectorXd;
using P3 = Eigen::Matrix3Xd;

}  // namespace

TEST_CASE("characters: the first character moves by default, set_active switches, set_moving lets both move",
          "[characters]") {
  Duo duo;
  DuoStep s(duo, 0.3);
  topocoords::Characters<double> cast(84);
  const int a = cast.add(0, 42), b = cast.add(42, 42);
  REQUIRE(a == 0);
  REQUIRE(b == 1);
  CHECK(cast.moving(a));
  CHECK_FALSE(cast.moving(b));
  REQUIRE(cast.apply(s.step));

  const double w0 = pair_writhe(duo, duo.q0);
  VecX q1 = s.run(duo, duo.q0, 15);
  INFO("B moved by " << (q1.tail(42) - duo.q0.tail(42)).cwiseAbs().maxCoeff());
  CHECK((q1.tail(42).array() == duo.q0.tail(42).array()).all());  // B exactly where it was
  CHECK((q1.head(42) - duo.q0.head(42)).cwiseAbs().maxCoeff() > 0.05);
  const double w1 = pair_writhe(duo, q1);
  CHECK(w1 > w0 + 0.05);

  REQUIRE(cast.set_active(b));
  CHECK_FALSE(cast.moving(a));
  REQUIRE(cast.apply(s.step));
  s.step.set_writhe_target(s.task, 0.0);  // B alone untangles
  VecX q2 = s.run(duo, q1, 15);
  CHECK((q2.head(42).array() == q1.head(42).array()).all());  // now A is constrained
  CHECK((q2.tail(42) - q1.tail(42)).cwiseAbs().maxCoeff() > 0.05);

  REQUIRE(cast.set_moving(a, true));
  REQUIRE(cast.apply(s.step));
  s.step.set_writhe_target(s.task, 0.3);  // both tangle
  VecX q3 = s.run(duo, q2, 15);
  CHECK((q3.head(42) - q2.head(42)).cwiseAbs().maxCoeff() > 1e-3);
  CHECK((q3.tail(42) - q2.tail(42)).cwiseAbs().maxCoeff() > 1e-3);

  // The caller's own limits are kept inside a moving character: A's right elbow frozen.
  const Eigen::Index elbow = Duo::coordinate(duo.a, "r_elbow", 0);
  VecX lo = VecX::Constant(84, -1e9), hi = VecX::Constant(84, 1e9);
  lo(elbow) = hi(elbow) = 0;
  REQUIRE(cast.set_active(a));
  REQUIRE(cast.apply(s.step, lo, hi));
  s.step.set_writhe_target(s.task, -0.2);
  VecX q4 = s.run(duo, q3, 10);
  CHECK(q4(elbow) == q3(elbow));
  CHECK((q4.tail(42).array() == q3.tail(42).array()).all());
  CHECK((q4.head(42) - q3.head(42)).cwiseAbs().maxCoeff() > 1e-3);
}

TEST_CASE("characters: bad input fails its precondition and changes nothing", "[characters]") {
  topocoords::Characters<double> cast(10);
  CHECK_THROWS_AS(cast.add(-1, 3), topocoords::EnsureFailure);
  CHECK_THROWS_AS(cast.add(8, 3), topocoords::EnsureFailure);  // past the end
  CHECK_THROWS_AS(cast.add(0, 0), topocoords::EnsureFailure);  // empty
  REQUIRE(cast.add(0, 5) == 0);
  CHECK_THROWS_AS(cast.add(4, 3), topocoords::EnsureFailure);  // overlaps
  CHECK(cast.num_characters() == 1);
  REQUIRE(cast.add(5, 5) == 1);
  CHECK_THROWS_AS(cast.set_active(2), topocoords::EnsureFailure);
  CHECK_THROWS_AS(cast.set_moving(-1, true), topocoords::EnsureFailure);
  CHECK(cast.moving(0));
  CHECK_FALSE(cast.moving(1));
  CHECK_FALSE(cast.moving(7));
  topocoords::TopologyStep<double> step(10), other(9);
  CHECK_THROWS_AS(cast.apply(step, VecX::Zero(9), VecX::Zero(10)), topocoords::EnsureFailure);
  CHECK_THROWS_AS(cast.apply(other), topocoords::EnsureFailure);
}

TEST_CASE("characters: a captured partner moves, the active character keeps the pair's coordinates",
          "[characters]") {
  // B is captured: its arm is a constant chain of the step whose points come from B's own
  // forward kinematics of a scripted clip (shoulder and elbow swinging), set every frame. A
  // alone moves and tracks the pair's writhe matrix at the start (all of w, d, c).
  Duo duo;
  const VecX q = two_humanoids::tangled(duo);
  duo.paths.update(q);
  const P3 a0 = duo.paths.points(duo.arm_a), b0 = duo.paths.points(duo.arm_b);
  const Eigen::MatrixXd T0 = topocoords::writhe_matrix(a0, b0);
  const double w0 = T0.sum();
  REQUIRE(w0 > 0.2);

  // The captured clip of B: 200 frames, shoulder swing and lift and elbow bend moving.
  const int frames = 200;
  const auto clip = [&duo, &q](int f) {
    VecX qb = q.tail(42);
    const double t = f / static_cast<double>(frames);
    qb(Duo::coordinate(duo.b, "l_shoulder", 2)) += 0.25 * std::sin(2 * kPi * t);
    qb(Duo::coordinate(duo.b, "l_shoulder", 1)) += 0.15 * std::sin(4 * kPi * t);
    qb(Duo::coordinate(duo.b, "l_elbow", 0)) += 0.2 * (1 - std::cos(2 * kPi * t));
    return qb;
  };
  const auto partner_arm = [&duo](const VecX& qb) {
    const auto ks = topocoords::forward_kinematics(duo.b, qb);
    return topocoords::chain_points(ks, topocoords::point_path(duo.b, duo.b.find_link("l_shoulder"), duo.b.find_link("l_hand_tip")));
  };

  // A's step: A's arm (tree model) and B's arm as an object.
  topocoords::Paths<double> paths(42);
  const int m = paths.add_model(duo.a, 0);
  const int arm = paths.add_path(m, topocoords::point_path(duo.a, duo.a.find_link("r_shoulder"), duo.a.find_link("r_hand_tip")));
  const int partner = paths.add_object(b0);
  topocoords::TopologyStep<double> step(42);
  paths.add_chain_to(step, arm);
  paths.add_chain_to(step, partner);
  step.set_chain_radius(0, kArmRadius);
  step.set_chain_radius(1, kArmRadius);
  step.set_joint_limits(duo.a.lower_limits(), duo.a.upper_limits());
  step.settings().max_step = 0.05;
  const int task = step.add_pair_tracking(0, 1, 10.0);
  step.set_target(task, T0);

  for (const bool frozen : {false, true}) {
    VecX qa = q.head(42);
    double worst = 0, min_lower = 1e9;
    int contacts = 0;
    P3 a_prev = a0, b_prev = b0;
    for (int f = 1; f <= frames; ++f) {
      const P3 b_now = partner_arm(clip(f));
      REQUIRE(paths.set_object_points(partner, b_now));
      paths.update(qa);
      paths.set_chains(step);
      if (!frozen) {
        qa += step.solve(qa, [&paths](const VecX& trial, std::vector<P3>& points) { paths.trial_points(trial, points); });
        INFO("frame " << f << " gap " << step.report().min_gap);
        REQUIRE(step.report().status == topocoords::StepStatus::Solved);
      }
      paths.update(qa);
      const P3 a_now = paths.points(arm);
      worst = std::max(worst, std::abs(topocoords::writhe(a_now, b_now) - w0));
      const auto sc = topocoords::swept_contact(a_prev, a_now, b_prev, b_now, 2 * kArmRadius);
      contacts += sc.contact ? 1 : 0;
      min_lower = std::min(min_lower, sc.lower_bound - 2 * kArmRadius);
      a_prev = a_now;
      b_prev = b_now;
    }
    INFO("A " << (frozen ? "frozen" : "tracking") << ": largest |w - w0| " << worst << ", contacts " << contacts
              << ", min clearance " << min_lower);
    if (frozen) {
      CHECK(worst > 0.1);  // the clip does change the pair: holding it is work
    } else {
      CHECK(worst < 0.05);
      CHECK(contacts == 0);
    }
  }
}
