// topocoords/characters.hpp — several characters in one step (section 4.1 of Ho & Komura 2009:
// "one character is constrained by default; the user switches the active one"). Each character
// is a block of the step's q; the constrained ones have their coordinates frozen in the step
// (per-coordinate step limits of 0), the active ones move.
//
//   Characters<double> cast(nq);
//   const int a = cast.add(0, 42), b = cast.add(42, 42);   // a moves, b is constrained
//   cast.apply(step);                                       // or apply(step, lo, hi)
//   cast.set_active(b); cast.apply(step);                   // now only b moves
//   cast.set_moving(a, true); cast.apply(step);             // both move
//
// apply(step, lo, hi) sets the step's limits (TopologyStep::set_step_limits) to the caller's own
// (lo, hi: nq each, e.g. frozen legs; +-inf for none) with every constrained character's block
// 0; coordinates of no character (an object's, a prop's) keep the caller's limits. The blocks
// are [first, first + size) of q; paths over them come from topocoords/paths.hpp (one tree model
// per character, its first coordinate the block's). docs/step.md, "Two characters".
//
// Bad input (TOPOCOORDS_ENSURE, then a documented result, nothing changed): a block outside q,
// empty or overlapping another (add returns -1); an unknown character (set_* return false);
// lo / hi of the wrong size (apply returns false; the step's limits are left as they were).
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <limits>
#include <vector>

#include "topocoords/ensure.hpp"
#include "topocoords/step.hpp"

namespace topocoords {

template <class Scalar_>
class Characters {
 public:
  using Scalar = Scalar_;
  using Index = Eigen::Index;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;

  explicit Characters(Index nq) : nq_(nq) {}

  Index num_coordinates() const noexcept { return nq_; }
  int num_characters() const noexcept { return static_cast<int>(blocks_.size()); }

  /// A character on q[first, first + size). The first character added moves, the later ones
  /// are constrained (section 4.1's default). Returns its index, or -1 (precondition failure)
  /// for a block outside q, empty, or overlapping another character's.
  int add(Index first, Index size) {
    bool ok = first >= 0 && size > 0 && first + size <= nq_;
    for (const Block& b : blocks_) ok = ok && (first + size <= b.first || b.first + b.size <= first);
    TOPOCOORDS_ENSURE(ok, "Characters::add: a non-empty block inside q, overlapping no other character");
    if (!ok) return -1;
    blocks_.push_back(Block{first, size, blocks_.empty()});
    return static_cast<int>(blocks_.size()) - 1;
  }

  /// Only character k moves; every other one is constrained.
  bool set_active(int k) {
    if (!check(k)) return false;
    for (std::size_t i = 0; i < blocks_.size(); ++i) blocks_[i].moving = static_cast<int>(i) == k;
    return true;
  }
  /// Character k moves (true) or is constrained (false); several characters may move at once.
  bool set_moving(int k, bool moving) {
    if (!check(k)) return false;
    blocks_[static_cast<std::size_t>(k)].moving = moving;
    return true;
  }
  bool moving(int k) const { return valid(k) && blocks_[static_cast<std::size_t>(k)].moving; }
  Index first_coordinate(int k) const { return valid(k) ? blocks_[static_cast<std::size_t>(k)].first : -1; }
  Index size(int k) const { return valid(k) ? blocks_[static_cast<std::size_t>(k)].size : 0; }

  /// The step limits (lo, hi) with the constrained characters' blocks set to 0, into the step
  /// (set_step_limits). lo, hi: nq each, the caller's own limits. Returns false (precondition:
  /// wrong sizes, a step of another nq; the step is unchanged) or the step's result.
  template <class Solver, class DL, class DU>
  bool apply(TopologyStep<Scalar, Solver>& step, const Eigen::MatrixBase<DL>& lo,
             const Eigen::MatrixBase<DU>& hi) const {
    const bool ok = lo.size() == nq_ && hi.size() == nq_ && step.num_coordinates() == nq_;
    TOPOCOORDS_ENSURE(ok, "Characters::apply: lo, hi of nq entries and a step of nq coordinates");
    if (!ok) return false;
    Vector l = lo.template cast<Scalar>(), u = hi.template cast<Scalar>();
    for (const Block& b : blocks_) {
      if (b.moving) continue;
      l.segment(b.first, b.size).setZero();
      u.segment(b.first, b.size).setZero();
    }
    return step.set_step_limits(l, u);
  }
  /// apply with no limits of the caller's own (+-inf).
  template <class Solver>
  bool apply(TopologyStep<Scalar, Solver>& step) const {
    const Scalar inf = std::numeric_limits<Scalar>::infinity();
    return apply(step, Vector::Constant(nq_, -inf), Vector::Constant(nq_, inf));
  }

 private:
  struct Block {
    Index first, size;
    bool moving;
  };
  bool valid(int k) const { return k >= 0 && k < static_cast<int>(blocks_.size()); }
  bool check(int k) const {
    const bool ok = valid(k);
    TOPOCOORDS_ENSURE(ok, "Characters: unknown character");
    return ok;
  }

  Index nq_;
  std::vector<Block> blocks_;
};

}  // namespace topocoords
