// topocoords/qp/detail/ipopt_program.hpp — the QP of IpoptQpSolver (topocoords/qp/ipopt.hpp) as
// Ipopt's TNLP, with everything precomputed by the adapter (sparsity patterns and values, bounds,
// start); the callbacks copy. And the lock that serialises Ipopt solves in the process.
#pragma once

#include "topocoords/qp.hpp"

#include <IpTNLP.hpp>

#include <algorithm>
#include <cstddef>
#include <mutex>
#include <vector>

namespace topocoords {
namespace detail {

// One Ipopt solve at a time in the process: Ipopt 3.11 calls MUMPS, which is not thread-safe,
// without a lock (later Ipopt releases serialise MUMPS with a mutex of their own).
inline std::mutex& ipopt_mutex() {
  static std::mutex m;
  return m;
}

// The QP as Ipopt's TNLP. Variables: x (n), then w = J x (k, lifted only).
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

}  // namespace topocoords
