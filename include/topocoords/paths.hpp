// topocoords/paths.hpp — named paths on one or more skeletons, as the step's chains (section 4.1
// of Ho & Komura 2009: "left shoulder – left hand", "head top – right hand", across characters).
//
// A path is an ordered list of points (a chain, 3 x N) of one or more models that share one q
// (nq): each model owns the block q[first, first + num_coordinates). A model is
//   - a KinematicTree (the library's humanoid, octopus, serial bodies, or any tree): a path point
//     is a link and a point in its frame; points and Jacobians come from forward kinematics;
//   - a user's skeleton, given only as a function that returns a point's position (3) and its
//     Jacobian (3 x num_coordinates of the model) at the model's q block: no KinematicTree.
// An object path has no coordinates: its points are constant or moved by the caller (a chair's
// pipe, a ring of a shirt). update(q) evaluates every path: points(p) (3 x N) and the compact
// Jacobian jacobian(p) (3N x columns(p).size(), column j is coordinate columns(p)[j]: the
// shape of TopologyStep::add_chain(N, columns) / set_chain). add_chain_to(step, p) adds the
// path to a step, set_chains(step) sets every added path each frame, trial_points(q, points)
// gives the points of the added paths at another q (the certification callback of solve).
// docs/kinematics.md ("Paths") has the calls, a frame loop and what the tests check.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cstddef>
#include <functional>
#include <utility>
#include <vector>

#include "topocoords/detail/numeric.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/kinematics/jacobians.hpp"
#include "topocoords/kinematics/point_chain.hpp"
#include "topocoords/kinematics/tree.hpp"
#include "topocoords/step.hpp"

namespace topocoords {

/// A point of a path: model `model`, and on a tree model link `id` with `local` in its frame, on
/// a user model the user's point `id` (local unused).
template <class Scalar>
struct PathPoint {
  int model = -1;
  int id = -1;
  Eigen::Matrix<Scalar, 3, 1> local = Eigen::Matrix<Scalar, 3, 1>::Zero();
};

/// Paths over one configuration q of nq coordinates shared by every model.
template <class Scalar_>
class Paths {
 public:
  using Scalar = Scalar_;
  using Index = Eigen::Index;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Matrix3X = Eigen::Matrix<Scalar, 3, Eigen::Dynamic>;
  /// A user model: point(q_model, id, position, jacobian) sets position (3) and jacobian
  /// (3 x num_coordinates, sized by the caller) of point `id` at the model's coordinates
  /// q_model; jacobian is nullptr when only the position is wanted (trial_points).
  using PointFunction =
      std::function<void(const Vector& q_model, int id, Vector3& position, Matrix* jacobian)>;

  explicit Paths(Index nq) : nq_(nq) {}

  Index num_coordinates() const noexcept { return nq_; }

  /// A tree model: coordinates q[first, first + tree.num_coordinates()). The tree must outlive
  /// the Paths and keep its coordinates. Returns the model index, or -1 (precondition failure)
  /// if the block does not fit in nq.
  int add_model(const KinematicTree<Scalar>& tree, Index first_coordinate) {
    const bool ok = first_coordinate >= 0 && first_coordinate + tree.num_coordinates() <= nq_;
    TOPOCOORDS_ENSURE(ok, "Paths::add_model: the tree's coordinates must fit in q");
    if (!ok) return -1;
    Model m;
    m.tree = &tree;
    m.first = first_coordinate;
    m.size = tree.num_coordinates();
    models_.push_back(std::move(m));
    return static_cast<int>(models_.size()) - 1;
  }

  /// A user model of num_coordinates coordinates q[first, first + num_coordinates), its points
  /// given by `point` (see PointFunction). Returns the model index, or -1 (precondition).
  int add_model(Index num_coordinates, Index first_coordinate, PointFunction point) {
    const bool ok = num_coordinates >= 0 && first_coordinate >= 0 &&
                    first_coordinate + num_coordinates <= nq_ && static_cast<bool>(point);
    TOPOCOORDS_ENSURE(ok, "Paths::add_model: the user model's coordinates must fit in q and "
                          "its point function must be set");
    if (!ok) return -1;
    Model m;
    m.point = std::move(point);
    m.first = first_coordinate;
    m.size = num_coordinates;
    models_.push_back(std::move(m));
    return static_cast<int>(models_.size()) - 1;
  }

  /// A path of any models' points, in order (>= 2 points). Returns its index, or -1
  /// (precondition: an unknown model, link or a non-finite local point).
  int add_path(const std::vector<PathPoint<Scalar>>& points) {
    bool ok = points.size() >= 2;
    for (const PathPoint<Scalar>& p : points) {
      ok = ok && p.model >= 0 && p.model < static_cast<int>(models_.size()) && p.id >= 0 &&
           detail::all_finite(p.local);
      if (ok && models_[static_cast<std::size_t>(p.model)].tree != nullptr) {
        ok = models_[static_cast<std::size_t>(p.model)].tree->valid_link(p.id);
      }
    }
    TOPOCOORDS_ENSURE(ok, "Paths::add_path: >= 2 points, each of a model added before (a link of "
                          "a tree model), with a finite local point");
    if (!ok) return -1;
    Path path;
    path.points = points;
    // one PointChain per tree model, in the path's order of its points
    for (std::size_t k = 0; k < points.size(); ++k) {
      const Model& m = models_[static_cast<std::size_t>(points[k].model)];
      if (m.tree == nullptr) continue;
      Part* part = nullptr;
      for (Part& candidate : path.parts) {
        if (candidate.model == points[k].model) part = &candidate;
      }
      if (part == nullptr) {
        path.parts.push_back(Part{points[k].model, PointChain<Scalar>(), {}});
        part = &path.parts.back();
      }
      part->chain.add_point(*m.tree, points[k].id, points[k].local);
      part->path_point.push_back(static_cast<Index>(k));
    }
    // the compact columns: every coordinate that moves a point, ascending
    std::vector<int> columns;
    for (const Part& part : path.parts) {
      const Model& m = models_[static_cast<std::size_t>(part.model)];
      for (int c : part.chain.coordinates()) columns.push_back(static_cast<int>(m.first) + c);
    }
    for (const PathPoint<Scalar>& p : points) {
      const Model& m = models_[static_cast<std::size_t>(p.model)];
      if (m.tree != nullptr) continue;
      for (Index c = 0; c < m.size; ++c) columns.push_back(static_cast<int>(m.first + c));
    }
    std::sort(columns.begin(), columns.end());
    columns.erase(std::unique(columns.begin(), columns.end()), columns.end());
    path.columns = std::move(columns);
    const Index n = static_cast<Index>(points.size());
    path.P.setZero(3, n);
    path.J.setZero(3 * n, static_cast<Index>(path.columns.size()));
    paths_.push_back(std::move(path));
    return static_cast<int>(paths_.size()) - 1;
  }

  /// A path of a tree model's points (point_path, link_chain or PointChain::add_point).
  int add_path(int model, const PointChain<Scalar>& chain) {
    std::vector<PathPoint<Scalar>> points;
    for (const auto& p : chain.points()) points.push_back(PathPoint<Scalar>{model, p.link, p.local});
    return add_path(points);
  }

  /// A path of a user model's points `ids`, in order.
  int add_path(int model, const std::vector<int>& ids) {
    std::vector<PathPoint<Scalar>> points;
    for (int id : ids) points.push_back(PathPoint<Scalar>{model, id, Vector3::Zero()});
    return add_path(points);
  }

  /// An object: a path of N >= 2 points that no coordinate moves (a rigid prop, or a ring the
  /// caller moves with set_object_points). Its Jacobian has no columns.
  int add_object(const Matrix3X& points) {
    const bool ok = points.cols() >= 2 && detail::all_finite(points);
    TOPOCOORDS_ENSURE(ok, "Paths::add_object: >= 2 finite points");
    if (!ok) return -1;
    Path path;
    path.object = true;
    path.P = points;
    path.J.setZero(3 * points.cols(), 0);
    paths_.push_back(std::move(path));
    return static_cast<int>(paths_.size()) - 1;
  }

  /// Moves an object's points (3 x N of its N). False (precondition) for another shape, a path
  /// that is not an object or non-finite points; nothing changes.
  bool set_object_points(int path, const Matrix3X& points) {
    const bool ok = valid_path(path) && paths_[at(path)].object &&
                    points.cols() == paths_[at(path)].P.cols() && detail::all_finite(points);
    TOPOCOORDS_ENSURE(ok, "Paths::set_object_points: an object path and finite points of its shape");
    if (!ok) return false;
    paths_[at(path)].P = points;
    return true;
  }

  int num_paths() const noexcept { return static_cast<int>(paths_.size()); }
  /// The path's points at the last update (3 x N).
  const Matrix3X& points(int path) const { return paths_[at(path)].P; }
  /// The compact Jacobian at the last update: 3N x columns(path).size(), rows 3k..3k+2 the
  /// point k, column j the coordinate columns(path)[j].
  const Matrix& jacobian(int path) const { return paths_[at(path)].J; }
  const std::vector<int>& columns(int path) const { return paths_[at(path)].columns; }

  /// Forward kinematics of every tree model and every path's points and Jacobian at q (nq).
  /// False (nothing changed) for a q of another size; a non-finite q or a user function's
  /// non-finite output propagates into the points (the step then returns InvalidInput).
  bool update(const Vector& q) {
    if (q.size() != nq_) return false;
    evaluate(q, true);
    return true;
  }

  /// Adds the path to `step` as a chain (add_chain(N, columns), add_constant_chain for an
  /// object); set_chains(step) sets it each frame. A path feeds one step at a time: adding it
  /// again (to a new step) moves it there. Returns the step's chain index (-1 for an unknown
  /// path).
  template <class Solver>
  int add_chain_to(TopologyStep<Scalar, Solver>& step, int path) {
    const bool ok = valid_path(path) && step.num_coordinates() == nq_;
    TOPOCOORDS_ENSURE(ok, "Paths::add_chain_to: a path of these Paths and a step of nq coordinates");
    if (!ok) return -1;
    const Path& p = paths_[at(path)];
    const int chain = p.object ? step.add_constant_chain(p.P.cols()) : step.add_chain(p.P.cols(), p.columns);
    // A path feeds one step's chain: added again (to a new step), its earlier entry goes.
    chains_.erase(std::remove_if(chains_.begin(), chains_.end(),
                                 [path](const std::pair<int, int>& pc) { return pc.first == path; }),
                  chains_.end());
    chains_.push_back({path, chain});
    paths_[at(path)].chained = true;
    return chain;
  }

  /// set_chain (set_chain_points for objects) of every path added with add_chain_to, from the
  /// last update.
  template <class Solver>
  void set_chains(TopologyStep<Scalar, Solver>& step) const {
    for (const auto& pc : chains_) {
      const Path& p = paths_[at(pc.first)];
      if (p.object) {
        step.set_chain_points(pc.second, p.P);
      } else {
        step.set_chain(pc.second, p.P, p.J);
      }
    }
  }

  /// The points of every path added with add_chain_to at another configuration q (positions
  /// only; the paths' own points and Jacobians keep the last update): points[chain] for the
  /// step's chain index, as TopologyStep::solve(q, points_at) wants them. points must hold
  /// every chain of the step (solve passes it so).
  void trial_points(const Vector& q, std::vector<Matrix3X>& points) {
    if (q.size() != nq_) return;
    evaluate(q, false);
    for (const auto& pc : chains_) {
      if (pc.second >= 0 && static_cast<std::size_t>(pc.second) < points.size()) {
        points[static_cast<std::size_t>(pc.second)] = paths_[at(pc.first)].trial;
      }
    }
  }

 private:
  struct Model {
    const KinematicTree<Scalar>* tree = nullptr;
    PointFunction point;
    Index first = 0, size = 0;
    KinematicState<Scalar> state;
    Vector q_block;
    Matrix point_jacobian;  // 3 x size (user models)
  };
  struct Part {  // the points of one tree model on a path
    int model;
    PointChain<Scalar> chain;
    std::vector<Index> path_point;  // point k of the chain is point path_point[k] of the path
  };
  struct Path {
    std::vector<PathPoint<Scalar>> points;
    std::vector<Part> parts;
    std::vector<int> columns;
    bool object = false;
    bool chained = false;  // added to a step: trial_points evaluates it
    Matrix3X P, trial;
    Matrix J;
    Matrix3X part_points;
    Matrix part_jacobian;
  };

  static std::size_t at(int i) { return static_cast<std::size_t>(i); }
  bool valid_path(int p) const { return p >= 0 && p < num_paths(); }

  /// Points and Jacobians of every path at q (into P and J), or with !with_jacobian the points
  /// of the paths added to a step only (into trial).
  void evaluate(const Vector& q, bool with_jacobian) {
    for (Model& m : models_) {
      m.q_block = q.segment(m.first, m.size);
      if (m.tree != nullptr) forward_kinematics_into(*m.tree, m.q_block, m.state);
    }
    for (Path& path : paths_) {
      if (!with_jacobian && !path.chained) continue;  // trial_points: the step's chains only
      if (path.object) {
        path.trial = path.P;
        continue;
      }
      Matrix3X& P = with_jacobian ? path.P : path.trial;
      P.resize(3, static_cast<Index>(path.points.size()));
      if (with_jacobian) path.J.setZero();
      for (const Part& part : path.parts) {
        const Model& m = models_[at(part.model)];
        chain_points_into(m.state, part.chain, path.part_points);
        if (with_jacobian) chain_jacobian_compact_into(*m.tree, m.state, part.chain, path.part_jacobian);
        for (std::size_t k = 0; k < part.path_point.size(); ++k) {
          const Index row = part.path_point[k];
          P.col(row) = path.part_points.col(static_cast<Index>(k));
          if (!with_jacobian) continue;
          const std::vector<int>& own = part.chain.coordinates();
          for (std::size_t j = 0; j < own.size(); ++j) {
            const Index column = column_of(path, static_cast<int>(m.first) + own[j]);
            path.J.block(3 * row, column, 3, 1) =
                path.part_jacobian.block(3 * static_cast<Index>(k), static_cast<Index>(j), 3, 1);
          }
        }
      }
      for (std::size_t k = 0; k < path.points.size(); ++k) {
        Model& m = models_[at(path.points[k].model)];
        if (m.tree != nullptr) continue;
        Vector3 x = Vector3::Zero();
        m.point_jacobian.setZero(3, m.size);
        m.point(m.q_block, path.points[k].id, x, with_jacobian ? &m.point_jacobian : nullptr);
        // entry by entry: gcc 12 at -O3 -march=native (AVX-512) reports a false -Warray-bounds
        // for a Vector3 assigned to a column of a dynamic matrix
        for (Index i = 0; i < 3; ++i) P(i, static_cast<Index>(k)) = x(i);
        if (!with_jacobian) continue;
        const bool shaped = m.point_jacobian.rows() == 3 && m.point_jacobian.cols() == m.size;
        for (Index c = 0; c < m.size; ++c) {
          const Index column = column_of(path, static_cast<int>(m.first + c));
          for (Index i = 0; i < 3; ++i)
            path.J(3 * static_cast<Index>(k) + i, column) = shaped ? m.point_jacobian(i, c) : detail::quiet_nan<Scalar>();
        }
      }
    }
  }

  static Index column_of(const Path& path, int coordinate) {
    const auto it = std::lower_bound(path.columns.begin(), path.columns.end(), coordinate);
    return static_cast<Index>(it - path.columns.begin());
  }

  Index nq_;
  std::vector<Model> models_;
  std::vector<Path> paths_;
  std::vector<std::pair<int, int>> chains_;  // (path, step chain)
};

}  // namespace topocoords
