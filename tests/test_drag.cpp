// Tests of topocoords/drag.hpp: a topology-preserving drag on two humanoids whose arms are
// tangled (tests/support/two_humanoids.hpp). A's right hand is dragged 0.15 m while the arm
// pair keeps its coordinates (w, d, c) held; with one character active and with both.
//
// Oracles: the writhe, density and centre of the pair from the points of every frame (not from
// the step's report) against the held ones; the hand's distance to its target from the forward
// kinematics; swept contact between consecutive frames (topocoords::swept_contact); the same
// drag with the hold's weight 0, which must change the pair (or the hold test proves nothing).
#include <catch2/catch.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <vector>

#include "support/two_humanoids.hpp"
#include "topocoords/characters.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/drag.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

using two_humanoids::Duo;
using two_humanoids::kArmRadius;
using VecX = Eigen::VectorXd;
using P3 = Eigen::Matrix3Xd;
using Drag = topocoords::TopologyDrag<topocoords::TopologyStep<double>>;

struct DragRun {
  double hold_writhe = 0, hold_density = 0, hold_center = 0;  // largest errors over the frames
  double final_effector_error = 0;
  double moved_a = 0, moved_b = 0;  // |q - q_start|_inf of each character at the end
  int contacts = 0, frames = 0;
};

/// Drags A's right hand tip from its place at `q` by `offset` for up to `max_frames` frames
/// (stopping within 2 mm), holding the A-arm / B-arm pair; `both`: both characters move, else A.
DragRun drag_hand(Duo& duo, const VecX& q_start, const Eigen::Vector3d& offset, bool both,
                  topocoords::DragHold hold, double hold_weight, int max_frames = 200) {
  topocoords::TopologyStep<double> step(84);
  duo.paths.add_chain_to(step, duo.arm_a);
  duo.paths.add_chain_to(step, duo.arm_b);
  step.set_chain_radius(0, kArmRadius);
  step.set_chain_radius(1, kArmRadius);
  step.set_joint_limits(duo.lower(), duo.upper());
  step.settings().max_step = 0.05;
  topocoords::TopologyDragSettings<double> settings;
  settings.hold = hold;
  settings.hold_weight = hold_weight;
  Drag drag(step, {{0, 1}}, settings);
  REQUIRE(drag.valid());
  topocoords::Characters<double> cast(84);
  cast.add(0, 42);
  cast.add(42, 42);
  cast.set_moving(1, both);
  REQUIRE(cast.apply(step));

  const int hand = duo.a.find_link("r_hand_tip");
  VecX q = q_start;
  duo.paths.update(q);
  const std::vector<P3> start = {duo.paths.points(duo.arm_a), duo.paths.points(duo.arm_b)};
  REQUIRE(drag.hold(start));
  const topocoords::TopologyCoordinates<double> held = drag.held_coordinates()[0];
  auto ks = topocoords::forward_kinematics(duo.a, q.head(42));
  const Eigen::Vector3d target = topocoords::link_point(ks, hand, Eigen::Vector3d::Zero()) + offset;

  DragRun out;
  std::vector<P3> prev = start;
  Eigen::MatrixXd J_hand, J(3, 84);
  for (int f = 0; f < max_frames; ++f) {
    duo.paths.update(q);
    duo.paths.set_chains(step);
    topocoords::forward_kinematics_into(duo.a, q.head(42), ks);
    topocoords::point_jacobian_into(duo.a, ks, hand, Eigen::Vector3d::Zero(), J_hand);
    J.setZero();
    J.leftCols(42) = J_hand;
    const Eigen::Vector3d p = topocoords::link_point(ks, hand, Eigen::Vector3d::Zero());
    if ((target - p).norm() < 0.002) break;
    drag.set_effector(p, J, target);
    q += step.solve(q, [&duo](const VecX& trial, std::vector<P3>& points) { duo.paths.trial_points(trial, points); });
    REQUIRE(step.report().status == topocoords::StepStatus::Solved);
    ++out.frames;
    duo.paths.update(q);
    const std::vector<P3> now = {duo.paths.points(duo.arm_a), duo.paths.points(duo.arm_b)};
    const auto c = topocoords::topology_coordinates(topocoords::writhe_matrix(now[0], now[1]));
    out.hold_writhe = std::max(out.hold_writhe, std::abs(c.writhe - held.writhe));
    out.hold_density = std::max(out.hold_density, std::abs(topocoords::density_difference(c.density, held.density)));
    out.hold_center = std::max(out.hold_center, (c.center - held.center).cwiseAbs().maxCoeff());
    out.contacts += topocoords::swept_contact(prev[0], now[0], prev[1], now[1], 2 * kArmRadius).contact ? 1 : 0;
    prev = now;
  }
  topocoords::forward_kinematics_into(duo.a, q.head(42), ks);
  out.final_effector_error = (target - topocoords::link_point(ks, hand, Eigen::Vector3d::Zero())).norm();
  out.moved_a = (q.head(42) - q_start.head(42)).cwiseAbs().maxCoeff();
  out.moved_b = (q.tail(42) - q_start.tail(42)).cwiseAbs().maxCoeff();
  return out;
}

}  // namespace

TEST_CASE("drag: the hand reaches its target while the tangled pair keeps its writhe or all its coordinates",
          "[drag]") {
  Duo duo;
  const VecX q = two_humanoids::tangled(duo);
  // Up, towards the partner and across: 0.15 m.
  const Eigen::Vector3d offset = Eigen::Vector3d(0.05, 0.10, 0.10).normalized() * 0.15;
  using topocoords::DragHold;
  struct Case {
    bool both;
    DragHold hold;
  };
  // A alone holds the writhe (holding d and c too, its arm cannot follow the hand there: the
  // centre of the twist must move along the arm); both characters hold all three.
  for (const Case c : {Case{false, DragHold::Writhe}, Case{true, DragHold::Writhe}, Case{true, DragHold::Coordinates}}) {
    const DragRun r = drag_hand(duo, q, offset, c.both, c.hold, 10.0);
    INFO((c.both ? "both characters move" : "A moves") << ", holding "
         << (c.hold == DragHold::Writhe ? "w" : "w, d, c") << ": " << r.frames << " frames, hand error "
         << r.final_effector_error << " m, hold errors w " << r.hold_writhe << " d " << r.hold_density << " c "
         << r.hold_center << ", contacts " << r.contacts << ", moved A " << r.moved_a << " B " << r.moved_b);
    CHECK(r.final_effector_error < 0.01);
    CHECK(r.hold_writhe < 0.02);
    if (c.hold == DragHold::Coordinates) {
      CHECK(r.hold_density < 0.2);
      CHECK(r.hold_center < 0.5);
    }
    CHECK(r.contacts == 0);
    CHECK(r.moved_a > 0.01);
    if (c.both) {
      CHECK(r.moved_b > 1e-3);
    } else {
      CHECK(r.moved_b == 0.0);
    }
  }
  // Without the hold the same drag changes the pair's writhe: the hold above is what kept it.
  const DragRun free = drag_hand(duo, q, offset, false, DragHold::Writhe, 0.0);
  INFO("no hold: " << free.frames << " frames, hand error " << free.final_effector_error << ", |w - w_held| "
                   << free.hold_writhe);
  CHECK(free.final_effector_error < 0.01);
  CHECK(free.hold_writhe > 0.04);
}

TEST_CASE("drag: bad input fails its precondition, the drag is inert", "[drag]") {
  topocoords::TopologyStep<double> step(6);
  step.add_chain(3);
  step.add_chain(3);
  CHECK_THROWS_AS(Drag(step, {}), topocoords::EnsureFailure);
  topocoords::TopologyDragSettings<double> bad;
  bad.max_speed = 0;
  CHECK_THROWS_AS(Drag(step, {{0, 1}}, bad), topocoords::EnsureFailure);
  bad = topocoords::TopologyDragSettings<double>();
  bad.hold_weight = -1;
  CHECK_THROWS_AS(Drag(step, {{0, 1}}, bad), topocoords::EnsureFailure);
  CHECK_THROWS_AS(Drag(step, {{0, 7}}), topocoords::EnsureFailure);  // the step refuses the pair
  Drag drag(step, {{0, 1}});
  REQUIRE(drag.valid());
  CHECK_THROWS_AS(drag.hold({P3::Zero(3, 3)}), topocoords::EnsureFailure);  // chain 1 missing
  CHECK_THROWS_AS(drag.set_effector(Eigen::Vector3d::Zero(), Eigen::MatrixXd::Zero(3, 5), Eigen::Vector3d::Zero()),
                  topocoords::EnsureFailure);
  CHECK(drag.effector_error() == 0.0);
}
