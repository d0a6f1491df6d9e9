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

#include "topocoords/detail/qp_validation.hpp"
#include "topocoords/qp.hpp"

#include <Eigen/Cholesky>
#include <Eigen/QR>

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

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

namespace detail {

// One Ipopt solve at a time in the process: Ipopt 3.11 calls MUMPS, which is not thread-safe,
// without a lock (later Ipopt releases serialise MUMPS with a mutex of their own).
inline std::mutex& ipopt_mutex() {
  static std::mutex m;
  return m;
}

// The QP as Ipopt's TNLP. Everything is precomputed by IpoptQpSolver (sparsity patterns and
// values, bounds, start); the callbacks copy. Variables: x (n), then w = J x (k, lifted only).
// Constraints: the kept rows of A, the kept rows of C, then J x - w = 0 (lifted only).
class IpoptQpProgram : public Ipopt::TNLP {
 public:
  using Number = Ipopt::Number;
  using Idx = Ipopt::Index;

  const QpProblem<double>* problem = nullptr;
  Idx n_x = 0, n_w = 0, n_rows = 0;
  std::vector<Idx> jac_row, jac_col, hess_row, hess_col;
  std::vector<Number> jac_val, hess_val;
  std::vector<Number> x_lo, x_hi, g_lo, g_hi, start;
  // the answer
  std::vector<Number> x, z_lo, z_hi, lambda;
  Number objective = 0;
  bool finalized = false;

  bool get_nlp_info(Idx& n, Idx& m, Idx& nnz_jac_g, Idx& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = n_x + n_w;
    m = n_rows;
    nnz_jac_g = static_cast<Idx>(jac_val.size());
    nnz_h_lag = static_cast<Idx>(hess_val.size());
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Idx n, Number* x_l, Number* x_u, Idx m, Number* g_l,
                       Number* g_u) override {
    std::copy_n(x_lo.data(), n, x_l);
    std::copy_n(x_hi.data(), n, x_u);
    std::copy_n(g_lo.data(), m, g_l);
    std::copy_n(g_hi.data(), m, g_u);
    return true;
  }

  bool get_starting_point(Idx n, bool init_x, Number* x0, bool /*init_z*/, Number* /*z_L*/,
                          Number* /*z_U*/, Idx /*m*/, bool /*init_lambda*/,
                          Number* /*lambda*/) override {
    if (init_x) std::copy_n(start.data(), n, x0);
    return true;
  }

  bool eval_f(Idx /*n*/, const Number* xv, bool /*new_x*/, Number& obj_value) override {
    obj_value = objective_at(xv, nullptr);
    return true;
  }

  bool eval_grad_f(Idx /*n*/, const Number* xv, bool /*new_x*/, Number* grad_f) override {
    objective_at(xv, grad_f);
    return true;
  }

  bool eval_g(Idx /*n*/, const Number* xv, bool /*new_x*/, Idx m, Number* gv) override {
    std::fill_n(gv, m, Number(0));
    for (std::size_t e = 0; e < jac_val.size(); ++e)
      gv[jac_row[e]] += jac_val[e] * xv[jac_col[e]];
    return true;
  }

  bool eval_jac_g(Idx /*n*/, const Number* /*x*/, bool /*new_x*/, Idx /*m*/, Idx nele_jac,
                  Idx* iRow, Idx* jCol, Number* values) override {
    if (values == nullptr) {
      std::copy_n(jac_row.data(), nele_jac, iRow);
      std::copy_n(jac_col.data(), nele_jac, jCol);
    } else {
      std::copy_n(jac_val.data(), nele_jac, values);
    }
    return true;
  }

  bool eval_h(Idx /*n*/, const Number* /*x*/, bool /*new_x*/, Number obj_factor, Idx /*m*/,
              const Number* /*lambda*/, bool /*new_lambda*/, Idx nele_hess, Idx* iRow, Idx* jCol,
              Number* values) override {
    if (values == nullptr) {
      std::copy_n(hess_row.data(), nele_hess, iRow);
      std::copy_n(hess_col.data(), nele_hess, jCol);
    } else {
      for (Idx e = 0; e < nele_hess; ++e) values[e] = obj_factor * hess_val[static_cast<std::size_t>(e)];
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn /*status*/, Idx n, const Number* xv,
                         const Number* z_L, const Number* z_U, Idx m, const Number* /*g*/,
                         const Number* lambda_v, Number obj_value, const Ipopt::IpoptData* /*ip_data*/,
                         Ipopt::IpoptCalculatedQuantities* /*ip_cq*/) override {
    x.assign(xv, xv + n);
    z_lo.assign(z_L, z_L + n);
    z_hi.assign(z_U, z_U + n);
    lambda.assign(lambda_v, lambda_v + m);
    objective = obj_value;
    finalized = true;
  }

 private:
  // 1/2 x'Hx + g'x from the Hessian's lower-triangle entries; its gradient into grad if given.
  Number objective_at(const Number* xv, Number* grad) const {
    const Idx nv = n_x + n_w;
    Number quad = 0, lin = 0;
    if (grad != nullptr) std::fill_n(grad, nv, Number(0));
    for (std::size_t e = 0; e < hess_val.size(); ++e) {
      const Idx i = hess_row[e], j = hess_col[e];
      const Number h = hess_val[e];
      if (i == j) {
        quad += h * xv[i] * xv[i];
        if (grad != nullptr) grad[i] += h * xv[i];
      } else {
        quad += Number(2) * h * xv[i] * xv[j];
        if (grad != nullptr) {
          grad[i] += h * xv[j];
          grad[j] += h * xv[i];
        }
      }
    }
    const QpProblem<double>& p = *problem;
    for (Idx i = 0; i < n_x; ++i) {
      lin += p.g(i) * xv[i];
      if (grad != nullptr) grad[i] += p.g(i);
    }
    return Number(0.5) * quad + lin;
  }
};

}  // namespace detail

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
  /// active set, so start == QpStart::Warm is solved like Cold. Allocates (Ipopt builds its
  /// data structures on every solve).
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

  // One constraint of the polish: a row of A (kind Equality), of C (Inequality) or a bound.
  struct Con {
    QpConstraintKind kind;
    Index index;
    double lo, hi;
    bool equality;
  };

  IpoptQpOptions options_;
  IpoptQpInfo info_;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app_;
  QpProblem<double> widened_;
  QpResult<double> wide_result_;

  // per solve
  std::vector<Class> a_class_, c_class_, b_class_;
  std::vector<Index> a_kept_, c_kept_;  // rows of A / C passed to Ipopt, in Ipopt's order
  Matrix H_, L_;                        // dense H and its Cholesky factor (polish, PD test)
  bool have_factor_ = false;
  // polish
  std::vector<Con> cons_;
  std::vector<signed char> side_;  // per con: 0 inactive, -1 at lo, +1 at hi (equalities: +1)
  std::vector<double> strength_;   // Ipopt's relative multiplier, for the order of the set
  std::vector<std::size_t> order_, selected_;
  Matrix Q_, R_;
  Vector w_, c_, beta_, mult_, u_;

  static double inf() { return std::numeric_limits<double>::infinity(); }
  static double nan() { return std::numeric_limits<double>::quiet_NaN(); }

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
    have_factor_ = false;
    const bool lift = p.hessian_form == QpHessianForm::DiagonalPlusGram &&
                      (options_.gram == IpoptGramForm::Lifted ||
                       (options_.gram == IpoptGramForm::Auto && 4 * p.J.rows() <= n));
    info_.lifted = lift && p.J.rows() > 0;
    if (p.hessian_form == QpHessianForm::Dense || options_.polish) {
      status = factorize(p);
      if (status != QpStatus::Solved) {
        fail(p, r, status);
        return status;
      }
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
    raw_result(p, *program, r);
    if (status != QpStatus::Solved) {  // Infeasible, MaxIterations: Ipopt's last iterate
      r.status = status;
      return status;
    }
    if (options_.polish && polish(p, s, *program, r)) {
      info_.polished = true;
    } else {
      raw_result(p, *program, r);
      raw_active_set(p, r);
    }
    r.status = QpStatus::Solved;
    r.objective = 0.5 * r.x.dot(hessian_times(p, r.x)) + p.g.dot(r.x);
    if (s.verify_solution && !verify(p, s, r)) {
      fail(p, r, QpStatus::NumericalFailure);
      r.iterations = info_.ipopt_iterations;
      return r.status;
    }
    return QpStatus::Solved;
  }

  // Dense H (lower triangle symmetrised, as Ipopt reads it) and its Cholesky factor; refuses H
  // that is not numerically positive definite (smallest pivot^2 <= n eps max H_ii), as the
  // built-in solver does.
  QpStatus factorize(const QpProblem<double>& p) {
    const Index n = p.g.size();
    if (p.hessian_form == QpHessianForm::Dense) {
      H_ = p.H.selfadjointView<Eigen::Lower>();
    } else {
      H_ = dense_hessian(p);
    }
    if (n == 0) {
      have_factor_ = true;
      return QpStatus::Solved;
    }
    L_ = H_;
    Eigen::LLT<Eigen::Ref<Matrix>, Eigen::Lower> llt(L_);
    if (llt.info() != Eigen::Success) return QpStatus::NumericalFailure;
    const double pivot = L_.diagonal().minCoeff();
    const double floor = static_cast<double>(n) * std::numeric_limits<double>::epsilon() *
                         H_.diagonal().maxCoeff();
    if (!(pivot * pivot > floor)) return QpStatus::NumericalFailure;
    have_factor_ = true;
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
      const Matrix& H = have_factor_ ? H_ : p.H;  // Gram form without polish: formed below
      Matrix formed;
      const Matrix* src = &H;
      if (!have_factor_ && p.hessian_form == QpHessianForm::DiagonalPlusGram) {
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

  // Scales of the activity test: gradient scale G and solution scale X.
  static std::pair<double, double> scales(const QpProblem<double>& p, const Vector& x) {
    const double G = std::max({1.0, p.g.template lpNorm<Eigen::Infinity>(),
                               hessian_times(p, x).template lpNorm<Eigen::Infinity>()});
    const double X = std::max(1.0, x.template lpNorm<Eigen::Infinity>());
    return {G, X};
  }

  // Which side of lo <= value <= hi Ipopt's multiplier says is active: the one whose relative
  // multiplier |z| |c| / G exceeds its relative slack / (|c| X) (at an interior-point solution
  // the product of the two is about mu, so one is large and the other small).
  static int active_side(double value, double lo, double hi, double mult, double norm, double G,
                         double X, double& strength) {
    strength = std::abs(mult) * norm / G;
    if (mult < 0 && lo > -inf() && strength > std::abs(value - lo) / (norm * X)) return -1;
    if (mult > 0 && hi < inf() && strength > std::abs(hi - value) / (norm * X)) return 1;
    return 0;
  }

  // The constraints of the polish and their initial sides from Ipopt's answer.
  void collect(const QpProblem<double>& p, const QpResult<double>& raw) {
    const auto sc = scales(p, raw.x);
    cons_.clear();
    side_.clear();
    strength_.clear();
    auto add = [&](QpConstraintKind kind, Index index, double lo, double hi, bool equality,
                   double value, double mult, double norm) {
      cons_.push_back({kind, index, lo, hi, equality});
      double strength = 0;
      const int sd = equality ? 1 : active_side(value, lo, hi, mult, norm, sc.first, sc.second, strength);
      side_.push_back(static_cast<signed char>(sd));
      strength_.push_back(equality ? inf() : strength);
    };
    for (Index i = 0; i < static_cast<Index>(b_class_.size()); ++i) {
      const Class c = b_class_[static_cast<std::size_t>(i)];
      if (c == Class::Ignored) continue;
      add(QpConstraintKind::Bound, i, p.lb.size() != 0 ? p.lb(i) : -inf(),
          p.ub.size() != 0 ? p.ub(i) : inf(), c == Class::Equality, raw.x(i), raw.z_bounds(i), 1.0);
    }
    for (Index i : a_kept_)
      add(QpConstraintKind::Equality, i, p.b(i), p.b(i), true, 0, 0, 1);
    for (Index i : c_kept_) {
      const bool eq = c_class_[static_cast<std::size_t>(i)] == Class::Equality;
      add(QpConstraintKind::Inequality, i, p.l(i), p.u(i), eq, p.C.row(i).dot(raw.x), raw.z(i),
          p.C.row(i).norm());
    }
  }

  void load_normal(const QpProblem<double>& p, const Con& c, Vector& v) const {
    if (c.kind == QpConstraintKind::Bound) {
      v.setZero(p.g.size());
      v(c.index) = 1;
    } else if (c.kind == QpConstraintKind::Equality) {
      v = p.A.row(c.index).transpose();
    } else {
      v = p.C.row(c.index).transpose();
    }
  }

  double row_value(const QpProblem<double>& p, const Con& c, const Vector& x) const {
    if (c.kind == QpConstraintKind::Bound) return x(c.index);
    if (c.kind == QpConstraintKind::Equality) return p.A.row(c.index).dot(x);
    return p.C.row(c.index).dot(x);
  }

  double row_norm(const QpProblem<double>& p, const Con& c) const {
    if (c.kind == QpConstraintKind::Bound) return 1;
    if (c.kind == QpConstraintKind::Equality) return p.A.row(c.index).norm();
    return p.C.row(c.index).norm();
  }

  // The polish: with the sides in side_, solve  H x + g + N'mu = 0,  N x = beta  for the held
  // constraints (equalities first, then inequalities by Ipopt's multiplier, strongest first),
  // keeping those independent in the H^-1 metric (F^-1 N = Q R, Gram–Schmidt twice, H = F F');
  // then drop the inequality whose multiplier has the wrong sign (largest first) or add the
  // most violated constraint, and solve again. Returns false when that does not settle within
  // the pass cap; r is then untouched. Each pass costs O(n^2 q).
  bool polish(const QpProblem<double>& p, const QpSettings<double>& s,
              const detail::IpoptQpProgram& t, QpResult<double>& r) {
    if (!have_factor_) return false;
    const Index n = p.g.size();
    QpResult<double> raw;
    raw_result(p, t, raw);
    collect(p, raw);
    const std::size_t m = cons_.size();
    const auto sc = scales(p, raw.x);
    const double G = sc.first;
    u_ = -p.g;  // u = F^-1 g (sign folded: u_ = -F^-1 g)
    L_.template triangularView<Eigen::Lower>().solveInPlace(u_);
    Q_.resize(n, n);
    R_.resize(n, n);
    const int max_passes = 10 + 2 * static_cast<int>(std::min<std::size_t>(m, 50));
    for (int pass = 0; pass < max_passes; ++pass) {
      order_.clear();
      for (std::size_t k = 0; k < m; ++k)
        if (side_[k] != 0) order_.push_back(k);
      std::stable_sort(order_.begin(), order_.end(), [this](std::size_t a, std::size_t b) {
        return strength_[a] > strength_[b];
      });
      // F^-1 N = Q R over the independent ones
      selected_.clear();
      Index q = 0;
      beta_.resize(n);
      for (std::size_t k : order_) {
        if (q >= n) break;
        load_normal(p, cons_[k], w_);
        L_.template triangularView<Eigen::Lower>().solveInPlace(w_);
        const double wnorm = w_.norm();
        c_.setZero(n);
        for (int rep = 0; rep < 2 && q > 0; ++rep) {
          const Vector coef = Q_.leftCols(q).transpose() * w_;
          w_.noalias() -= Q_.leftCols(q) * coef;
          c_.head(q) += coef;
        }
        const double rest = w_.norm();
        if (!(rest > s.dependency_tolerance * wnorm)) continue;  // dependent: multiplier 0
        Q_.col(q) = w_ / rest;
        R_.col(q).head(q) = c_.head(q);
        R_.col(q).tail(n - q).setZero();
        R_(q, q) = rest;
        beta_(q) = side_[k] < 0 ? cons_[k].lo : cons_[k].hi;
        selected_.push_back(k);
        ++q;
      }
      // held inequalities left out (dependent on the stronger ones, or beyond n of them) are
      // inactive from now on; the feasibility test below brings them back if they are violated
      for (std::size_t k : order_)
        if (!cons_[k].equality &&
            std::find(selected_.begin(), selected_.end(), k) == selected_.end())
          side_[k] = 0;
      // N x = beta with x = F^-T (u + Q v), v = -R mu:  R' Q' (u + Q v) = beta  ->  v = R'^-1 beta - Q'u
      Vector v = beta_.head(q);
      if (q > 0) {
        R_.topLeftCorner(q, q).template triangularView<Eigen::Upper>().transpose().solveInPlace(v);
        v.noalias() -= Q_.leftCols(q).transpose() * u_;
      }
      Vector x = u_;
      if (q > 0) x.noalias() += Q_.leftCols(q) * v;
      L_.template triangularView<Eigen::Lower>().transpose().solveInPlace(x);
      mult_ = -v;
      if (q > 0) R_.topLeftCorner(q, q).template triangularView<Eigen::Upper>().solveInPlace(mult_);
      if (!x.allFinite() || !mult_.allFinite()) return false;
      // signs: z <= 0 at lo, >= 0 at hi (equalities free)
      std::size_t worst = m;
      double worst_value = 0;
      for (Index j = 0; j < q; ++j) {
        const std::size_t k = selected_[static_cast<std::size_t>(j)];
        if (cons_[k].equality) continue;
        const double norm = row_norm(p, cons_[k]);
        const double wrong = side_[k] < 0 ? mult_(j) : -mult_(j);
        if (wrong * norm > s.feasibility_tolerance * G) {
          if (wrong * norm > worst_value) {
            worst_value = wrong * norm;
            worst = k;
          }
        } else if (wrong > 0) {
          mult_(j) = 0;  // rounding: a weakly active constraint
        }
      }
      if (worst < m) {
        side_[worst] = 0;
        ++info_.polish_changes;
        continue;
      }
      // feasibility of everything (held but dependent constraints included)
      std::size_t most = m;
      double most_value = 0;
      int most_side = 0;
      for (std::size_t k = 0; k < m; ++k) {
        const Con& c = cons_[k];
        const double value = row_value(p, c, x);
        const double norm = row_norm(p, c);
        const double below = c.lo - value, above = value - c.hi;
        const double tol_lo = s.feasibility_tolerance * std::max(norm, std::abs(c.lo));
        const double tol_hi = s.feasibility_tolerance * std::max(norm, std::abs(c.hi));
        if (below > tol_lo && below / norm > most_value) {
          most_value = below / norm;
          most = k;
          most_side = -1;
        } else if (above > tol_hi && above / norm > most_value) {
          most_value = above / norm;
          most = k;
          most_side = 1;
        }
      }
      if (most < m) {
        if (side_[most] != 0) return false;  // an equality violated: dependent, inconsistent
        side_[most] = static_cast<signed char>(most_side);
        strength_[most] = 0;  // after the others
        ++info_.polish_changes;
        continue;
      }
      // settled: write the answer
      r.x = x;
      r.y.setZero(p.A.rows());
      r.z.setZero(p.C.rows());
      r.z_bounds.setZero(p.has_bounds() ? n : 0);
      r.active_set.clear();
      for (Index j = 0; j < q; ++j) {
        const std::size_t k = selected_[static_cast<std::size_t>(j)];
        const Con& c = cons_[k];
        QpActiveConstraint a;
        a.kind = c.kind;
        a.index = c.index;
        a.side = c.equality ? QpSide::Equal : side_[k] < 0 ? QpSide::Lower : QpSide::Upper;
        r.active_set.push_back(a);
        if (c.kind == QpConstraintKind::Bound) r.z_bounds(c.index) = mult_(j);
        else if (c.kind == QpConstraintKind::Equality) r.y(c.index) = mult_(j);
        else r.z(c.index) = mult_(j);
      }
      return true;
    }
    return false;
  }

  // Active set of Ipopt's own answer (polish off or failed): the constraints active_side picks
  // and every equality; the multipliers of the others are set to 0.
  void raw_active_set(const QpProblem<double>& p, QpResult<double>& r) {
    collect(p, r);
    for (std::size_t k = 0; k < cons_.size(); ++k) {
      const Con& c = cons_[k];
      double* mult = c.kind == QpConstraintKind::Bound       ? &r.z_bounds(c.index)
                     : c.kind == QpConstraintKind::Equality ? &r.y(c.index)
                                                            : &r.z(c.index);
      if (side_[k] == 0) {
        *mult = 0;
        continue;
      }
      QpActiveConstraint a;
      a.kind = c.kind;
      a.index = c.index;
      a.side = c.equality ? QpSide::Equal : side_[k] < 0 ? QpSide::Lower : QpSide::Upper;
      r.active_set.push_back(a);
    }
  }

  // The built-in solver's final check, on every constraint: stationarity within
  // verification_tolerance of its largest term, each constraint within
  // verification_tolerance max(|c| max(1, |x|), |beta|), wrong-signed multipliers and
  // complementarity |z| slack within verification_tolerance of the stationarity scale.
  bool verify(const QpProblem<double>& p, const QpSettings<double>& s,
              const QpResult<double>& r) const {
    if (!r.x.allFinite() || !r.y.allFinite() || !r.z.allFinite() || !r.z_bounds.allFinite())
      return false;
    const QpKktResiduals<double> k = qp_kkt_residuals(p, r);
    const double tol = s.verification_tolerance;
    const double xnorm = std::max(1.0, r.x.template lpNorm<Eigen::Infinity>());
    if (!(k.stationarity <= tol * k.scale)) return false;
    if (!(k.dual <= tol * k.scale)) return false;
    if (!(k.complementarity <= tol * k.scale * xnorm)) return false;
    for (const Con& c : cons_) {
      const double value = row_value(p, c, r.x);
      const double norm = row_norm(p, c) * xnorm;
      if (c.lo > -inf() && !(c.lo - value <= tol * std::max(norm, std::abs(c.lo)))) return false;
      if (c.hi < inf() && !(value - c.hi <= tol * std::max(norm, std::abs(c.hi)))) return false;
    }
    // rows of A / C left out as dependent equalities
    for (Index i = 0; i < p.A.rows(); ++i) {
      if (a_class_[static_cast<std::size_t>(i)] != Class::Equality) continue;
      const double norm = p.A.row(i).norm() * xnorm;
      if (!(std::abs(p.A.row(i).dot(r.x) - p.b(i)) <= tol * std::max(norm, std::abs(p.b(i)))))
        return false;
    }
    for (Index i = 0; i < p.C.rows(); ++i) {
      if (c_class_[static_cast<std::size_t>(i)] != Class::Equality) continue;
      const double norm = p.C.row(i).norm() * xnorm;
      if (!(std::abs(p.C.row(i).dot(r.x) - p.l(i)) <= tol * std::max(norm, std::abs(p.l(i)))))
        return false;
    }
    return true;
  }
};

}  // namespace topocoords
