// Benchmarks for topocoords/kinematics/: forward kinematics and point Jacobians per frame, through
// the allocation-free _into path, for the 42-DOF humanoid and the 288-DOF octopus.
//
// Run: bench_chain --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// Each benchmark advances q by a small step per iteration (as a controller would) so that
// nothing is hoisted out of the loop. "frames/s" is FK + outputs per second. The baselines in
// the same run: FK alone, and zeroing the dense Jacobian (the memory floor of the dense layout).
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"

namespace {

using topocoords::JointType;
using topocoords::KinematicState;
using topocoords::KinematicTree;
using topocoords::PointChain;

template <typename Scalar>
Eigen::Matrix<Scalar, Eigen::Dynamic, 1> random_q(int n, unsigned seed, double scale) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-scale, scale);
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> q(n);
  for (int i = 0; i < n; ++i) q(i) = static_cast<Scalar>(u(rng));
  return q;
}

template <typename Scalar>
PointChain<Scalar> all_links(const KinematicTree<Scalar>& tree) {
  std::vector<int> links;
  for (int l = 0; l < tree.num_links(); ++l) links.push_back(l);
  return topocoords::link_chain(tree, links);
}

/// The humanoid's five controlled chains: two arms from the clavicle, two legs from the hip,
/// spine to head top.
template <typename Scalar>
std::vector<PointChain<Scalar>> humanoid_limbs(const KinematicTree<Scalar>& t) {
  const auto path = [&t](const char* a, const char* b) {
    return topocoords::point_path(t, t.find_link(a), t.find_link(b));
  };
  return {path("l_clavicle", "l_hand_tip"), path("r_clavicle", "r_hand_tip"),
          path("l_hip", "l_toe_tip"), path("r_hip", "r_toe_tip"), path("spine", "head_top")};
}

template <typename Scalar>
std::vector<PointChain<Scalar>> octopus_legs(const KinematicTree<Scalar>& t) {
  std::vector<PointChain<Scalar>> legs;
  for (int i = 0; i < 8; ++i) {
    const std::string leg = "leg" + std::to_string(i) + "_";
    legs.push_back(topocoords::point_path(t, t.find_link(leg + "0"), t.find_link(leg + "tip")));
  }
  return legs;
}

template <typename Scalar>
KinematicTree<Scalar> model(int which) {
  return which == 0 ? topocoords::make_humanoid<Scalar>() : topocoords::make_octopus<Scalar>();
}

void set_counters(benchmark::State& state, const KinematicTree<double>& tree) {
  state.SetItemsProcessed(state.iterations());
  state.counters["frames/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["dof"] = tree.num_coordinates();
}

/// Baseline: forward kinematics only (link frames, coordinate axes, mass moments).
template <typename Scalar>
void BM_FK(benchmark::State& state) {
  const auto tree = model<Scalar>(static_cast<int>(state.range(0)));
  auto q = random_q<Scalar>(tree.num_coordinates(), 1, 0.5);
  const auto dq = random_q<Scalar>(tree.num_coordinates(), 2, 1e-4);
  KinematicState<Scalar> ks;
  for (auto _ : state) {
    topocoords::forward_kinematics_into(tree, q, ks);
    benchmark::DoNotOptimize(ks.origin.data());
    benchmark::ClobberMemory();
    q += dq;
  }
  set_counters(state, model<double>(static_cast<int>(state.range(0))));
}

/// FK + the points of every link + the full dense Jacobian (3 x links) x nq of every link.
template <typename Scalar>
void BM_FK_FullJacobian(benchmark::State& state) {
  const auto tree = model<Scalar>(static_cast<int>(state.range(0)));
  const auto chain = all_links(tree);
  auto q = random_q<Scalar>(tree.num_coordinates(), 1, 0.5);
  const auto dq = random_q<Scalar>(tree.num_coordinates(), 2, 1e-4);
  KinematicState<Scalar> ks;
  Eigen::Matrix<Scalar, 3, Eigen::Dynamic> points;
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> jac;
  for (auto _ : state) {
    topocoords::forward_kinematics_into(tree, q, ks);
    topocoords::chain_points_into(ks, chain, points);
    topocoords::chain_jacobian_into(tree, ks, chain, jac);
    benchmark::DoNotOptimize(jac.data());
    benchmark::ClobberMemory();
    q += dq;
  }
  set_counters(state, model<double>(static_cast<int>(state.range(0))));
  state.counters["rows"] = static_cast<double>(jac.rows());
}

/// FK + points and dense (3N) x nq Jacobians of the controlled chains (humanoid: 5 limbs,
/// octopus: 8 legs), each its own matrix as the step would consume them.
template <typename Scalar>
void BM_FK_ChainJacobians(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  const auto tree = model<Scalar>(which);
  const auto chains = which == 0 ? humanoid_limbs(tree) : octopus_legs(tree);
  auto q = random_q<Scalar>(tree.num_coordinates(), 1, 0.5);
  const auto dq = random_q<Scalar>(tree.num_coordinates(), 2, 1e-4);
  KinematicState<Scalar> ks;
  std::vector<Eigen::Matrix<Scalar, 3, Eigen::Dynamic>> points(chains.size());
  std::vector<Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>> jacs(chains.size());
  for (auto _ : state) {
    topocoords::forward_kinematics_into(tree, q, ks);
    for (std::size_t c = 0; c < chains.size(); ++c) {
      topocoords::chain_points_into(ks, chains[c], points[c]);
      topocoords::chain_jacobian_into(tree, ks, chains[c], jacs[c]);
    }
    benchmark::DoNotOptimize(jacs.data());
    benchmark::ClobberMemory();
    q += dq;
  }
  set_counters(state, model<double>(which));
}

/// As BM_FK_ChainJacobians, with the compact Jacobians ((3N) x coordinates that move the chain).
template <typename Scalar>
void BM_FK_ChainJacobiansCompact(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  const auto tree = model<Scalar>(which);
  const auto chains = which == 0 ? humanoid_limbs(tree) : octopus_legs(tree);
  auto q = random_q<Scalar>(tree.num_coordinates(), 1, 0.5);
  const auto dq = random_q<Scalar>(tree.num_coordinates(), 2, 1e-4);
  KinematicState<Scalar> ks;
  std::vector<Eigen::Matrix<Scalar, 3, Eigen::Dynamic>> points(chains.size());
  std::vector<Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>> jacs(chains.size());
  for (auto _ : state) {
    topocoords::forward_kinematics_into(tree, q, ks);
    for (std::size_t c = 0; c < chains.size(); ++c) {
      topocoords::chain_points_into(ks, chains[c], points[c]);
      topocoords::chain_jacobian_compact_into(tree, ks, chains[c], jacs[c]);
    }
    benchmark::DoNotOptimize(jacs.data());
    benchmark::ClobberMemory();
    q += dq;
  }
  set_counters(state, model<double>(which));
}

/// FK + centre of mass + its 3 x nq Jacobian.
void BM_FK_CenterOfMass(benchmark::State& state) {
  const auto tree = model<double>(static_cast<int>(state.range(0)));
  auto q = random_q<double>(tree.num_coordinates(), 1, 0.5);
  const auto dq = random_q<double>(tree.num_coordinates(), 2, 1e-4);
  KinematicState<double> ks;
  Eigen::Matrix3Xd jac;
  for (auto _ : state) {
    topocoords::forward_kinematics_into(tree, q, ks);
    Eigen::Vector3d com = topocoords::center_of_mass(tree, ks);
    topocoords::center_of_mass_jacobian_into(tree, ks, jac);
    benchmark::DoNotOptimize(com.data());
    benchmark::DoNotOptimize(jac.data());
    benchmark::ClobberMemory();
    q += dq;
  }
  set_counters(state, tree);
}

/// Baseline: only zeroing a matrix of the full dense Jacobian's size.
void BM_Baseline_ZeroFullJacobian(benchmark::State& state) {
  const auto tree = model<double>(static_cast<int>(state.range(0)));
  Eigen::MatrixXd jac(3 * tree.num_links(), tree.num_coordinates());
  for (auto _ : state) {
    jac.setZero();
    benchmark::DoNotOptimize(jac.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, tree);
}

/// Baseline: one sin and one cos per coordinate, the trigonometric floor of FK.
void BM_Baseline_SinCos(benchmark::State& state) {
  const auto tree = model<double>(static_cast<int>(state.range(0)));
  auto q = random_q<double>(tree.num_coordinates(), 1, 0.5);
  const auto dq = random_q<double>(tree.num_coordinates(), 2, 1e-4);
  Eigen::VectorXd s(tree.num_coordinates()), c(tree.num_coordinates());
  for (auto _ : state) {
    for (Eigen::Index i = 0; i < q.size(); ++i) {
      s(i) = std::sin(q(i));
      c(i) = std::cos(q(i));
    }
    benchmark::DoNotOptimize(s.data());
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
    q += dq;
  }
  set_counters(state, tree);
}

// Argument: 0 = humanoid (42 DOF, 28 links), 1 = octopus (288 DOF, 105 links).
BENCHMARK_TEMPLATE(BM_FK, double)->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_FK_FullJacobian, double)->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_FK_FullJacobian, float)->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_FK_ChainJacobians, double)->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_FK_ChainJacobiansCompact, double)->Arg(0)->Arg(1);
BENCHMARK(BM_FK_CenterOfMass)->Arg(0)->Arg(1);
BENCHMARK(BM_Baseline_ZeroFullJacobian)->Arg(0)->Arg(1);
BENCHMARK(BM_Baseline_SinCos)->Arg(0)->Arg(1);

}  // namespace

BENCHMARK_MAIN();
