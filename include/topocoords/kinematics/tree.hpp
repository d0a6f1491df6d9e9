// topocoords/kinematics/tree.hpp — kinematic trees: joints, limits and masses (KinematicTree),
// forward kinematics to link frames (KinematicState), world points of links, the centre of mass.
//
// Link l is moved by joint l:  F_l = F_parent * Offset_l * Motion_l(q_l),  F_root = the root
// transform. The link's origin is the joint centre. Motions per JointType below; q is ordered by
// link index, then inside a joint. Column vectors, right-handed frames, radians, one world frame.
// Bad input fails TOPOCOORDS_ENSURE; if the handler returns, outputs are NaN (never UB).
// A convenience: nothing below the step includes it. Docs: docs/kinematics.md.
#pragma once

#include <algorithm>
#include <limits>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "topocoords/detail/numeric.hpp"
#include "topocoords/detail/rotation.hpp"
#include "topocoords/ensure.hpp"

namespace topocoords {

/// The parent index of a link that hangs from the tree's root frame.
constexpr int kRootLink = -1;
/// "No such link": what add_* return after a failed precondition and find_link for an unknown
/// name. Every function taking a link fails its precondition on it.
constexpr int kNoLink = -2;

/// The joint types, their coordinates and motions (a0, a1, a2: the unit axes Joint::axes in the
/// joint frame). The motion turns (a free joint also translates) about the joint frame's origin.
enum class JointType {
  Fixed,      ///< 0 coordinates, I: an end point, a site, a rigid offset
  Revolute,   ///< 1: Rot(a0, q0)
  Universal,  ///< 2: Rot(a0, q0) Rot(a1, q1), intrinsic: a1 is carried by q0
  /// 3: Rot(a0, q0) Rot(a1, q1) Rot(a2, q2), intrinsic Euler angles in the order a0, a1, a2
  /// (default x, y, z). Gimbal lock where Rot(a1, q1) a2 is parallel to a0 (axes x, y, z: at
  /// q1 = +-pi/2).
  Gimbal,
  /// 3: exp([q]x), q a rotation vector (angle |q|, axis q/|q|); no gimbal lock below |q| = 2 pi.
  /// Keep |q| < pi.
  Ball,
  /// 6: Trans(q0, q1, q2) exp([q3 q4 q5]x): a translation along the joint frame's axes, then a
  /// rotation vector about the translated origin.
  Free
};

/// Number of generalised coordinates of a joint type: 0, 1, 2, 3, 3, 6.
constexpr int joint_dof(JointType type) noexcept {
  switch (type) {
    case JointType::Fixed:
      return 0;
    case JointType::Revolute:
      return 1;
    case JointType::Universal:
      return 2;
    case JointType::Gimbal:
    case JointType::Ball:
      return 3;
    case JointType::Free:
      return 6;
  }
  return 0;
}

/// Number of joint axes a type uses from Joint::axes (columns 0 .. n-1): 0, 1, 2, 3, 0, 0.
constexpr int joint_axis_count(JointType type) noexcept {
  switch (type) {
    case JointType::Revolute:
      return 1;
    case JointType::Universal:
      return 2;
    case JointType::Gimbal:
      return 3;
    default:
      return 0;
  }
}

/// One joint and the link it moves. Read through KinematicTree::joint(); change through the tree.
template <typename Scalar_>
struct Joint {
  using Scalar = Scalar_;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;

  JointType type = JointType::Fixed;
  int parent = kRootLink;
  Matrix3 offset_rotation = Matrix3::Identity();  // joint frame in the parent link's frame
  Vector3 offset_translation = Vector3::Zero();   // joint centre in the parent link's frame
  Matrix3 axes = Matrix3::Identity();             // unit axes a0, a1, a2 as columns, joint frame
  int first_coordinate = 0;  // this joint's coordinates are q[first, first+dof)
  int dof = 0;
  Scalar mass = Scalar(0);              // of the link, for the centre of mass
  Vector3 local_com = Vector3::Zero();  // the link's centre of mass in the link frame
  std::string name;
};

/// A tree of links (a serial body is a tree with one branch), its joint limits and masses.
/// Scalar: float, double, long double or Eigen::AutoDiffScalar (via cast()).
template <typename Scalar_>
class KinematicTree {
 public:
  using Scalar = Scalar_;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using VectorX = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;

  KinematicTree() = default;

  /// Adds a joint of `type` below `parent` (an existing link or kRootLink) with its centre at
  /// `offset` in the parent's frame, and returns the new link's index. `axes` columns 0 .. n-1
  /// (n = joint_axis_count(type)) are the joint axes in the joint frame, normalised here; the rest
  /// is ignored. `offset_rotation` (orthonormal, det +1) turns the joint frame against the parent.
  /// New coordinates get limits (-inf, +inf). Returns kNoLink, adding nothing, if a precondition
  /// fails (unknown parent, a zero or non-finite axis, a non-finite offset, a non-rotation).
  int add_joint(int parent, JointType type, const Vector3& offset,
                const Matrix3& axes = Matrix3::Identity(),
                // by value: moved into the joint (clang-tidy misses the move in the template)
                std::string name = std::string(),  // NOLINT(performance-unnecessary-value-param)
                const Matrix3& offset_rotation = Matrix3::Identity()) {
    const bool parent_ok = parent == kRootLink || (parent >= 0 && parent < num_links());
    TOPOCOORDS_ENSURE(parent == kRootLink || (parent >= 0 && parent < num_links()),
                      "add_joint: parent must be an existing link or kRootLink");
    if (!parent_ok) return kNoLink;
    const bool offset_ok = detail::all_finite(offset);
    TOPOCOORDS_ENSURE(detail::all_finite(offset), "add_joint: offset must be finite");
    if (!offset_ok) return kNoLink;
    const bool rotation_ok = is_rotation(offset_rotation);
    TOPOCOORDS_ENSURE(is_rotation(offset_rotation),
                      "add_joint: offset_rotation must be orthonormal with det +1");
    if (!rotation_ok) return kNoLink;
    Joint<Scalar> joint;
    joint.type = type;
    joint.parent = parent;
    joint.offset_rotation = offset_rotation;
    joint.offset_translation = offset;
    joint.axes = Matrix3::Identity();
    for (int i = 0; i < joint_axis_count(type); ++i) {
      const Scalar n = axes.col(i).norm();
      const bool axis_ok = detail::is_finite(n) && n > Scalar(0);
      TOPOCOORDS_ENSURE(detail::is_finite(n) && n > Scalar(0),
                        "add_joint: joint axes must be finite and non-zero");
      if (!axis_ok) return kNoLink;
      joint.axes.col(i) = axes.col(i) / n;
    }
    joint.first_coordinate = num_coordinates();
    joint.dof = joint_dof(type);
    joint.name = std::move(name);
    const int link = num_links();
    const Eigen::Index nq = num_coordinates() + joint.dof;
    lower_.conservativeResize(nq);
    upper_.conservativeResize(nq);
    for (int i = 0; i < joint.dof; ++i) {
      lower_(joint.first_coordinate + i) = -infinity();
      upper_(joint.first_coordinate + i) = infinity();
      coordinate_link_.push_back(link);
    }
    joints_.push_back(std::move(joint));
    return link;
  }

  int add_fixed(int parent, const Vector3& offset, std::string name = std::string()) {
    return add_joint(parent, JointType::Fixed, offset, Matrix3::Identity(), std::move(name));
  }
  int add_revolute(int parent, const Vector3& offset, const Vector3& axis,
                   std::string name = std::string()) {
    Matrix3 axes = Matrix3::Identity();
    axes.col(0) = axis;
    return add_joint(parent, JointType::Revolute, offset, axes, std::move(name));
  }
  /// Rot(axis0, q0) then Rot(axis1, q1) about the axis turned by q0.
  int add_universal(int parent, const Vector3& offset, const Vector3& axis0, const Vector3& axis1,
                    std::string name = std::string()) {
    Matrix3 axes = Matrix3::Identity();
    axes.col(0) = axis0;
    axes.col(1) = axis1;
    return add_joint(parent, JointType::Universal, offset, axes, std::move(name));
  }
  /// Intrinsic Euler angles about axes.col(0), then col(1), then col(2).
  int add_gimbal(int parent, const Vector3& offset, const Matrix3& axes = Matrix3::Identity(),
                 std::string name = std::string()) {
    return add_joint(parent, JointType::Gimbal, offset, axes, std::move(name));
  }
  int add_ball(int parent, const Vector3& offset, std::string name = std::string()) {
    return add_joint(parent, JointType::Ball, offset, Matrix3::Identity(), std::move(name));
  }
  int add_free(int parent, const Vector3& offset, std::string name = std::string()) {
    return add_joint(parent, JointType::Free, offset, Matrix3::Identity(), std::move(name));
  }

  /// Turns link's joint frame against its parent (orthonormal, det +1). Returns false if a
  /// precondition failed (nothing changed).
  bool set_offset_rotation(int link, const Matrix3& rotation) {
    if (!check_link(link)) return false;
    const bool ok = is_rotation(rotation);
    TOPOCOORDS_ENSURE(is_rotation(rotation), "set_offset_rotation: not a rotation");
    if (ok) joints_[static_cast<std::size_t>(link)].offset_rotation = rotation;
    return ok;
  }

  /// The root frame's pose in the world: x_world = rotation * x_root + translation.
  bool set_root_transform(const Matrix3& rotation, const Vector3& translation) {
    const bool ok = is_rotation(rotation) && detail::all_finite(translation);
    TOPOCOORDS_ENSURE(is_rotation(rotation) && detail::all_finite(translation),
                      "set_root_transform: needs a rotation and a finite translation");
    if (!ok) return false;
    root_rotation_ = rotation;
    root_translation_ = translation;
    return true;
  }

  /// Limits of link's coordinates (vectors of joint(link).dof entries, lower <= upper, +-inf
  /// allowed). Stored only: the kinematics never clamp; the step turns them into bounds.
  template <typename DerivedL, typename DerivedU>
  bool set_limits(int link, const Eigen::MatrixBase<DerivedL>& lower,
                  const Eigen::MatrixBase<DerivedU>& upper) {
    if (!check_link(link)) return false;
    const Joint<Scalar>& j = joints_[static_cast<std::size_t>(link)];
    const bool shape_ok = lower.size() == j.dof && upper.size() == j.dof;
    TOPOCOORDS_ENSURE(lower.size() == j.dof && upper.size() == j.dof,
                      "set_limits: lower and upper need joint(link).dof entries");
    if (!shape_ok) return false;
    bool ordered = true;
    for (int i = 0; i < j.dof; ++i) ordered = ordered && Scalar(lower(i)) <= Scalar(upper(i));
    TOPOCOORDS_ENSURE(ordered, "set_limits: needs lower <= upper (no NaN)");
    if (!ordered) return false;  // nothing changed
    for (int i = 0; i < j.dof; ++i) {
      lower_(j.first_coordinate + i) = Scalar(lower(i));
      upper_(j.first_coordinate + i) = Scalar(upper(i));
    }
    return true;
  }

  bool set_coordinate_limits(int coordinate, const Scalar& lower, const Scalar& upper) {
    const bool ok = coordinate >= 0 && coordinate < num_coordinates() && lower <= upper;
    TOPOCOORDS_ENSURE(coordinate >= 0 && coordinate < num_coordinates() && lower <= upper,
                      "set_coordinate_limits: needs an existing coordinate and lower <= upper");
    if (!ok) return false;
    lower_(coordinate) = lower;
    upper_(coordinate) = upper;
    return true;
  }

  /// Link's mass (>= 0, finite) and centre of mass in the link frame. Default: 0 at the origin.
  bool set_mass(int link, const Scalar& mass, const Vector3& local_com = Vector3::Zero()) {
    if (!check_link(link)) return false;
    const bool ok = detail::is_finite(mass) && mass >= Scalar(0) && detail::all_finite(local_com);
    TOPOCOORDS_ENSURE(detail::is_finite(mass) && mass >= Scalar(0) && detail::all_finite(local_com),
                      "set_mass: needs a finite mass >= 0 and a finite centre");
    if (!ok) return false;
    joints_[static_cast<std::size_t>(link)].mass = mass;
    joints_[static_cast<std::size_t>(link)].local_com = local_com;
    return true;
  }

  int num_links() const noexcept { return static_cast<int>(joints_.size()); }
  int num_coordinates() const noexcept { return static_cast<int>(coordinate_link_.size()); }
  bool valid_link(int link) const noexcept { return link >= 0 && link < num_links(); }

  /// Joint `link` (precondition: valid_link(link)).
  const Joint<Scalar>& joint(int link) const { return joints_[static_cast<std::size_t>(link)]; }
  const std::vector<Joint<Scalar>>& joints() const noexcept { return joints_; }
  int parent(int link) const { return joint(link).parent; }

  /// The first link with this name, or kNoLink.
  int find_link(const std::string& name) const {
    for (int l = 0; l < num_links(); ++l) {
      if (joints_[static_cast<std::size_t>(l)].name == name) return l;
    }
    return kNoLink;
  }

  /// The link whose joint owns coordinate i (0 <= i < num_coordinates()).
  int coordinate_link(int coordinate) const {
    return coordinate_link_[static_cast<std::size_t>(coordinate)];
  }
  /// True for the translational coordinates q0..q2 of a Free joint (metres, not radians).
  bool coordinate_is_linear(int coordinate) const {
    const Joint<Scalar>& j = joint(coordinate_link(coordinate));
    return j.type == JointType::Free && coordinate - j.first_coordinate < 3;
  }

  /// True if `ancestor` is `link` or lies on its path to the root.
  bool is_ancestor(int ancestor, int link) const {
    if (!valid_link(ancestor)) return false;
    for (int l = link; valid_link(l); l = joint(l).parent) {
      if (l == ancestor) return true;
      if (l < ancestor) return false;  // parents have smaller indices
    }
    return false;
  }

  /// Per-coordinate limits, nq entries each (default -inf / +inf).
  const VectorX& lower_limits() const noexcept { return lower_; }
  const VectorX& upper_limits() const noexcept { return upper_; }

  Scalar total_mass() const {
    Scalar m = Scalar(0);
    for (const Joint<Scalar>& j : joints_) m += j.mass;
    return m;
  }

  const Matrix3& root_rotation() const noexcept { return root_rotation_; }
  const Vector3& root_translation() const noexcept { return root_translation_; }

  /// The same tree in another Scalar (e.g. AutoDiff for checking, float for speed).
  template <typename NewScalar>
  KinematicTree<NewScalar> cast() const {
    KinematicTree<NewScalar> out;
    out.joints_.reserve(joints_.size());
    for (const Joint<Scalar>& j : joints_) {
      Joint<NewScalar> c;
      c.type = j.type;
      c.parent = j.parent;
      c.offset_rotation = j.offset_rotation.template cast<NewScalar>();
      c.offset_translation = j.offset_translation.template cast<NewScalar>();
      c.axes = j.axes.template cast<NewScalar>();
      c.first_coordinate = j.first_coordinate;
      c.dof = j.dof;
      c.mass = static_cast<NewScalar>(j.mass);
      c.local_com = j.local_com.template cast<NewScalar>();
      c.name = j.name;
      out.joints_.push_back(std::move(c));
    }
    out.coordinate_link_ = coordinate_link_;
    out.lower_ = lower_.template cast<NewScalar>();
    out.upper_ = upper_.template cast<NewScalar>();
    out.root_rotation_ = root_rotation_.template cast<NewScalar>();
    out.root_translation_ = root_translation_.template cast<NewScalar>();
    return out;
  }

 private:
  template <typename>
  friend class KinematicTree;

  static Scalar infinity() { return Scalar(std::numeric_limits<double>::infinity()); }

  static bool is_rotation(const Matrix3& r) {
    using std::sqrt;
    if (!detail::all_finite(r)) return false;
    const Scalar tol = Scalar(sqrt(std::numeric_limits<Scalar>::epsilon()));
    const Scalar orth = (r.transpose() * r - Matrix3::Identity()).cwiseAbs().maxCoeff();
    const Scalar det = detail::kinematics::cross(r.col(0), r.col(1)).dot(r.col(2));
    return orth <= tol && det > Scalar(0);
  }

  bool check_link(int link) const {
    TOPOCOORDS_ENSURE(link >= 0 && link < num_links(), "link must be an existing link");
    return valid_link(link);
  }

  std::vector<Joint<Scalar>> joints_;
  std::vector<int> coordinate_link_;
  VectorX lower_;
  VectorX upper_;
  Matrix3 root_rotation_ = Matrix3::Identity();
  Vector3 root_translation_ = Vector3::Zero();
};

/// The result of forward kinematics, and the workspace of every function of the kinematics.
/// Reuse one per tree: after the first call no function of the kinematics allocates.
template <typename Scalar_>
struct KinematicState {
  using Scalar = Scalar_;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;

  std::vector<Matrix3> rotation;  // link frame -> world, per link
  std::vector<Vector3> origin;    // link origin (joint centre) in the world, per link
  // 3 x nq: column i is the world-frame axis of coordinate i: the angular velocity per unit
  // dq_i (about origin[coordinate_link(i)]), or for a linear coordinate the velocity.
  Eigen::Matrix<Scalar, 3, Eigen::Dynamic> axis;
  std::vector<Vector3> subtree_moment;  // sum of mass * world centre over link's subtree
  std::vector<Scalar> subtree_mass;     // sum of masses over link's subtree
};

namespace detail {
namespace kinematics {

/// True if `state` has the sizes forward_kinematics_into gives on `tree`; else fails the
/// precondition.
template <typename Scalar>
bool state_matches(const KinematicTree<Scalar>& tree, const KinematicState<Scalar>& state) {
  const auto nl = static_cast<std::size_t>(tree.num_links());
  const bool state_sized_for_tree = state.rotation.size() == nl && state.origin.size() == nl &&
                                    state.subtree_moment.size() == nl &&
                                    state.subtree_mass.size() == nl &&
                                    state.axis.cols() == tree.num_coordinates();
  TOPOCOORDS_ENSURE(state_sized_for_tree,
                    "the state must come from forward_kinematics_into on this tree");
  return state_sized_for_tree;
}

}  // namespace kinematics
}  // namespace detail

/// Forward kinematics: fills state (link rotations and origins, the world axis of every
/// coordinate, subtree mass moments) for the configuration q (nq-vector, column or row).
/// Allocates only when the state's sizes change. A q of the wrong size fails the precondition
/// and gives an all-NaN state of the right sizes.
template <typename Scalar, typename Derived>
void forward_kinematics_into(const KinematicTree<Scalar>& tree, const Eigen::MatrixBase<Derived>& q,
                             KinematicState<Scalar>& state) {
  static_assert(std::is_same<typename Derived::Scalar, Scalar>::value,
                "q must have the tree's Scalar (use tree.cast<...>())");
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  const int nl = tree.num_links();
  const int nq = tree.num_coordinates();
  state.rotation.resize(static_cast<std::size_t>(nl));
  state.origin.resize(static_cast<std::size_t>(nl));
  state.subtree_moment.resize(static_cast<std::size_t>(nl));
  state.subtree_mass.resize(static_cast<std::size_t>(nl));
  if (state.axis.cols() != nq) state.axis.resize(3, nq);

  const bool q_ok = (q.rows() == 1 || q.cols() == 1 || nq == 0) && q.size() == nq;
  TOPOCOORDS_ENSURE((q.rows() == 1 || q.cols() == 1 || nq == 0) && q.size() == nq,
                    "forward_kinematics: q must be a vector of tree.num_coordinates() entries");
  if (!q_ok) {
    const Scalar nan = detail::quiet_nan<Scalar>();
    std::fill(state.rotation.begin(), state.rotation.end(), Matrix3::Constant(nan));
    std::fill(state.origin.begin(), state.origin.end(), Vector3::Constant(nan));
    std::fill(state.subtree_moment.begin(), state.subtree_moment.end(), Vector3::Constant(nan));
    std::fill(state.subtree_mass.begin(), state.subtree_mass.end(), nan);
    state.axis.setConstant(nan);
    return;
  }
  // Row or column, a plain vector or a block maps without a copy; an expression is evaluated.
  const Eigen::Ref<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>> qv(q);

  for (int l = 0; l < nl; ++l) {
    const auto ul = static_cast<std::size_t>(l);
    const Joint<Scalar>& j = tree.joint(l);
    const bool at_root = j.parent < 0;
    const Matrix3& parent_rotation =
        at_root ? tree.root_rotation() : state.rotation[static_cast<std::size_t>(j.parent)];
    const Vector3& parent_origin =
        at_root ? tree.root_translation() : state.origin[static_cast<std::size_t>(j.parent)];
    Matrix3 frame = parent_rotation * j.offset_rotation;  // joint frame -> world
    Vector3 origin = parent_origin + parent_rotation * j.offset_translation;
    const int c = j.first_coordinate;
    switch (j.type) {
      case JointType::Fixed:
        break;
      case JointType::Revolute:
      case JointType::Universal:
      case JointType::Gimbal:
        // Intrinsic: each axis is carried by the rotations before it.
        for (int i = 0; i < j.dof; ++i) {
          const Vector3 a = j.axes.col(i);
          state.axis.col(c + i) = frame * a;
          frame = frame * detail::kinematics::axis_rotation<Scalar>(a, qv(c + i));
        }
        break;
      case JointType::Ball:
      case JointType::Free: {
        int r = c;
        if (j.type == JointType::Free) {
          origin += frame * Vector3(qv(c), qv(c + 1), qv(c + 2));
          state.axis.template middleCols<3>(c) = frame;
          r = c + 3;
        }
        Matrix3 e, jl;
        detail::kinematics::rotation_vector_exp<Scalar>(Vector3(qv(r), qv(r + 1), qv(r + 2)), e,
                                                        jl);
        state.axis.template middleCols<3>(r) = frame * jl;
        frame = frame * e;
        break;
      }
    }
    state.rotation[ul] = frame;
    state.origin[ul] = origin;
    state.subtree_mass[ul] = j.mass;
    state.subtree_moment[ul] = j.mass * (frame * j.local_com + origin);
  }
  for (int l = nl - 1; l >= 0; --l) {  // children come after their parents
    const int p = tree.joint(l).parent;
    if (p >= 0) {
      state.subtree_mass[static_cast<std::size_t>(p)] +=
          state.subtree_mass[static_cast<std::size_t>(l)];
      state.subtree_moment[static_cast<std::size_t>(p)] +=
          state.subtree_moment[static_cast<std::size_t>(l)];
    }
  }
}

template <typename Scalar, typename Derived>
KinematicState<Scalar> forward_kinematics(const KinematicTree<Scalar>& tree,
                                          const Eigen::MatrixBase<Derived>& q) {
  KinematicState<Scalar> state;
  forward_kinematics_into(tree, q, state);
  return state;
}

/// The world position of the point `local` (link frame) of `link`. NaN for an invalid link.
template <typename Scalar, typename DerivedX>
Eigen::Matrix<Scalar, 3, 1> link_point(const KinematicState<Scalar>& state, int link,
                                       const Eigen::MatrixBase<DerivedX>& local) {
  const bool ok = link >= 0 && static_cast<std::size_t>(link) < state.origin.size();
  TOPOCOORDS_ENSURE(link >= 0 && static_cast<std::size_t>(link) < state.origin.size(),
                    "link_point: link must be a link of the state");
  if (!ok) return Eigen::Matrix<Scalar, 3, 1>::Constant(detail::quiet_nan<Scalar>());
  const auto ul = static_cast<std::size_t>(link);
  return state.rotation[ul] * local + state.origin[ul];
}

/// The centre of mass of the whole tree in the world (sum of link masses * centres / total).
/// A tree of total mass 0 fails the precondition: NaN.
template <typename Scalar>
Eigen::Matrix<Scalar, 3, 1> center_of_mass(const KinematicTree<Scalar>& tree,
                                           const KinematicState<Scalar>& state) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  const Scalar total = tree.total_mass();
  const bool ok = total > Scalar(0);
  TOPOCOORDS_ENSURE(total > Scalar(0), "center_of_mass: the tree has no mass (set_mass)");
  if (!ok || !detail::kinematics::state_matches(tree, state)) {
    return Vector3::Constant(detail::quiet_nan<Scalar>());
  }
  Vector3 moment = Vector3::Zero();
  for (int l = 0; l < tree.num_links(); ++l) {
    if (tree.parent(l) < 0) moment += state.subtree_moment[static_cast<std::size_t>(l)];
  }
  return moment / total;
}

}  // namespace topocoords
