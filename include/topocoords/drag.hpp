// topocoords/drag.hpp — topology-preserving drag (section 4.1 of Ho & Komura 2009): an end
// effector is pulled towards a target point while named chain pairs keep their topology
// coordinates (a hold is kept while the character, or both characters, move).
//
//   TopologyDrag<TopologyStep<double>> drag(step, {{a, b}, {c, d}});  // adds the step's tasks
//   drag.hold(points);            // points[c] = chain c's points now (Paths::trial_points
//                                 // fills this layout): the held pairs' targets := their
//                                 // writhe matrices there, i.e. all of (w, d, c) of eq. (2), (3)
//   per frame: load the chains; drag.set_effector(p, J, target); step.solve(q, points_at);
//              q += dq
// hold() comes before the first solve (until then the held tasks have no target and the step
// returns InvalidInput), and again whenever the hold should change.
//
// The held pairs are pair tracking tasks (add_pair_tracking, weight hold_weight, penetration
// bounds of eq. (7) on) whose target is the matrix at the hold, so w, d and c are all held, or
// with DragHold::Writhe writhe tasks (eq. (10), add_writhe_tracking) holding w alone; the
// effector is a soft kinematic task of 3 rows J dq = r (weight effector_weight), r = target - p
// shortened to max_speed: the drag goes at most max_speed a frame and the pairs, weighted
// higher, give way only where the effector's pull cannot be met otherwise. Which character
// moves is the step limits' business (topocoords/characters.hpp). Every pair the drag names is
// guarded (the step's default). docs/step.md, "Topology-preserving drag".
//
// Bad input (TOPOCOORDS_ENSURE; the drag is then inert: valid() false, the calls do nothing):
// no pairs, a pair the step refuses, weights < 0, max_speed <= 0 or non-finite; hold() with
// points that do not match the step's chains, set_effector with wrong shapes (ignored).
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

#include "topocoords/coordinates.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace topocoords {

/// What a drag holds of each named pair: all of its topology coordinates (w, d, c: a pair
/// tracking task towards the matrix at the hold) or its writhe only (a writhe task: the twist
/// is kept, where along the chains and about which axis is free).
enum class DragHold { Coordinates, Writhe };

template <class Scalar>
struct TopologyDragSettings {
  DragHold hold = DragHold::Coordinates;
  Scalar hold_weight = Scalar(10);     ///< weight of each held pair's task
  Scalar effector_weight = Scalar(1);  ///< weight of the effector's soft rows
  Scalar max_speed = Scalar(0.01);     ///< the effector's pull per frame at most (scene units)
};

template <class Step>
class TopologyDrag {
 public:
  using Scalar = typename Step::Vector::Scalar;
  using Index = Eigen::Index;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3X = Eigen::Matrix<Scalar, 3, Eigen::Dynamic>;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Settings = TopologyDragSettings<Scalar>;

  /// Adds one pair tracking task per held pair and the effector's 3 soft rows to `step` (which
  /// must outlive the drag). The pairs are chain indices of the step.
  TopologyDrag(Step& step, const std::vector<std::pair<int, int>>& held,
               const Settings& settings = Settings())
      : step_(&step), held_(held), settings_(settings) {
    const Settings& s = settings;
    valid_ = !held.empty() && s.hold_weight >= Scalar(0) && s.effector_weight >= Scalar(0) &&
             s.max_speed > Scalar(0) && std::isfinite(s.hold_weight) &&
             std::isfinite(s.effector_weight) && std::isfinite(s.max_speed);
    TOPOCOORDS_ENSURE(valid_, "TopologyDrag: >= 1 held pair, weights >= 0, max_speed > 0, all finite");
    if (!valid_) return;
    for (const auto& p : held) {
      const int t = s.hold == DragHold::Coordinates
                        ? step.add_pair_tracking(p.first, p.second, s.hold_weight)
                        : step.add_writhe_tracking({p}, {Scalar(1)}, s.hold_weight);
      if (t < 0) {  // the step refused the pair (the ensure handler returned)
        valid_ = false;
        return;
      }
      tasks_.push_back(t);
    }
    effector_task_ = step.add_kinematic_rows(3, KinematicMode::Soft, s.effector_weight);
    held_coordinates_.resize(held.size());
    step.set_kinematic_rows(effector_task_, Matrix::Zero(3, step.num_coordinates()), Vector3::Zero());
  }

  bool valid() const noexcept { return valid_; }

  /// Holds every pair at its coordinates for `points` (points[c]: chain c of the step, 3 x N_c).
  /// Returns false (precondition; nothing changed) when a held chain is missing from points.
  bool hold(const std::vector<Matrix3X>& points) {
    if (!valid_) return false;
    bool ok = true;
    for (const auto& p : held_) {
      ok = ok && p.first >= 0 && p.second >= 0 && static_cast<std::size_t>(p.first) < points.size() &&
           static_cast<std::size_t>(p.second) < points.size() &&
           points[static_cast<std::size_t>(p.first)].cols() >= 2 &&
           points[static_cast<std::size_t>(p.second)].cols() >= 2;
    }
    TOPOCOORDS_ENSURE(ok, "TopologyDrag::hold: points of every held chain (>= 2 each)");
    if (!ok) return false;
    for (std::size_t k = 0; k < held_.size(); ++k) {
      const Matrix T = writhe_matrix(points[static_cast<std::size_t>(held_[k].first)],
                                     points[static_cast<std::size_t>(held_[k].second)]);
      held_coordinates_[k] = topology_coordinates(T);
      if (settings_.hold == DragHold::Coordinates) {
        step_->set_target(tasks_[k], T);
      } else {
        step_->set_writhe_target(tasks_[k], held_coordinates_[k].writhe);
      }
    }
    return true;
  }

  /// This frame's effector: its position p (3), its Jacobian J (3 x nq) and the target (3).
  /// The rows ask J dq = target - p, shortened to max_speed.
  template <class DP, class DJ, class DT>
  void set_effector(const Eigen::MatrixBase<DP>& p, const Eigen::MatrixBase<DJ>& J,
                    const Eigen::MatrixBase<DT>& target) {
    if (!valid_) return;
    const bool ok = p.size() == 3 && target.size() == 3 && J.rows() == 3 &&
                    J.cols() == step_->num_coordinates();
    TOPOCOORDS_ENSURE(ok, "TopologyDrag::set_effector: p (3), J (3 x nq), target (3)");
    if (!ok) return;
    Vector3 r;
    for (Index i = 0; i < 3; ++i) r(i) = static_cast<Scalar>(target(i)) - static_cast<Scalar>(p(i));
    effector_error_ = r.norm();
    if (effector_error_ > settings_.max_speed) r *= settings_.max_speed / effector_error_;
    step_->set_kinematic_rows(effector_task_, J, r);
  }

  /// |target - p| at the last set_effector.
  Scalar effector_error() const noexcept { return effector_error_; }
  /// The coordinates of each pair at the hold (in the order given; all of w, d, c, also when
  /// only w is held).
  const std::vector<TopologyCoordinates<Scalar>>& held_coordinates() const noexcept { return held_coordinates_; }
  /// Pair k's writhe at the step's last solve (its points before dq).
  Scalar writhe(std::size_t k) const {
    return settings_.hold == DragHold::Coordinates ? step_->writhe(tasks_[k]).sum()
                                                   : step_->writhe_value(tasks_[k]);
  }
  /// The largest |w - w_held| over the held pairs at the last solve.
  Scalar hold_writhe_error() const {
    Scalar e(0);
    for (std::size_t k = 0; k < tasks_.size(); ++k)
      e = std::max(e, std::abs(writhe(k) - held_coordinates_[k].writhe));
    return e;
  }
  const std::vector<int>& tasks() const noexcept { return tasks_; }
  int effector_task() const noexcept { return effector_task_; }
  const Settings& settings() const noexcept { return settings_; }

 private:
  Step* step_;
  std::vector<std::pair<int, int>> held_;
  Settings settings_;
  bool valid_ = false;
  std::vector<int> tasks_;
  int effector_task_ = -1;
  std::vector<TopologyCoordinates<Scalar>> held_coordinates_;
  Scalar effector_error_ = Scalar(0);
};

}  // namespace topocoords
