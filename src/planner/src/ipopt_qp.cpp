#include "cogdrive/planner/ipopt_qp.h"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

#include <chrono>
#include <cmath>
#include <string>
#include <vector>

namespace cogdrive::planner {

namespace {

using Ipopt::Index;
using Ipopt::Number;

constexpr double kIpoptInf = 1e19;

double Bound(double b) { return std::isfinite(b) ? b : (b > 0 ? kIpoptInf : -kIpoptInf); }

// The tree QP as an Ipopt TNLP. Holds pointers; lives for one solve.
class TreeQpNlp final : public Ipopt::TNLP {
 public:
  TreeQpNlp(const TreeQp& qp, const TreeQpSolution* initial, TreeQpSolution* out)
      : qp_(qp), initial_(initial), out_(out) {
    const size_t n = qp.nodes.size();
    has_children_ = qp.HasChildren();
    z_off_.resize(n);
    u_off_.resize(n);
    s_off_.resize(n);
    Index k = 0;
    for (size_t i = 0; i < n; ++i) {
      z_off_[i] = k;
      k += kNx;
      u_off_[i] = has_children_[i] ? k : -1;
      if (has_children_[i]) k += kNu;
      s_off_[i] = k;
      k += static_cast<Index>(qp.nodes[i].soft.size());
    }
    num_vars_ = k;
    num_soft_ = qp.NumSoftRows();
    num_cons_ = static_cast<Index>(kNx * (n - 1)) + num_soft_;
  }

  Ipopt::SolverReturn status() const { return status_; }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = num_vars_;
    m = num_cons_;
    const Index nodes = static_cast<Index>(qp_.nodes.size());
    // Dynamics row block: I (6) + A (36) + B (12); soft row: g (6) + slack (1).
    nnz_jac_g = (nodes - 1) * (kNx + kNx * kNx + kNx * kNu) + num_soft_ * (kNx + 1);
    Index h = 0;
    for (Index i = 0; i < nodes; ++i) h += 21 + (has_children_[i] ? 3 : 0);
    nnz_h_lag = h;
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override {
    for (size_t i = 0; i < qp_.nodes.size(); ++i) {
      const TreeQpNode& node = qp_.nodes[i];
      for (int j = 0; j < kNx; ++j) {
        x_l[z_off_[i] + j] = i == 0 ? qp_.z0[j] : Bound(node.z_lower[j]);
        x_u[z_off_[i] + j] = i == 0 ? qp_.z0[j] : Bound(node.z_upper[j]);
      }
      if (has_children_[i])
        for (int j = 0; j < kNu; ++j) {
          x_l[u_off_[i] + j] = Bound(node.u_lower[j]);
          x_u[u_off_[i] + j] = Bound(node.u_upper[j]);
        }
      for (size_t r = 0; r < node.soft.size(); ++r) {
        // Root rows are ignored (z_0 is fixed): their slack is pinned to 0.
        x_l[s_off_[i] + r] = 0.0;
        x_u[s_off_[i] + r] = i == 0 ? 0.0 : kIpoptInf;
      }
    }
    Index c = 0;
    for (size_t i = 1; i < qp_.nodes.size(); ++i)
      for (int j = 0; j < kNx; ++j, ++c) g_l[c] = g_u[c] = qp_.nodes[i].c[j];
    for (size_t i = 0; i < qp_.nodes.size(); ++i)
      for (const SoftRow& row : qp_.nodes[i].soft) {
        g_l[c] = -kIpoptInf;
        g_u[c] = i == 0 ? kIpoptInf : row.h;
        ++c;
      }
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* z_L,
                          Number* z_U, Index m, bool init_lambda, Number* lambda) override {
    if (!init_x || init_z || init_lambda) return false;
    const bool use = initial_ && initial_->z.size() == qp_.nodes.size() &&
                     initial_->u.size() == qp_.nodes.size();
    for (Index k = 0; k < n; ++k) x[k] = 0.0;
    for (size_t i = 0; i < qp_.nodes.size(); ++i) {
      if (!use) continue;
      for (int j = 0; j < kNx; ++j) x[z_off_[i] + j] = initial_->z[i][j];
      if (has_children_[i])
        for (int j = 0; j < kNu; ++j) x[u_off_[i] + j] = initial_->u[i][j];
    }
    return true;
  }

  bool eval_f(Index n, const Number* x, bool new_x, Number& obj) override {
    obj = 0.0;
    for (size_t i = 0; i < qp_.nodes.size(); ++i) {
      const TreeQpNode& node = qp_.nodes[i];
      const Eigen::Map<const StateVector> z(x + z_off_[i]);
      obj += 0.5 * z.dot(node.Q * z) + node.q.dot(z);
      if (has_children_[i]) {
        const Eigen::Map<const InputVector> u(x + u_off_[i]);
        obj += 0.5 * u.dot(node.R * u) + node.r.dot(u);
      }
      for (size_t r = 0; r < node.soft.size(); ++r) obj += node.soft[r].penalty * x[s_off_[i] + r];
    }
    return true;
  }

  bool eval_grad_f(Index n, const Number* x, bool new_x, Number* grad) override {
    for (size_t i = 0; i < qp_.nodes.size(); ++i) {
      const TreeQpNode& node = qp_.nodes[i];
      const Eigen::Map<const StateVector> z(x + z_off_[i]);
      Eigen::Map<StateVector>(grad + z_off_[i]) = node.Q * z + node.q;
      if (has_children_[i]) {
        const Eigen::Map<const InputVector> u(x + u_off_[i]);
        Eigen::Map<InputVector>(grad + u_off_[i]) = node.R * u + node.r;
      }
      for (size_t r = 0; r < node.soft.size(); ++r) grad[s_off_[i] + r] = node.soft[r].penalty;
    }
    return true;
  }

  bool eval_g(Index n, const Number* x, bool new_x, Index m, Number* g) override {
    Index c = 0;
    for (size_t i = 1; i < qp_.nodes.size(); ++i) {
      const TreeQpNode& node = qp_.nodes[i];
      const int p = node.parent;
      const Eigen::Map<const StateVector> z(x + z_off_[i]), zp(x + z_off_[p]);
      const Eigen::Map<const InputVector> up(x + u_off_[p]);
      Eigen::Map<StateVector>(g + c) = z - node.A * zp - node.B * up;
      c += kNx;
    }
    for (size_t i = 0; i < qp_.nodes.size(); ++i) {
      const Eigen::Map<const StateVector> z(x + z_off_[i]);
      const auto& soft = qp_.nodes[i].soft;
      for (size_t r = 0; r < soft.size(); ++r) g[c++] = soft[r].g.dot(z) - x[s_off_[i] + r];
    }
    return true;
  }

  bool eval_jac_g(Index n, const Number* x, bool new_x, Index m, Index nele, Index* iRow,
                  Index* jCol, Number* values) override {
    Index e = 0, c = 0;
    for (size_t i = 1; i < qp_.nodes.size(); ++i) {
      const TreeQpNode& node = qp_.nodes[i];
      const int p = node.parent;
      for (int row = 0; row < kNx; ++row) {
        if (values) {
          values[e++] = 1.0;
          for (int j = 0; j < kNx; ++j) values[e++] = -node.A(row, j);
          for (int j = 0; j < kNu; ++j) values[e++] = -node.B(row, j);
        } else {
          iRow[e] = c + row;
          jCol[e++] = z_off_[i] + row;
          for (int j = 0; j < kNx; ++j) iRow[e] = c + row, jCol[e++] = z_off_[p] + j;
          for (int j = 0; j < kNu; ++j) iRow[e] = c + row, jCol[e++] = u_off_[p] + j;
        }
      }
      c += kNx;
    }
    for (size_t i = 0; i < qp_.nodes.size(); ++i) {
      const auto& soft = qp_.nodes[i].soft;
      for (size_t r = 0; r < soft.size(); ++r, ++c) {
        for (int j = 0; j < kNx; ++j) {
          if (values) values[e++] = soft[r].g[j];
          else iRow[e] = c, jCol[e++] = z_off_[i] + j;
        }
        if (values) values[e++] = -1.0;
        else iRow[e] = c, jCol[e++] = s_off_[i] + static_cast<Index>(r);
      }
    }
    return e == nele;
  }

  bool eval_h(Index n, const Number* x, bool new_x, Number obj_factor, Index m,
              const Number* lambda, bool new_lambda, Index nele, Index* iRow, Index* jCol,
              Number* values) override {
    Index e = 0;
    for (size_t i = 0; i < qp_.nodes.size(); ++i) {
      const TreeQpNode& node = qp_.nodes[i];
      for (int a = 0; a < kNx; ++a)
        for (int b = 0; b <= a; ++b) {
          if (values) values[e++] = obj_factor * 0.5 * (node.Q(a, b) + node.Q(b, a));
          else iRow[e] = z_off_[i] + a, jCol[e++] = z_off_[i] + b;
        }
      if (!has_children_[i]) continue;
      for (int a = 0; a < kNu; ++a)
        for (int b = 0; b <= a; ++b) {
          if (values) values[e++] = obj_factor * 0.5 * (node.R(a, b) + node.R(b, a));
          else iRow[e] = u_off_[i] + a, jCol[e++] = u_off_[i] + b;
        }
    }
    return e == nele;
  }

  void finalize_solution(Ipopt::SolverReturn status, Index n, const Number* x,
                         const Number* z_L, const Number* z_U, Index m, const Number* g,
                         const Number* lambda, Number obj_value, const Ipopt::IpoptData* ip_data,
                         Ipopt::IpoptCalculatedQuantities* ip_cq) override {
    status_ = status;
    const size_t nodes = qp_.nodes.size();
    out_->z.resize(nodes);
    out_->u.resize(nodes);
    out_->slack.resize(num_soft_);
    size_t k = 0;
    for (size_t i = 0; i < nodes; ++i) {
      out_->z[i] = Eigen::Map<const StateVector>(x + z_off_[i]);
      out_->u[i] = has_children_[i] ? InputVector(Eigen::Map<const InputVector>(x + u_off_[i]))
                                    : InputVector::Zero();
      for (size_t r = 0; r < qp_.nodes[i].soft.size(); ++r) out_->slack[k++] = x[s_off_[i] + r];
    }
  }

 private:
  const TreeQp& qp_;
  const TreeQpSolution* initial_;
  TreeQpSolution* out_;
  std::vector<char> has_children_;
  std::vector<Index> z_off_, u_off_, s_off_;
  Index num_vars_ = 0, num_cons_ = 0, num_soft_ = 0;
  Ipopt::SolverReturn status_ = Ipopt::INTERNAL_ERROR;
};

}  // namespace

bool IpoptQpOptions::IsValid(std::string* why) const {
  if (!(tolerance > 0)) {
    if (why) *why = "tolerance: must be > 0";
    return false;
  }
  if (max_iterations < 1) {
    if (why) *why = "max_iterations: must be >= 1";
    return false;
  }
  return true;
}

struct IpoptQpSolver::Impl {
  IpoptQpOptions options;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  bool ready = false;
};

IpoptQpSolver::IpoptQpSolver(IpoptQpOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->options = options;
  impl_->app = IpoptApplicationFactory();
  Ipopt::OptionsList& o = *impl_->app->Options();
  o.SetIntegerValue("print_level", 0);
  o.SetStringValue("sb", "yes");
  o.SetNumericValue("tol", options.tolerance);
  o.SetNumericValue("acceptable_tol", options.tolerance);
  o.SetIntegerValue("max_iter", options.max_iterations);
  o.SetStringValue("hessian_constant", "yes");
  o.SetStringValue("jac_c_constant", "yes");
  o.SetStringValue("jac_d_constant", "yes");
  o.SetStringValue("mu_strategy", "adaptive");
  o.SetNumericValue("bound_relax_factor", 0.0);
  o.SetStringValue("linear_solver", "mumps");
  impl_->ready = impl_->app->Initialize() == Ipopt::Solve_Succeeded;
}

IpoptQpSolver::~IpoptQpSolver() = default;

TreeQpSummary IpoptQpSolver::Solve(const TreeQp& qp, TreeQpSolution* solution,
                                   const TreeQpSolution* initial) {
  const auto start = std::chrono::steady_clock::now();
  TreeQpSummary summary;
  std::string why;
  if (!impl_->ready) {
    summary.message = "Ipopt failed to initialise";
    return summary;
  }
  if (!impl_->options.IsValid(&why) || !qp.IsValid(&why)) {
    summary.message = why;
    return summary;
  }
  solution->z.clear();
  Ipopt::SmartPtr<Ipopt::TNLP> nlp = new TreeQpNlp(qp, initial, solution);
  const Ipopt::ApplicationReturnStatus rs = impl_->app->OptimizeTNLP(nlp);
  if (rs == Ipopt::Solve_Succeeded || rs == Ipopt::Solved_To_Acceptable_Level) {
    summary.status = TreeQpStatus::kConverged;
  } else if (rs == Ipopt::Maximum_Iterations_Exceeded) {
    summary.status = TreeQpStatus::kMaxIterations;
  } else {
    summary.status = TreeQpStatus::kNumericalFailure;
    summary.message = "Ipopt return status " + std::to_string(static_cast<int>(rs));
  }
  const Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = impl_->app->Statistics();
  if (IsValid(stats)) summary.iterations = stats->IterationCount();
  if (solution->z.size() == qp.nodes.size()) {
    summary.objective = Objective(qp, *solution);
    summary.primal_residual = MaxViolation(qp, *solution);
  } else {
    summary.status = TreeQpStatus::kNumericalFailure;
    if (summary.message.empty()) summary.message = "Ipopt returned no solution";
  }
  summary.solve_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace cogdrive::planner
