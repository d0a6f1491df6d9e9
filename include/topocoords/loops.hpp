// topocoords/loops.hpp — passing a chain through a sequence of closed loops (section 3.3 of Ho &
// Komura 2009, eq. (10)): an arm through the sleeves and the collar of a shirt, a rope through
// rings.
//
// Eq. (10): the writhe of a chain C with a closed loop L, w(C, L) = sum_ij T_ij with
// T = writhe_matrix(P_C, P_L) (eq. (1), (2)), is the change of the signed solid angle that L
// subtends, followed continuously along C from its root to its tip, divided by 4 pi. It is 0 for
// a chain that stays on one side of the loop and tends to +-1 when the chain's root and tip lie
// far on opposite sides (the chain has gone through the loop; the sign is the loop's
// orientation). For a ring of radius R crossed on its axis, root and tip at distances a and b,
// w = (a / sqrt(a^2 + R^2) + b / sqrt(b^2 + R^2)) / 2: w >= 0.95 needs a, b of about 3 R.
// The paper controls it by raising the target writhe between chain and loop step by step towards
// 1; with the penetration bound of eq. (9) on the chain-loop pair the chain must go through the
// loop's hole, never through its rim.
//
// LoopSequence owns one writhe tracking task per loop (add_writhe_tracking, the one-row form of
// eq. (10)) and drives them: only the current loop is weighted; its target rises by `rate` per
// frame towards `final_target`, at most `lead` above the last writhe; at `threshold` the loop
// counts as passed and the next becomes current (docs/api.md has the settings). Frame loop:
//   FK -> set_chain(...) / set_chain_points(loop, ...) -> seq.prepare() -> step.solve(q) ->
//   seq.update() -> q += dq;
// update() reads the writhe of this frame's points (before dq): a switch is decided on a
// configuration that exists, not on a prediction.
//
// Conventions: loops are chains of the step (add_constant_chain(N) for a rigid or moving ring,
// updated with set_chain_points, or add_chain for a loop that is part of the body) whose last
// point equals the first; orient them so that passing the chain through gives writhe +1 (reverse
// the point order otherwise). The writhe tasks name the chain-loop pairs, so the step guards
// their distance by default (docs/step.md: an open tip meeting a rim end-on, which eq. (7) does
// not see); add_guard_pair(chain, loop) adds the penetration bound. Tasks and guards share one
// writhe matrix per chain-loop pair. A chain held back by a rim stalls (its target stops at
// writhe + lead) and the sequence does not switch; docs/examples.md (through_rings) has the
// measured behaviour.
//
// Bad input (programming errors, TOPOCOORDS_ENSURE; if the handler returns the sequence is
// inert: valid() false, prepare() / update() do nothing, done() true): no loops, a loop equal to
// the chain or given twice, rate <= 0, weight < 0, hold_weight < 0, lead <= 0,
// threshold outside (0, final_target], any setting non-finite. A step that did not solve
// (StepStatus::InvalidInput or QpFailed) makes update() a no-op for that frame.
//
// Scalar: the step's (float, double or long double).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

#include "topocoords/ensure.hpp"
#include "topocoords/step.hpp"

namespace topocoords {

template <class Scalar>
struct LoopSequenceSettings {
  /// Target writhe of every loop: the chain has gone through once (eq. (10)).
  Scalar final_target = Scalar(1);
  /// Writhe at which the current loop counts as passed and the next one becomes current.
  Scalar threshold = Scalar(0.95);
  /// Increase of the current loop's target per frame (update()).
  Scalar rate = Scalar(0.02);
  /// The target never exceeds the last frame's writhe by more than this.
  Scalar lead = Scalar(0.15);
  /// Weight of the current loop's task (w_k of eq. (9)).
  Scalar weight = Scalar(1);
  /// Weight kept by passed loops (their target stays at final_target); 0: released.
  Scalar hold_weight = Scalar(0);
};

/// Drives a chain through loops[0], loops[1], ... in order (see the header comment).
/// Step is a TopologyStep<Scalar, Solver>; the sequence keeps a reference to it.
template <class Step>
class LoopSequence {
 public:
  using Scalar = typename Step::Vector::Scalar;
  using Settings = LoopSequenceSettings<Scalar>;

  /// Adds one writhe tracking task (chain, loops[k]) per loop to `step`. The step must outlive
  /// the sequence.
  LoopSequence(Step& step, int chain, const std::vector<int>& loops,
               const Settings& settings = Settings())
      : step_(&step), chain_(chain), loops_(loops), settings_(settings) {
    valid_ = check(chain, loops, settings);
    if (!valid_) return;
    tasks_.reserve(loops_.size());
    for (int loop : loops_) {
      const int t = step.add_writhe_tracking({{chain, loop}}, {Scalar(1)}, Scalar(0));
      if (t < 0) {  // the step refused the pair (bad chain index, ensure handler returned)
        valid_ = false;
        return;
      }
      step.set_writhe_target(t, Scalar(0));
      tasks_.push_back(t);
    }
    last_writhe_.assign(loops_.size(), Scalar(0));
    start_current();
  }

  bool valid() const noexcept { return valid_; }
  /// All loops passed (or the sequence is inert).
  bool done() const noexcept { return !valid_ || current_ >= loops_.size(); }
  /// Index into loops() of the current loop (loops().size() when done).
  std::size_t current() const noexcept { return valid_ ? current_ : loops_.size(); }
  std::size_t passed() const noexcept { return valid_ ? switch_writhe_.size() : 0; }

  /// Sets this frame's targets and weights; call after the chains were set, before solve().
  void prepare() {
    if (done()) return;
    const std::size_t k = current_;
    const Scalar w = last_writhe_[k];
    Scalar t = std::max(target_, w);
    t = std::min({t + settings_.rate, w + settings_.lead, settings_.final_target});
    target_ = t;
    step_->set_writhe_target(tasks_[k], target_);
  }

  /// Reads the writhe of every loop at the solve just made and switches to the next loop when
  /// the current one is passed. Returns true on a switch. `frame` is recorded with the switch.
  bool update(long frame = -1) {
    if (!valid_) return false;
    const StepStatus st = step_->report().status;
    if (st == StepStatus::InvalidInput || st == StepStatus::QpFailed) return false;
    for (std::size_t k = 0; k < loops_.size(); ++k)
      last_writhe_[k] = step_->writhe_value(tasks_[k]);
    if (done()) return false;
    const Scalar w = last_writhe_[current_];
    if (!(w >= settings_.threshold)) return false;  // NaN: no switch
    switch_writhe_.push_back(w);
    switch_frame_.push_back(frame);
    order_.push_back(loops_[current_]);
    step_->set_weight(tasks_[current_], settings_.hold_weight);
    step_->set_writhe_target(tasks_[current_], settings_.final_target);
    ++current_;
    start_current();
    return true;
  }

  /// The loops' chain ids as given, and their tasks in the step (same order).
  const std::vector<int>& loops() const noexcept { return loops_; }
  const std::vector<int>& tasks() const noexcept { return tasks_; }
  int chain() const noexcept { return chain_; }
  /// Writhe of the chain with loops()[k] at the last update().
  Scalar writhe(std::size_t k) const {
    return k < last_writhe_.size() ? last_writhe_[k] : Scalar(0);
  }
  /// Target of the current loop set by the last prepare().
  Scalar target() const noexcept { return target_; }
  /// Per passed loop, in the order passed: its chain id, the writhe at the switch, the frame.
  const std::vector<int>& order() const noexcept { return order_; }
  const std::vector<Scalar>& switch_writhe() const noexcept { return switch_writhe_; }
  const std::vector<long>& switch_frame() const noexcept { return switch_frame_; }
  const Settings& settings() const noexcept { return settings_; }

 private:
  static bool finite(Scalar x) { return std::isfinite(x); }
  static bool check(int chain, const std::vector<int>& loops, const Settings& s) {
    bool ok = !loops.empty();
    for (std::size_t i = 0; i < loops.size(); ++i) {
      ok = ok && loops[i] != chain;
      for (std::size_t j = 0; j < i; ++j) ok = ok && loops[i] != loops[j];
    }
    TOPOCOORDS_ENSURE(ok,
                      "LoopSequence: needs >= 1 loop, all different and different from the chain");
    if (!ok) return false;
    const bool settings_ok = finite(s.final_target) && finite(s.threshold) && finite(s.rate) &&
                             finite(s.lead) && finite(s.weight) && finite(s.hold_weight) &&
                             s.rate > Scalar(0) && s.lead > Scalar(0) && s.weight >= Scalar(0) &&
                             s.hold_weight >= Scalar(0) && s.threshold > Scalar(0) &&
                             s.threshold <= s.final_target;
    TOPOCOORDS_ENSURE(settings_ok,
                      "LoopSequence: settings must be finite, rate > 0, lead > 0, weights >= 0, "
                      "0 < threshold <= final_target");
    return settings_ok;
  }
  void start_current() {
    if (current_ >= loops_.size()) return;
    target_ = last_writhe_[current_];
    step_->set_weight(tasks_[current_], settings_.weight);
  }

  Step* step_;
  int chain_;
  std::vector<int> loops_, tasks_;
  Settings settings_;
  bool valid_ = false;
  std::size_t current_ = 0;
  Scalar target_ = Scalar(0);
  std::vector<Scalar> last_writhe_;
  std::vector<Scalar> switch_writhe_;
  std::vector<long> switch_frame_;
  std::vector<int> order_;
};

}  // namespace topocoords
