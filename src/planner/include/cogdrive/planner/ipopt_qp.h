// cogdrive/planner/ipopt_qp.h — the reference backend: the identical tree QP (same variables,
// same constraints, same objective; see tree_qp.h) handed to Ipopt 3.11 + MUMPS through its
// TNLP interface. Slow (tens of milliseconds for a 6-branch, 50-step tree) but independent:
// the tests check that TreeQpSolver reaches the same optimum, and the benchmark compares them.
//
// Variables, in order per node: z_i (6; z_0 fixed by equal bounds), u_i (2, only for nodes
// with children), the node's soft-row slacks. Constraints: 6 dynamics equalities per node
// i > 0, then one row g'z - s <= h per soft row. The Hessian is constant and exact.
// Ipopt's own output is silenced. Ipopt is created and initialised once per solver object.
#pragma once

#include <memory>

#include "cogdrive/planner/tree_qp.h"

namespace cogdrive::planner {

struct IpoptQpOptions {
  double tolerance = 1e-10;   // Ipopt `tol` (scaled NLP error)
  int max_iterations = 500;   // Ipopt `max_iter`
  bool IsValid(std::string* why) const;
};

class IpoptQpSolver final : public TreeQpBackend {
 public:
  explicit IpoptQpSolver(IpoptQpOptions options = {});
  ~IpoptQpSolver() override;
  IpoptQpSolver(const IpoptQpSolver&) = delete;
  IpoptQpSolver& operator=(const IpoptQpSolver&) = delete;

  // kConverged when Ipopt reports Solve_Succeeded or Solved_To_Acceptable_Level,
  // kMaxIterations on its iteration limit, kNumericalFailure otherwise (message says which).
  TreeQpSummary Solve(const TreeQp& qp, TreeQpSolution* solution,
                      const TreeQpSolution* initial) override;
  const char* Name() const override { return "ipopt"; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cogdrive::planner
