// tests/tidy/tidy_headers.cpp — the one translation unit clang-tidy reads in CI (preset "tidy"):
// every public header, with its templates instantiated for double and float through the calls a
// user makes (kernel, gradients, coordinates, desired matrices, QP, kinematics, the step with a
// guard and a certification callback, keyframe tracking, loops). It is compiled, never run.
#include <topocoords/topocoords.hpp>

#include <vector>

namespace {

template <class S>
using Points = Eigen::Matrix<S, 3, Eigen::Dynamic>;

template <class S>
S kernel_calls(const Points<S>& a, const Points<S>& b) {
  const auto T = topocoords::writhe_matrix(a, b);
  const auto Ts = topocoords::self_writhe_matrix(a);
  const auto g = topocoords::segment_gli_with_gradient(a.col(0), a.col(1), b.col(0), b.col(1));
  const auto blocks = topocoords::writhe_matrix_gradients(a, b);
  const auto c = topocoords::topology_coordinates(T);
  const auto Td = topocoords::desired_writhe_matrix<S>(T.rows(), T.cols(), c);
  const S d = topocoords::chain_distance(a, b);
  const auto swept = topocoords::swept_contact(a.col(0), a.col(1), b.col(0), b.col(1));
  return T.sum() + Ts.sum() + g.value + Td.sum() + d + swept.min_distance +
         blocks.g.sum() + topocoords::linking_number(a, b);
}

/// VectorSpace's functions in a type of its own: the keyframe helpers' generic path.
template <class S>
struct FlatSpace {
  using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
  static Eigen::Index tangent_size(const Vector& x) { return x.size(); }
  static Vector retract(const Vector& x, const Vector& dx) { return x + dx; }
  static Vector difference(const Vector& b, const Vector& a) { return b - a; }
};

template <class S>
S step_calls() {
  const topocoords::KinematicTree<S> tree = topocoords::make_humanoid<S>();
  topocoords::KinematicState<S> state;
  const Eigen::Index nq = tree.num_coordinates();
  const Eigen::Matrix<S, Eigen::Dynamic, 1> q = Eigen::Matrix<S, Eigen::Dynamic, 1>::Zero(nq);
  topocoords::forward_kinematics_into(tree, q, state);
  const auto left = topocoords::point_path(tree, tree.find_link("l_shoulder"), tree.find_link("l_hand_tip"));
  const auto right = topocoords::point_path(tree, tree.find_link("r_shoulder"), tree.find_link("r_hand_tip"));

  topocoords::TopologyStep<S> step(nq);
  const int a = step.add_chain(left.size());
  const int b = step.add_chain(right.size());
  step.set_chain_radius(a, S(0.04));
  const int track = step.add_pair_tracking(a, b);
  step.add_writhe_bound(a, b, S(0.5));
  const int floor = step.add_inequality_rows(1);
  const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> K = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>::Zero(1, nq);
  step.set_inequality_rows(floor, K, Eigen::Matrix<S, 1, 1>::Constant(S(-1)),
                           Eigen::Matrix<S, 1, 1>::Constant(S(1)));
  auto load = [&](const Eigen::Matrix<S, Eigen::Dynamic, 1>& qq) {
    topocoords::forward_kinematics_into(tree, qq, state);
    step.set_chain(a, topocoords::chain_points(state, left), topocoords::chain_jacobian(tree, state, left));
    step.set_chain(b, topocoords::chain_points(state, right), topocoords::chain_jacobian(tree, state, right));
  };
  auto points_at = [&](const Eigen::Matrix<S, Eigen::Dynamic, 1>& qq, std::vector<Points<S>>& points) {
    topocoords::KinematicState<S> trial;
    topocoords::forward_kinematics_into(tree, qq, trial);
    points[static_cast<std::size_t>(a)] = topocoords::chain_points(trial, left);
    points[static_cast<std::size_t>(b)] = topocoords::chain_points(trial, right);
  };
  load(q);
  step.set_target(track, topocoords::desired_writhe_matrix<S>(
                             left.size() - 1, right.size() - 1,
                             topocoords::TopologyCoordinates<S>{S(0.5), S(0), Eigen::Matrix<S, 2, 1>::Zero()}));
  S total = step.solve(q).sum() + step.solve(q, points_at).sum();

  const std::vector<topocoords::TopologyCoordinates<S>> from{topocoords::TopologyCoordinates<S>{}};
  const std::vector<topocoords::TopologyCoordinates<S>> to{
      topocoords::TopologyCoordinates<S>{S(0.3), S(0), Eigen::Matrix<S, 2, 1>::Zero()}};
  const auto segment = topocoords::track_keyframe_segment(step, {track}, from, to, q, q, 2, load);
  total += segment.q.sum();
  // The generic configuration-space path (FlatSpace is not VectorSpace).
  const auto on_space = topocoords::track_keyframe_segment(step, {track}, from, to, q, q, 2, load,
                                                           -1, S(100), FlatSpace<S>());
  total += on_space.q.sum() + topocoords::interpolate_joints(q, q, S(0.5), FlatSpace<S>()).sum();

  // Paths on the tree (and an object) as the chains of a second step, and keyframe authoring.
  topocoords::Paths<S> paths(nq);
  const int model = paths.add_model(tree, 0);
  const int arms = paths.add_path(model, left);
  const int prop = paths.add_object(Points<S>::Zero(3, 2));
  topocoords::TopologyStep<S> authoring(nq);
  const int ca = paths.add_chain_to(authoring, arms), cb = paths.add_chain_to(authoring, prop);
  const int tangle = authoring.add_writhe_tracking({{ca, cb}}, {S(1)});
  paths.update(q);
  auto load_paths = [&](const Eigen::Matrix<S, Eigen::Dynamic, 1>& qq) {
    paths.update(qq);
    paths.set_chains(authoring);
  };
  auto trial = [&](const Eigen::Matrix<S, Eigen::Dynamic, 1>& qq, std::vector<Points<S>>& points) {
    paths.trial_points(qq, points);
  };
  topocoords::KeyframeAuthoringOptions<S> authoring_options;
  authoring_options.max_frames = 2;
  const auto keyframe = topocoords::make_keyframe(
      authoring, {topocoords::KeyframeTarget<S>::writhe(tangle, S(0.1))}, q, load_paths,
      authoring_options, [](int, const Eigen::Matrix<S, Eigen::Dynamic, 1>&) {}, trial);
  total += keyframe.q.sum();

  // Two characters' switch and a topology-preserving drag on the authoring step.
  topocoords::Characters<S> cast(nq);
  cast.add(0, nq);
  cast.apply(authoring);
  topocoords::TopologyDrag<topocoords::TopologyStep<S>> drag(authoring, {{ca, cb}});
  std::vector<Points<S>> now = {paths.points(arms), paths.points(prop)};
  drag.hold(now);
  drag.set_effector(Eigen::Matrix<S, 3, 1>::Zero(), Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>::Zero(3, nq),
                    Eigen::Matrix<S, 3, 1>::Ones());
  total += drag.effector_error() + drag.hold_writhe_error();

  const int ring = step.add_constant_chain(5);
  topocoords::LoopSequence<topocoords::TopologyStep<S>> loops(step, a, {ring});
  loops.prepare();
  return total;
}

}  // namespace

int main() {
  Points<double> a(3, 4), b(3, 4);
  a << 0, 1, 2, 3, 0, 0, 1, 1, 0, 0, 0, 1;
  b << 0, 1, 2, 3, 1, 1, 0, 0, 1, -1, 1, -1;
  const double x = kernel_calls<double>(a, b) + step_calls<double>();
  const float y = kernel_calls<float>(a.cast<float>(), b.cast<float>()) + step_calls<float>();
  return x + static_cast<double>(y) > 0 ? 0 : 1;
}
