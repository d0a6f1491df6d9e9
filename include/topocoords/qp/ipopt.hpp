// topocoords/qp/ipopt.hpp — IpoptQpSolver: the QPs of topocoords/qp.hpp solved by Ipopt (COIN-OR's
// primal-dual interior-point method; built and tested with Debian 12's 3.11.9 and MUMPS).
//
// A model of the solver concept of qp.hpp (solve and solve_into). The problem goes to Ipopt as a
// TNLP: the lower triangle of H (or, for H = diag(d) + J'J with few rows, the rows w = J x as
// extra variables), the rows of A and the live rows of C, the bounds natively. Ipopt's
// multipliers already have qp.hpp's signs (z_bounds = z_U - z_L). Since an interior point never
// lands exactly on its active constraints, the answer is then polished: the active set read from
// Ipopt's slacks and multipliers, its equality-constrained KKT system solved once, corrected
// until signs and feasibility hold. Link topocoords::ipopt (CMake, TOPOCOORDS_WITH_IPOPT).
// Mappings, costs, measured accuracy and speed: docs/qp.md, "Third-party solvers: Ipopt".
#pragma once

#include "topocoords/qp/detail/ipopt_program.hpp"
#include "topocoords/qp/detail/polish.hpp"
#include "topocoords/qp/detail/validation.hpp"
#include "topocoords/qp.hpp"

#include <Eigen/QR>

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstddef>
#include <limits>
#include <mutex>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace topocoords {

/// How IpoptQpSolver passes H = diag(d) + J'J (J k x n) to Ipopt.
///   Auto    Lifted when 4 k <= n (the KKT matrix Ipopt factorises then has n + k diagonal
///           Hessian entries instead of n (n + 1) / 2: faster when the rows of C are sparse,
///           even when they are dense; docs/qp.md), else Dense.
///   Dense   the lower triangle of diag(d) + J'J (n^2 k / 2 flops to form).
///   Lifted  k extra variables w = J x (k extra equality rows J x - w = 0) and the Hessian
///           diag(d, I): 1/2 x'Hx = 1/2 x'diag(d)x + 1/2 w'w.
enum class IpoptGramForm { Auto, Dense, Lifted };

/// What QpSettings does not cover.
struct IpoptQpOptions {
  /// Solve the KKT system of the active set read from Ipopt's answer (x to rounding error,
  /// exact complementarity, an independent working set). false: Ipopt's iterate as it is.
  bool polish = true;
  IpoptGramForm gram = IpoptGramForm::Auto;
  /// Ipopt options set after the adapter's own, so they override them ({"linear_solver",
  /// "ma27"}, {"mu_strategy", "monotone"}, ...). An option Ipopt refuses: InvalidInput.
  std::vector<std::pair<std::string, std::string>> string_options;
  std::vector<std::pair<std::string, double>> numeric_options;
  std::vector<std::pair<std::string, int>> integer_options;
};

/// What the last solve did besides its QpResult.
struct IpoptQpInfo {
  /// Ipopt::ApplicationReturnStatus of the last OptimizeTNLP (0 Solve_Succeeded, 1
  /// Solved_To_Acceptable_Level, 2 Infeasible_Problem_Detected, -1 Maximum_Iterations_Exceeded,
  /// ...); kNotCalled when the adapter answered without Ipopt (bad input, a trivially
  /// infeasible row, n = 0).
  int ipopt_status = kNotCalled;
  int ipopt_iterations = 0;
  bool lifted = false;        ///< H = diag(d) + J'J went to Ipopt as w = J x
  bool polished = false;      ///< the answer is the polished KKT solution
  int polish_changes = 0;     ///< active-set corrections the polish made (additions + removals)
  static constexpr int kNotCalled = INT_MIN;
};

/// Ipopt as a QP solver of topocoords/qp.hpp. Scalar: double, or float (the problem is widened
/// to double exactly, the answer rounded to float; one copy of the problem per solve). long
/// double is refused: Ipopt computes in double, and a long double caller asked for more.
template <class Scalar_>
class IpoptQpSolver {
  static_assert(std::is_same<Scalar_, double>::value || std::is_same<Scalar_, float>::value,
                "IpoptQpSolver: Ipopt computes in double; use double or float (widened exactly)");

 public:
  using Scalar = Scalar_;
  using Problem = QpProblem<Scalar>;
  using Settings = QpSettings<Scalar>;
  using Result = QpResult<Scalar>;

  IpoptQpSolver() = default;
  explicit IpoptQpSolver(IpoptQpOptions options) : options_(std::move(options)) {}
  // A copy gets its own Ipopt application (created at its first solve); the options are copied.
  IpoptQpSolver(const IpoptQpSolver& other) : options_(other.options_) {}
  IpoptQpSolver& operator=(const IpoptQpSolver& other) {
    if (this != &other) {
      options_ = other.options_;
      app_ = nullptr;
    }
    return *this;
  }
  IpoptQpSolver(IpoptQpSolver&&) noexcept = default;
  IpoptQpSolver& operator=(IpoptQpSolver&&) noexcept = default;
  ~IpoptQpSolver() = default;

  IpoptQpOptions& options() noexcept { return options_; }
  const IpoptQpOptions& options() const noexcept { return options_; }
  /// What the last solve did (Ipopt's status and iterations, lifting, polishing).
  const IpoptQpInfo& info() const noexcept { return info_; }

  /// Solves `problem` from scratch.
  Result solve(const Problem& problem, const Settings& settings = Settings()) noexcept {
    Result result;
    solve_into(problem, settings, result, QpStart::Cold);
    return result;
  }

  /// Solves into `result`, reusing its vectors. An interior-point method has no use for an
  /// active set, so start == QpStart::Warm (or WarmSameMatrices) is solved like Cold. Allocates
  /// (Ipopt builds its data structures on every solve).
  QpStatus solve_into(const Problem& problem, const Settings& settings, Result& result,
                      QpStart /*start*/ = QpStart::Cold) noexcept {
    try {
      info_ = IpoptQpInfo();
      const QpStatus valid = detail::qp_validate_input(problem, settings);
      if (valid != QpStatus::Solved) {
        fail(problem, result, valid);
        return valid;
      }
      if constexpr (std::is_same<Scalar, double>::value) {
        return run(problem, settings, result);
      } else {
        widened_ = widen(problem);
        QpSettings<double> s;
        s.max_iterations = settings.max_iterations;
        s.feasibility_tolerance = static_cast<double>(settings.feasibility_tolerance);
        s.dependency_tolerance = static_cast<double>(settings.dependency_tolerance);
        s.symmetry_tolerance = static_cast<double>(settings.symmetry_tolerance);
        s.verify_solution = settings.verify_solution;
        s.verification_tolerance = static_cast<double>(settings.verification_tolerance);
        run(widened_, s, wide_result_);
        narrow(wide_result_, result);
        return result.status;
      }
    } catch (...) {
      app_ = nullptr;  // whatever state an exception left Ipopt in: a fresh one next time
      try {
        fail(problem, result, QpStatus::NumericalFailure);
      } catch (...) {
        result.status = QpStatus::NumericalFailure;
      }
      return result.status;
    }
  }

 private:
  using Matrix = Eigen::MatrixXd;
  using Vector = Eigen::VectorXd;
  using Index = Eigen::Index;
  using Class = detail::QpRowClass;

  IpoptQpOptions options_;
  IpoptQpInfo info_;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app_;
  QpProblem<double> widened_;
  QpResult<double> wide_result_, raw_;

  // per solve
  std::vector<Class> a_class_, c_class_, b_class_;
  std::vector<Index> a_kept_, c_kept_;  // rows of A / C passed to Ipopt, in Ipopt's order
  detail::QpPolish polish_;             // dense H, its factor, the polish and the final check
  Matrix Q_;
  Vector w_, c_;

  static double inf() { return std::numeric_limits<double>::infinity(); }

  template <class S>
  static void fail(const QpProblem<S>& p, QpResult<S>& r, QpStatus status) {
    const S qnan = std::numeric_limits<S>::quiet_NaN();
    r.status = status;
    r.x.setConstant(p.g.size(), qnan);
    r.y.setConstant(p.A.rows(), qnan);
    r.z.setConstant(p.C.rows(), qnan);
    r.z_bounds.setConstant(p.has_bounds() ? p.g.size() : 0, qnan);
    r.active_set.clear();
    r.objective = qnan;
  }

  static QpProblem<double> widen(const Problem& p) {
    QpProblem<double> q;
    q.H = p.H.template cast<double>();
    q.g = p.g.template cast<double>();
    q.A = p.A.template cast<double>();
    q.b = p.b.template cast<double>();
    q.C = p.C.template cast<double>();
    q.l = p.l.template cast<double>();
    q.u = p.u.template cast<double>();
    q.lb = p.lb.template cast<double>();
    q.ub = p.ub.template cast<double>();
    q.hessian_form = p.hessian_form;
    q.d = p.d.template cast<double>();
    q.J = p.J.template cast<double>();
    return q;
  }

  static void narrow(const QpResult<double>& w, Result& r) {
    r.status = w.status;
    r.iterations = w.iterations;
    r.x = w.x.template cast<Scalar>();
    r.y = w.y.template cast<Scalar>();
    r.z = w.z.template cast<Scalar>();
    r.z_bounds = w.z_bounds.template cast<Scalar>();
    r.active_set = w.active_set;
    r.objective = static_cast<Scalar>(w.objective);
  }

  // ----- the solve, in double -----
  QpStatus run(const QpProblem<double>& p, const QpSettings<double>& s, QpResult<double>& r) {
    const Index n = p.g.size();
    r.iterations = 0;
    QpStatus status = detail::qp_classify_constraints(p, s.feasibility_tolerance, a_class_,
                                                      c_class_, b_class_);
    if (status != QpStatus::Solved) {
      fail(p, r, status);
      return status;
    }
    const bool lift = p.hessian_form == QpHessianForm::DiagonalPlusGram &&
                      (options_.gram == IpoptGramForm::Lifted ||
                       (options_.gram == IpoptGramForm::Auto && 4 * p.J.rows() <= n));
    info_.lifted = lift && p.J.rows() > 0;
    if (p.hessian_form == QpHessianForm::Dense || options_.polish) {
      status = polish_.factorize(p);  // also the positive-definiteness test of a dense H
      if (status != QpStatus::Solved) {
        fail(p, r, status);
        return status;
      }
    } else {
      polish_.forget_factor();  // d > 0: diag(d) + J'J is positive definite
    }
    status = select_equalities(p, s);
    if (status != QpStatus::Solved) {
      fail(p, r, status);
      return status;
    }
    if (n == 0) {
      r.status = QpStatus::Solved;
      r.x.resize(0);
      r.y.setZero(p.A.rows());
      r.z.setZero(p.C.rows());
      r.z_bounds.resize(0);
      r.active_set.clear();
      r.objective = 0;
      return QpStatus::Solved;
    }

    Ipopt::SmartPtr<detail::IpoptQpProgram> program = new detail::IpoptQpProgram();
    build_program(p, info_.lifted, *program);
    status = configure(s);
    if (status != QpStatus::Solved) {
      fail(p, r, status);
      return status;
    }
    Ipopt::ApplicationReturnStatus ret;
    {
      const std::lock_guard<std::mutex> lock(detail::ipopt_mutex());
      ret = app_->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(GetRawPtr(program)));
      const Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = app_->Statistics();
      info_.ipopt_iterations = Ipopt::IsValid(stats) ? stats->IterationCount() : 0;
    }
    info_.ipopt_status = static_cast<int>(ret);
    r.iterations = info_.ipopt_iterations;

    switch (ret) {
      case Ipopt::Solve_Succeeded:
      case Ipopt::Solved_To_Acceptable_Level:
      case Ipopt::Search_Direction_Becomes_Too_Small:
        status = QpStatus::Solved;  // if the polish or the check agrees, below
        break;
      case Ipopt::Infeasible_Problem_Detected:
        status = QpStatus::Infeasible;
        break;
      case Ipopt::Maximum_Iterations_Exceeded:
      case Ipopt::Maximum_CpuTime_Exceeded:
        status = QpStatus::MaxIterations;
        break;
      case Ipopt::Invalid_Option:
      case Ipopt::Invalid_Problem_Definition:
        status = QpStatus::InvalidInput;
        break;
      default:  // Restoration_Failed, Diverging_Iterates, Error_In_Step_Computation, ...
        status = QpStatus::NumericalFailure;
        break;
    }
    if (!program->finalized || status == QpStatus::NumericalFailure ||
        status == QpStatus::InvalidInput) {
      fail(p, r, status == QpStatus::Solved ? QpStatus::NumericalFailure : status);
      r.iterations = info_.ipopt_iterations;
      return r.status;
    }
    if (status != QpStatus::Solved) {  // Infeasible, MaxIterations: Ipopt's last iterate
      raw_result(p, *program, r);
      r.status = status;
      return status;
    }
    raw_result(p, *program, raw_);
    polish_.set_constraints(p, b_class_, a_kept_, c_kept_, c_class_);
    if (options_.polish && polish_.polish(p, s, raw_, r)) {
      info_.polished = true;
    } else {
      r = raw_;
      polish_.raw_active_set(p, r);
    }
    info_.polish_changes = polish_.changes();
    r.status = QpStatus::Solved;
    r.iterations = info_.ipopt_iterations;
    r.objective = 0.5 * r.x.dot(hessian_times(p, r.x)) + p.g.dot(r.x);
    if (s.verify_solution && !polish_.verify(p, s, r, a_class_, c_class_)) {
      fail(p, r, QpStatus::NumericalFailure);
      r.iterations = info_.ipopt_iterations;
      return r.status;
    }
    return QpStatus::Solved;
  }

  // The equality constraints passed to Ipopt: fixed bounds (always), then rows of A, then rows
  // of C with l == u, each kept when independent of those before it (|part outside their span|
  // > dependency_tolerance |row|). A dependent row is left out (multiplier 0) when consistent
  // (off by <= feasibility_tolerance max(|c|, |beta|) at a point of the kept rows) and proves
  // the problem Infeasible when not. Ipopt needs this: it refuses more equalities than variables
  // and is slow on dependent ones.
  QpStatus select_equalities(const QpProblem<double>& p, const QpSettings<double>& s) {
    const Index n = p.g.size();
    a_kept_.clear();
    c_kept_.clear();
    Index q = 0;
    Q_.resize(n, n);
    std::vector<std::pair<QpConstraintKind, Index>> dependent;
    auto try_add = [&](const Eigen::Ref<const Vector>& row) {
      if (q >= n) return false;
      w_ = row / row.norm();
      for (int pass = 0; pass < 2 && q > 0; ++pass) {
        c_.noalias() = Q_.leftCols(q).transpose() * w_;
        w_.noalias() -= Q_.leftCols(q) * c_;
      }
      const double rest = w_.norm();
      if (!(rest > s.dependency_tolerance)) return false;
      Q_.col(q++) = w_ / rest;
      return true;
    };
    for (Index i = 0; i < static_cast<Index>(b_class_.size()); ++i) {
      if (b_class_[static_cast<std::size_t>(i)] != Class::Equality) continue;
      Q_.col(q).setZero();
      Q_(i, q) = 1;
      ++q;
    }
    for (Index i = 0; i < p.A.rows(); ++i) {
      if (a_class_[static_cast<std::size_t>(i)] != Class::Equality) continue;
      if (try_add(p.A.row(i).transpose())) a_kept_.push_back(i);
      else dependent.emplace_back(QpConstraintKind::Equality, i);
    }
    for (Index i = 0; i < p.C.rows(); ++i) {
      const Class c = c_class_[static_cast<std::size_t>(i)];
      if (c == Class::Ignored) continue;
      if (c == Class::Inequality || try_add(p.C.row(i).transpose())) c_kept_.push_back(i);
      else dependent.emplace_back(QpConstraintKind::Inequality, i);
    }
    if (dependent.empty()) return QpStatus::Solved;
    // A point of the kept equalities (least norm) and the residual of each dependent row there
    // (the same at any such point, the row being in their span).
    const Index kept = q;
    Matrix E(kept, n);
    Vector rhs(kept);
    Index k = 0;
    for (Index i = 0; i < static_cast<Index>(b_class_.size()); ++i) {
      if (b_class_[static_cast<std::size_t>(i)] != Class::Equality) continue;
      E.row(k).setZero();
      E(k, i) = 1;
      rhs(k++) = p.lb(i);
    }
    for (Index i : a_kept_) {
      E.row(k) = p.A.row(i);
      rhs(k++) = p.b(i);
    }
    for (Index i : c_kept_) {
      if (c_class_[static_cast<std::size_t>(i)] != Class::Equality) continue;
      E.row(k) = p.C.row(i);
      rhs(k++) = p.l(i);
    }
    const Vector xp = kept > 0 ? Vector(Eigen::CompleteOrthogonalDecomposition<Matrix>(E).solve(rhs))
                               : Vector(Vector::Zero(n));
    for (const auto& dep : dependent) {
      const bool in_a = dep.first == QpConstraintKind::Equality;
      const double beta = in_a ? p.b(dep.second) : p.l(dep.second);
      const double value = in_a ? p.A.row(dep.second).dot(xp) : p.C.row(dep.second).dot(xp);
      const double norm = in_a ? p.A.row(dep.second).norm() : p.C.row(dep.second).norm();
      if (std::abs(value - beta) > s.feasibility_tolerance * std::max(norm, std::abs(beta)))
        return QpStatus::Infeasible;
    }
    return QpStatus::Solved;
  }

  // Sparsity patterns (exact zeros left out), values, bounds (+-inf as +-max(), which
  // nlp_lower/upper_bound_inf are set to), start x = 0 (w = 0).
  void build_program(const QpProblem<double>& p, bool lift, detail::IpoptQpProgram& t) const {
    using Idx = Ipopt::Index;
    const Index n = p.g.size();
    const Index k = lift ? p.J.rows() : 0;
    const double big = std::numeric_limits<double>::max();
    auto clip = [big](double v) { return v == inf() ? big : v == -inf() ? -big : v; };
    t.problem = &p;
    t.n_x = static_cast<Idx>(n);
    t.n_w = static_cast<Idx>(k);
    t.n_rows = static_cast<Idx>(static_cast<Index>(a_kept_.size() + c_kept_.size()) + k);
    t.x_lo.assign(static_cast<std::size_t>(n + k), -big);
    t.x_hi.assign(static_cast<std::size_t>(n + k), big);
    for (Index i = 0; i < n; ++i) {
      if (p.lb.size() != 0) t.x_lo[static_cast<std::size_t>(i)] = clip(p.lb(i));
      if (p.ub.size() != 0) t.x_hi[static_cast<std::size_t>(i)] = clip(p.ub(i));
    }
    t.start.assign(static_cast<std::size_t>(n + k), 0.0);
    t.g_lo.clear();
    t.g_hi.clear();
    t.jac_row.clear();
    t.jac_col.clear();
    t.jac_val.clear();
    Idx row = 0;
    auto add_row = [&](const auto& c, double lo, double hi) {
      for (Index j = 0; j < n; ++j) {
        const double v = c(j);
        if (v == 0) continue;
        t.jac_row.push_back(row);
        t.jac_col.push_back(static_cast<Idx>(j));
        t.jac_val.push_back(v);
      }
      t.g_lo.push_back(clip(lo));
      t.g_hi.push_back(clip(hi));
      ++row;
    };
    for (Index i : a_kept_) add_row(p.A.row(i), p.b(i), p.b(i));
    for (Index i : c_kept_) add_row(p.C.row(i), p.l(i), p.u(i));
    for (Index i = 0; i < k; ++i) {
      add_row(p.J.row(i), 0.0, 0.0);
      t.jac_row.push_back(row - 1);
      t.jac_col.push_back(static_cast<Idx>(n + i));
      t.jac_val.push_back(-1.0);
    }
    t.hess_row.clear();
    t.hess_col.clear();
    t.hess_val.clear();
    auto add_hess = [&](Index i, Index j, double v) {
      if (v == 0) return;
      t.hess_row.push_back(static_cast<Idx>(i));
      t.hess_col.push_back(static_cast<Idx>(j));
      t.hess_val.push_back(v);
    };
    if (lift || (p.hessian_form == QpHessianForm::DiagonalPlusGram && p.J.rows() == 0)) {
      for (Index i = 0; i < n; ++i) add_hess(i, i, p.d(i));
      for (Index i = 0; i < k; ++i) add_hess(n + i, n + i, 1.0);
    } else {
      // the dense H of the factorisation; without it (Gram form, no polish) formed here
      Matrix formed;
      const Matrix* src = &polish_.hessian();
      if (!polish_.has_factor()) {
        formed = dense_hessian(p);
        src = &formed;
      }
      for (Index j = 0; j < n; ++j)
        for (Index i = j; i < n; ++i) add_hess(i, j, (*src)(i, j));
    }
  }

  // Creates the application once (no console journal: nothing is printed; no options file is
  // read), then sets the options of this solve.
  QpStatus configure(const QpSettings<double>& s) {
    if (Ipopt::IsNull(app_)) {
      app_ = new Ipopt::IpoptApplication(false, false);
      if (app_->Initialize("") != Ipopt::Solve_Succeeded) {
        app_ = nullptr;
        return QpStatus::NumericalFailure;
      }
    }
    Ipopt::SmartPtr<Ipopt::OptionsList> o = app_->Options();
    const double big = std::numeric_limits<double>::max();
    bool ok = true;
    ok &= o->SetIntegerValue("print_level", 0);
    ok &= o->SetStringValue("sb", "yes");
    ok &= o->SetStringValue("hessian_constant", "yes");
    ok &= o->SetStringValue("jac_c_constant", "yes");
    ok &= o->SetStringValue("jac_d_constant", "yes");
    ok &= o->SetNumericValue("nlp_lower_bound_inf", -big);
    ok &= o->SetNumericValue("nlp_upper_bound_inf", big);
    // Ipopt's tol bounds its scaled (relative) KKT error; its absolute constr_viol_tol,
    // dual_inf_tol and compl_inf_tol keep their defaults (the polish, not Ipopt, gives the
    // accuracy of the answer; docs/qp.md).
    const double tol = std::max(s.feasibility_tolerance, 1e-14);
    ok &= o->SetNumericValue("tol", tol);
    ok &= o->SetNumericValue("acceptable_tol", std::max(s.verification_tolerance, tol));
    const int cap = s.max_iterations >= 0 ? s.max_iterations : 3000;
    ok &= o->SetIntegerValue("max_iter", cap);
    if (!ok) return QpStatus::NumericalFailure;
    for (const auto& kv : options_.string_options) ok &= o->SetStringValue(kv.first, kv.second);
    for (const auto& kv : options_.numeric_options) ok &= o->SetNumericValue(kv.first, kv.second);
    for (const auto& kv : options_.integer_options) ok &= o->SetIntegerValue(kv.first, kv.second);
    return ok ? QpStatus::Solved : QpStatus::InvalidInput;
  }

  // x and the multipliers as Ipopt gave them, in qp.hpp's convention (z_bounds = z_U - z_L);
  // rows not passed on: 0; a fixed variable (lb == ub, which Ipopt removes) gets the multiplier
  // that closes the stationarity of its coordinate.
  void raw_result(const QpProblem<double>& p, const detail::IpoptQpProgram& t,
                  QpResult<double>& r) const {
    const Index n = p.g.size();
    r.x = Eigen::Map<const Vector>(t.x.data(), n);
    r.y.setZero(p.A.rows());
    r.z.setZero(p.C.rows());
    r.z_bounds.setZero(p.has_bounds() ? n : 0);
    r.active_set.clear();
    std::size_t row = 0;
    for (Index i : a_kept_) r.y(i) = t.lambda[row++];
    for (Index i : c_kept_) r.z(i) = t.lambda[row++];
    if (!p.has_bounds()) return;
    bool fixed = false;
    for (Index i = 0; i < n; ++i) {
      r.z_bounds(i) = t.z_hi[static_cast<std::size_t>(i)] - t.z_lo[static_cast<std::size_t>(i)];
      fixed |= b_class_[static_cast<std::size_t>(i)] == Class::Equality;
    }
    if (!fixed) return;
    Vector grad = hessian_times(p, r.x) + p.g;
    if (p.A.rows() > 0) grad.noalias() += p.A.transpose() * r.y;
    if (p.C.rows() > 0) {
      for (Index i : c_kept_) grad.noalias() += p.C.row(i).transpose() * r.z(i);
    }
    for (Index i = 0; i < n; ++i)
      if (b_class_[static_cast<std::size_t>(i)] == Class::Equality) r.z_bounds(i) = -grad(i);
  }
};

}  // namespace topocoords
