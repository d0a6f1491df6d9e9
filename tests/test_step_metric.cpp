// Tests of TopologyStep::set_metric and set_step_limits (topocoords/step.hpp): the regulariser
// 1/2 dq' W dq of eq. (9) and the per-coordinate boxes on dq.
//
// Oracles: the closed form dq = (W + G'G)^-1 G'(-e) of an unconstrained least-squares step
// (soft kinematic rows, or a pair's tracking rows with writhe_jacobian), the separable clamp of
// a step with K = I, the bits of a step without the calls, and the diagonal path against the
// dense path on the same W.
#include <catch2/catch.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "support/counting_new.hpp"
#include "support/serial_chains.hpp"
#include "topocoords/step.hpp"

namespace {

using topocoords::KinematicMode;
using topocoords::StepStatus;
using topocoords::TopologyStep;
template <class S>
using MatX = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
template <class S>
using VecX = Eigen::Matrix<S, Eigen::Dynamic, 1>;

template <class S>
S tol() {
  return std::sqrt(std::numeric_limits<S>::epsilon()) * S(10);  // 1.5e-7 double, 3.5e-3 float
}

template <class S>
MatX<S> random_matrix(std::mt19937_64& rng, Eigen::Index rows, Eigen::Index cols) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  MatX<S> M(rows, cols);
  for (Eigen::Index j = 0; j < cols; ++j) {
    for (Eigen::Index i = 0; i < rows; ++i) M(i, j) = static_cast<S>(u(rng));
  }
  return M;
}

/// A step over nq coordinates with one soft kinematic task K dq ~ r, no chains, no trust region.
template <class S>
struct LeastSquares {
  TopologyStep<S> step;
  int task;
  MatX<S> K;
  VecX<S> r;
  LeastSquares(Eigen::Index nq, Eigen::Index m, S weight, std::mt19937_64& rng)
      : step(nq), K(random_matrix<S>(rng, m, nq)), r(random_matrix<S>(rng, m, 1)) {
    task = step.add_kinematic_rows(m, KinematicMode::Soft, weight);
    step.set_kinematic_rows(task, K, r);
    step.settings().max_step = std::numeric_limits<S>::infinity();
  }
  /// (W + w K'K)^-1 w K' r, in long double.
  VecX<S> closed_form(const MatX<S>& W, S weight) const {
    using L = long double;
    const MatX<L> Kl = K.template cast<L>();
    const MatX<L> H = W.template cast<L>() + L(weight) * Kl.transpose() * Kl;
    const VecX<L> rhs = L(weight) * Kl.transpose() * r.template cast<L>();
    return H.llt().solve(rhs).template cast<S>();
  }
};

using Scene = topocoords_test::SerialChains;

/// Two crossing chains of 4 universal-joint segments, a tracked pair; fk at q.
struct TrackingScene {
  Scene scene{{4, 4}, {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.05, 0, 0)}};
  TopologyStep<double> step{scene.nq()};
  int a, b, task;
  Eigen::VectorXd q;
  explicit TrackingScene(std::mt19937_64& rng, bool bounded = false) {
    a = step.add_chain(scene.chains[0].size());
    b = step.add_chain(scene.chains[1].size());
    task = step.add_pair_tracking(a, b, 1.0, bounded);
    std::uniform_real_distribution<double> u(-0.3, 0.3);
    q = Eigen::VectorXd::NullaryExpr(scene.nq(), [&]() { return u(rng); });
    scene.fk(q);
    step.set_chain(a, scene.points(0), scene.jacobian(0));
    step.set_chain(b, scene.points(1), scene.jacobian(1));
    const Eigen::MatrixXd T = topocoords::writhe_matrix(scene.points(0), scene.points(1));
    step.set_target(task, (T.array() + 0.01).matrix());
  }
};

bool returning_ensure_failures = false;
void returning_handler(const char*, const char*, const char*, int) { returning_ensure_failures = true; }

}  // namespace

TEMPLATE_TEST_CASE("step metric: a diagonal W_kk = 100 makes dq_k ~100x smaller, as the closed form says",
                   "", float, double) {
  using S = TestType;
  std::mt19937_64 rng(101);
  const Eigen::Index nq = 6, m = 4;
  const S weight = S(1e-4);  // G'G << W: dq ~ W^-1 G'(-e)
  LeastSquares<S> ls(nq, m, weight, rng);
  const VecX<S> dq_identity = ls.step.solve(VecX<S>::Zero(nq));
  REQUIRE(ls.step.report().status == StepStatus::Solved);
  VecX<S> w = VecX<S>::Ones(nq);
  w(2) = S(100);
  REQUIRE(ls.step.set_metric(w));
  const VecX<S> dq = ls.step.solve(VecX<S>::Zero(nq));
  REQUIRE(ls.step.report().status == StepStatus::Solved);
  CHECK(ls.step.problem().hessian_form == topocoords::QpHessianForm::DiagonalPlusGram);
  const VecX<S> expected = ls.closed_form(MatX<S>(w.asDiagonal()), weight);
  CAPTURE(dq.transpose(), expected.transpose());
  CHECK((dq - expected).norm() <= tol<S>() * expected.norm());
  CHECK(std::abs(dq(2) * S(100) / dq_identity(2) - S(1)) < S(0.01));
  for (Eigen::Index k = 0; k < nq; ++k) {
    // the others move by the O(G'G) coupling only
    if (k != 2) CHECK(std::abs(dq(k) - dq_identity(k)) <= S(1e-3) * dq_identity.norm());
  }
  // and with a strong task the closed form still holds (the metric trades against G'G)
  LeastSquares<S> strong(nq, m, S(3), rng);
  REQUIRE(strong.step.set_metric(w));
  const VecX<S> dq_strong = strong.step.solve(VecX<S>::Zero(nq));
  const VecX<S> expected_strong = strong.closed_form(MatX<S>(w.asDiagonal()), S(3));
  CHECK((dq_strong - expected_strong).norm() <= tol<S>() * expected_strong.norm());
}

TEMPLATE_TEST_CASE("step metric: a dense SPD W gives the closed form (W + G'G)^-1 G'(-e)", "", float,
                   double) {
  using S = TestType;
  std::mt19937_64 rng(202);
  const Eigen::Index nq = 7, m = 5;
  LeastSquares<S> ls(nq, m, S(2), rng);
  const MatX<S> A = random_matrix<S>(rng, nq, nq);
  const MatX<S> W = A * A.transpose() + MatX<S>::Identity(nq, nq);
  REQUIRE(ls.step.set_metric(W));
  const VecX<S> dq = ls.step.solve(VecX<S>::Zero(nq));
  REQUIRE(ls.step.report().status == StepStatus::Solved);
  CHECK(ls.step.problem().hessian_form == topocoords::QpHessianForm::Dense);
  const VecX<S> expected = ls.closed_form(W, S(2));
  CAPTURE(dq.transpose(), expected.transpose());
  CHECK((dq - expected).norm() <= tol<S>() * expected.norm());
  // back to a diagonal: the structured form again
  REQUIRE(ls.step.set_metric(VecX<S>::Ones(nq)));
  ls.step.solve(VecX<S>::Zero(nq));
  CHECK(ls.step.problem().hessian_form == topocoords::QpHessianForm::DiagonalPlusGram);
  CHECK((ls.step.dq() - ls.closed_form(MatX<S>::Identity(nq, nq), S(2))).norm() <= tol<S>() * expected.norm());
}

TEST_CASE("step metric: pair tracking with a diagonal and a dense W against the closed form") {
  std::mt19937_64 rng(303);
  TrackingScene ts(rng);
  ts.step.settings().max_step = std::numeric_limits<double>::infinity();
  ts.step.settings().guard.enabled = false;
  ts.step.settings().certify.enabled = false;
  const Eigen::Index nq = ts.scene.nq();
  std::uniform_real_distribution<double> u(0.5, 50.0);
  const Eigen::VectorXd w = Eigen::VectorXd::NullaryExpr(nq, [&]() { return u(rng); });
  const Eigen::MatrixXd A = random_matrix<double>(rng, nq, nq);
  const Eigen::MatrixXd dense = A * A.transpose() + 0.1 * Eigen::MatrixXd::Identity(nq, nq);
  for (int which = 0; which < 2; ++which) {
    const Eigen::MatrixXd W = which == 0 ? Eigen::MatrixXd(w.asDiagonal()) : dense;
    if (which == 0) {
      REQUIRE(ts.step.set_metric(w));
    } else {
      REQUIRE(ts.step.set_metric(dense));
    }
    const Eigen::VectorXd dq = ts.step.solve(ts.q);
    REQUIRE(ts.step.report().status == StepStatus::Solved);
    const Eigen::MatrixXd J = ts.step.writhe_jacobian(ts.task);
    const Eigen::VectorXd e = Eigen::VectorXd::Constant(J.rows(), -0.01);  // T - (T + 0.01)
    const Eigen::MatrixXd H = W + J.transpose() * J;
    const Eigen::VectorXd expected = H.llt().solve(-(J.transpose() * e));
    CAPTURE(dq.transpose(), expected.transpose());
    CHECK((dq - expected).norm() <= 1e-8 * expected.norm());
  }
}

TEST_CASE("step metric: the dense path agrees with the diagonal path on a diagonal W (bounds, "
          "guard, soft inequality rows)") {
  std::mt19937_64 rng(404);
  const Eigen::Index nq = 16;
  std::uniform_real_distribution<double> u(0.5, 5.0);
  const Eigen::VectorXd w = Eigen::VectorXd::NullaryExpr(nq, [&]() { return u(rng); });
  Eigen::VectorXd dq[2];
  for (int which = 0; which < 2; ++which) {
    std::mt19937_64 scene_rng(405);
    TrackingScene ts(scene_rng, true);
    REQUIRE(ts.scene.nq() == nq);
    const int ineq = ts.step.add_inequality_rows(2, KinematicMode::Soft, 10.0);
    ts.step.set_inequality_rows(ineq, random_matrix<double>(scene_rng, 2, nq),
                                Eigen::Vector2d(0.01, -1.0), Eigen::Vector2d(1.0, -0.005));
    if (which == 0) {
      REQUIRE(ts.step.set_metric(w));
    } else {
      REQUIRE(ts.step.set_metric(Eigen::MatrixXd(w.asDiagonal())));
    }
    dq[which] = ts.step.solve(ts.q);
    REQUIRE(ts.step.report().status == StepStatus::Solved);
    CHECK(ts.step.problem().hessian_form ==
          (which == 0 ? topocoords::QpHessianForm::DiagonalPlusGram : topocoords::QpHessianForm::Dense));
  }
  CAPTURE(dq[0].transpose(), dq[1].transpose());
  CHECK((dq[0] - dq[1]).norm() <= 1e-9 * dq[0].norm() + 1e-12);
}

TEMPLATE_TEST_CASE("step limits: per-coordinate boxes hold and are active where the clamp says",
                   "", float, double) {
  using S = TestType;
  const Eigen::Index nq = 6;
  TopologyStep<S> step(nq);
  const S weight = S(1e4);
  const int task = step.add_kinematic_rows(nq, KinematicMode::Soft, weight);
  VecX<S> r(nq);
  r << S(0.2), S(-0.2), S(0.03), S(-0.03), S(0.2), S(0.08);
  step.set_kinematic_rows(task, MatX<S>::Identity(nq, nq), r);
  VecX<S> w = VecX<S>::Ones(nq);
  w(5) = S(2e4);  // halves coordinate 5's step: w r / (W + w)
  REQUIRE(step.set_metric(w));
  step.settings().max_step = S(0.1);
  const S inf = std::numeric_limits<S>::infinity();
  VecX<S> lo(nq), hi(nq);
  lo << S(-0.05), S(-0.05), -inf, S(-0.01), S(0), S(-1);
  hi << S(0.05), S(0.05), inf, S(0.01), S(0), S(0.02);
  REQUIRE(step.set_step_limits(lo, hi));
  // a joint limit tighter than both on coordinate 0: q_0 = 0.97, hi = 1
  VecX<S> qlo = VecX<S>::Constant(nq, -inf), qhi = VecX<S>::Constant(nq, inf);
  qhi(0) = S(1);
  step.set_joint_limits(qlo, qhi);
  VecX<S> q = VecX<S>::Zero(nq);
  q(0) = S(0.97);
  const VecX<S> dq = step.solve(q);
  REQUIRE(step.report().status == StepStatus::Solved);
  VecX<S> expected(nq);
  for (Eigen::Index k = 0; k < nq; ++k) {
    const S lo_k = std::max({-step.settings().max_step, lo(k), qlo(k) - q(k)});
    const S hi_k = std::min({step.settings().max_step, hi(k), qhi(k) - q(k)});
    expected(k) = std::min(std::max(weight * r(k) / (w(k) + weight), lo_k), hi_k);
  }
  // 0: joint limit 0.03; 1: step limit -0.05; 2: trust region 0.03 inside (free); 3: step limit
  // -0.01; 4: frozen; 5: step limit 0.02 (free value 0.0267)
  CAPTURE(dq.transpose(), expected.transpose());
  CHECK((dq - expected).cwiseAbs().maxCoeff() <= tol<S>() * S(0.1));
  CHECK(dq(4) == S(0));
  CHECK(std::abs(dq(0) - S(0.03)) <= tol<S>());
  CHECK(dq(1) == Approx(S(-0.05)));
  CHECK(dq(3) == Approx(S(-0.01)));
  CHECK(dq(5) == Approx(S(0.02)));
  CHECK(step.report().active_bounds == 5);  // all but coordinate 2
  for (Eigen::Index k = 0; k < nq; ++k) {
    CHECK(step.problem().lb(k) <= S(0));
    CHECK(step.problem().ub(k) >= S(0));
  }
  // without the trust region the step limits alone hold
  step.settings().max_step = inf;
  r(2) = S(5);
  step.set_kinematic_rows(task, MatX<S>::Identity(nq, nq), r);
  const VecX<S> dq2 = step.solve(VecX<S>::Zero(nq));
  REQUIRE(step.report().status == StepStatus::Solved);
  CHECK(dq2(0) == Approx(S(0.05)));
  CHECK(dq2(2) == Approx(weight * S(5) / (S(1) + weight)));  // unbounded
  for (Eigen::Index k = 0; k < nq; ++k) {
    CHECK(dq2(k) >= lo(k) - tol<S>() * S(0.1));
    CHECK(dq2(k) <= hi(k) + tol<S>() * S(0.1));
  }
}

TEST_CASE("step metric and limits: the default is unchanged bit for bit") {
  // Two steps over the same frames: one never told about a metric or step limits, one told the
  // defaults (ones, -inf/+inf) — with bounds, the distance guard and certification on.
  Scene scene({5, 5, 5}, {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.05, 0, 0), Eigen::Vector3d(0.1, 0.05, 0)});
  const Eigen::Index nq = scene.nq();
  TopologyStep<double> plain(nq), told(nq);
  const double inf = std::numeric_limits<double>::infinity();
  REQUIRE(told.set_metric(Eigen::VectorXd::Ones(nq)));
  REQUIRE(told.set_step_limits(Eigen::VectorXd::Constant(nq, -inf), Eigen::VectorXd::Constant(nq, inf)));
  std::mt19937_64 rng(505);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  int tasks[2];
  TopologyStep<double>* steps[2] = {&plain, &told};
  for (int s = 0; s < 2; ++s) {
    for (std::size_t k = 0; k < 3; ++k) steps[s]->add_chain(scene.chains[k].size());
    tasks[s] = steps[s]->add_pair_tracking(0, 1);
    steps[s]->add_guard_pair(0, 2);
    steps[s]->set_joint_limits(Eigen::VectorXd::Constant(nq, -0.5), Eigen::VectorXd::Constant(nq, 0.5));
  }
  Eigen::VectorXd q = Eigen::VectorXd::NullaryExpr(nq, [&]() { return u(rng); });
  for (int frame = 0; frame < 4; ++frame) {
    scene.fk(q);
    const Eigen::MatrixXd T = topocoords::writhe_matrix(scene.points(0), scene.points(1));
    Eigen::VectorXd dq[2];
    for (int s = 0; s < 2; ++s) {
      for (std::size_t k = 0; k < 3; ++k) steps[s]->set_chain(static_cast<int>(k), scene.points(k), scene.jacobian(k));
      steps[s]->set_target(tasks[s], (T.array() + 0.05).matrix());
      dq[s] = steps[s]->solve(q);
    }
    REQUIRE(plain.report().status == told.report().status);
    CHECK(plain.report().qp_iterations == told.report().qp_iterations);
    CHECK(dq[0] == dq[1]);  // bit for bit
    CHECK(plain.problem().d == told.problem().d);
    CHECK(plain.problem().lb == told.problem().lb);
    CHECK(plain.problem().ub == told.problem().ub);
    q += dq[0];
  }
}

TEST_CASE("step metric: no allocation after warm-up with a dense metric and step limits") {
  std::mt19937_64 rng(606);
  TrackingScene ts(rng, true);
  const Eigen::Index nq = ts.scene.nq();
  const Eigen::MatrixXd A = random_matrix<double>(rng, nq, nq);
  REQUIRE(ts.step.set_metric(Eigen::MatrixXd(A * A.transpose() + Eigen::MatrixXd::Identity(nq, nq))));
  REQUIRE(ts.step.set_step_limits(Eigen::VectorXd::Constant(nq, -0.02), Eigen::VectorXd::Constant(nq, 0.03)));
  ts.step.solve(ts.q);
  ts.step.solve(ts.q);
  const long before = g_new_calls;
  ts.step.solve(ts.q);
  CHECK(g_new_calls - before == 0);
  REQUIRE(ts.step.report().status == StepStatus::Solved);
  CHECK(ts.step.dq().maxCoeff() <= 0.03 * (1 + 1e-9));
  CHECK(ts.step.dq().minCoeff() >= -0.02 * (1 + 1e-9));
}

TEST_CASE("step metric and limits: bad input is a precondition failure that changes nothing") {
  std::mt19937_64 rng(707);
  const Eigen::Index nq = 5;
  LeastSquares<double> ls(nq, 3, 1.0, rng);
  Eigen::VectorXd w = Eigen::VectorXd::Constant(nq, 2.0);
  REQUIRE(ls.step.set_metric(w));
  const Eigen::VectorXd lo = Eigen::VectorXd::Constant(nq, -0.01), hi = Eigen::VectorXd::Constant(nq, 0.01);
  REQUIRE(ls.step.set_step_limits(lo, hi));
  const Eigen::VectorXd reference = ls.step.solve(Eigen::VectorXd::Zero(nq));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();

  Eigen::VectorXd bad_nan = w, bad_zero = w, bad_negative = w, bad_inf = w;
  bad_nan(1) = nan;
  bad_zero(2) = 0.0;
  bad_negative(3) = -1.0;
  bad_inf(0) = inf;
  Eigen::MatrixXd spd = Eigen::MatrixXd::Identity(nq, nq) * 3.0;
  spd(0, 1) = spd(1, 0) = 1.0;
  Eigen::MatrixXd asymmetric = spd, indefinite = spd, semidefinite = Eigen::MatrixXd::Zero(nq, nq);
  asymmetric(0, 1) = 1.1;
  indefinite(4, 4) = -0.5;
  semidefinite(0, 0) = 1.0;
  const std::vector<Eigen::MatrixXd> bad_metrics = {
      Eigen::VectorXd::Ones(nq + 1), Eigen::MatrixXd::Identity(nq, nq + 1), Eigen::RowVectorXd::Ones(nq),
      bad_nan, bad_zero, bad_negative, bad_inf, asymmetric, indefinite, semidefinite};
  Eigen::VectorXd lo_positive = lo, hi_negative = hi, lo_nan = lo;
  lo_positive(0) = 0.001;
  hi_negative(1) = -0.001;
  lo_nan(2) = nan;
  const std::vector<std::pair<Eigen::VectorXd, Eigen::VectorXd>> bad_limits = {
      {Eigen::VectorXd::Zero(nq - 1), hi}, {lo, Eigen::VectorXd::Zero(nq + 1)}, {lo_positive, hi},
      {lo, hi_negative}, {lo_nan, hi}};

  // the tests' handler throws
  for (const Eigen::MatrixXd& W : bad_metrics) CHECK_THROWS_AS(ls.step.set_metric(W), topocoords::EnsureFailure);
  for (const auto& lh : bad_limits) {
    CHECK_THROWS_AS(ls.step.set_step_limits(lh.first, lh.second), topocoords::EnsureFailure);
  }
  // a handler that returns: false, and the step is as it was
  const auto previous = topocoords::set_ensure_handler(&returning_handler);
  for (const Eigen::MatrixXd& W : bad_metrics) {
    returning_ensure_failures = false;
    CHECK_FALSE(ls.step.set_metric(W));
    CHECK(returning_ensure_failures);
  }
  for (const auto& lh : bad_limits) {
    returning_ensure_failures = false;
    CHECK_FALSE(ls.step.set_step_limits(lh.first, lh.second));
    CHECK(returning_ensure_failures);
  }
  topocoords::set_ensure_handler(previous);
  const Eigen::VectorXd again = ls.step.solve(Eigen::VectorXd::Zero(nq));
  REQUIRE(ls.step.report().status == StepStatus::Solved);
  CHECK((again - reference).cwiseAbs().maxCoeff() <= 1e-14);  // warm-started: to rounding
  CHECK(ls.step.problem().d.head(nq) == w);
  CHECK(ls.step.problem().ub.head(nq) == hi);
  // the semidefinite and asymmetric metrics were refused, a symmetric positive definite one is taken
  CHECK(ls.step.set_metric(spd));
  // a step over no coordinates takes the empty metric and limits
  TopologyStep<double> empty(0);
  CHECK(empty.set_metric(Eigen::VectorXd()));
  CHECK(empty.set_metric(Eigen::MatrixXd()));
  CHECK(empty.set_step_limits(Eigen::VectorXd(), Eigen::VectorXd()));
}
