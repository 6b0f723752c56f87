// cogdrive/planner/tree_qp.h — a convex QP over a trajectory tree, and a structure-exploiting
// primal-dual interior-point solver for it (Mehrotra predictor-corrector; every Newton step
// is one Riccati recursion over the tree on fixed-size 6x6 / 6x2 / 2x2 Eigen blocks).
//
// The problem (one SQP iterate of the planner, but nothing here knows about driving):
//
//   minimise   sum_i  1/2 z_i' Q_i z_i + q_i' z_i  +  1/2 u_i' R_i u_i + r_i' u_i
//            + sum_i sum_k  penalty_ik * s_ik                        (exact L1 penalty)
//   subject to z_0 = z0                                             (fixed initial state)
//              z_i = A_i z_parent(i) + B_i u_parent(i) + c_i         (every node i > 0)
//              z_lower_i <= z_i <= z_upper_i,  u_lower_i <= u_i <= u_upper_i   (hard boxes)
//              g_ik' z_i <= h_ik + s_ik,  s_ik >= 0                   (soft rows)
//
// Nodes are topologically ordered (parent index < child index); node 0 is the root. A node
// with several children is a branch point: its input u is shared by all of them, and the
// Riccati recursion sums the children's cost-to-go there. Leaves have no input (u is ignored
// and returned as zero). Node 0's boxes and soft rows are ignored (z_0 is fixed).
// R_i must be positive definite on nodes with children, Q_i positive semidefinite; then the
// problem is strictly convex in the inputs and its optimum is unique. Soft rows keep it
// always feasible as long as the hard boxes are (they are, for z0 inside them and c = 0
// box-consistent dynamics; the planner guarantees this).
//
// Cost: O(N) per Newton step for N nodes; memory is allocated once per tree shape and reused
// (std::vector capacity), so solving every replanning cycle does not allocate. A node whose
// soft rows touch at most four state columns (the planner's touch x, y, v, heading) keeps
// them as 4-vectors: each row costs a 4x4 rank-1 update, not 6x6. The rows' own work (every
// division included) runs as array expressions over all rows at once, and the step to the
// boundary multiplies by reciprocals of the slacks and duals taken once per iteration.
// Start: the primal hint (else a zero-input rollout); slacks at least min_initial_slack from
// their bounds; duals on the central path t * y = initial_mu. The solver keeps the iterate
// with the smallest scaled KKT error and returns it (kMaxIterations, message "stalled" or
// "iteration limit") when it stops without converging.
//
// Example:
//   TreeQp qp = ...;                       // fill nodes
//   TreeQpSolver solver;                    // set up once
//   TreeQpSolution x;
//   TreeQpSummary s = solver.Solve(qp, &x, /*initial=*/&previous);   // warm start
//   if (s.status == TreeQpStatus::kConverged) use(x.u[0]);
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <limits>
#include <string>
#include <memory>
#include <vector>

namespace cogdrive::planner {

constexpr int kNx = 6;  // state size (the planner uses x, y, v, heading, acceleration, steering)
constexpr int kNu = 2;  // input size (the planner uses jerk, steering rate)

using StateVector = Eigen::Matrix<double, kNx, 1>;
using InputVector = Eigen::Matrix<double, kNu, 1>;
using StateMatrix = Eigen::Matrix<double, kNx, kNx>;
using InputMatrix = Eigen::Matrix<double, kNu, kNu>;
using ControlMatrix = Eigen::Matrix<double, kNx, kNu>;  // B
using StateRow = Eigen::Matrix<double, 1, kNx>;

constexpr double kInf = std::numeric_limits<double>::infinity();

// One soft inequality row g' z <= h + s, s >= 0, with cost penalty * s.
struct SoftRow {
  StateRow g = StateRow::Zero();
  double h = 0.0;
  double penalty = 1.0;  // > 0; an exact penalty when larger than the row's multiplier
};

struct TreeQpNode {
  int parent = -1;  // -1 for the root (node 0) only
  StateMatrix Q = StateMatrix::Zero();
  StateVector q = StateVector::Zero();
  InputMatrix R = InputMatrix::Identity();
  InputVector r = InputVector::Zero();
  // Dynamics from the parent: z = A z_parent + B u_parent + c (unused at the root).
  StateMatrix A = StateMatrix::Identity();
  ControlMatrix B = ControlMatrix::Zero();
  StateVector c = StateVector::Zero();
  StateVector z_lower = StateVector::Constant(-kInf);
  StateVector z_upper = StateVector::Constant(kInf);
  InputVector u_lower = InputVector::Constant(-kInf);
  InputVector u_upper = InputVector::Constant(kInf);
  std::vector<SoftRow> soft;  // clear() keeps capacity: refill every iterate without allocating
};

struct TreeQp {
  std::vector<TreeQpNode> nodes;
  StateVector z0 = StateVector::Zero();

  // Checks the structure (ordering, finite data, bounds ordered, R > 0 where needed).
  bool IsValid(std::string* why) const;
  // has_children[i] for every node.
  std::vector<char> HasChildren() const;
  int NumSoftRows() const;
};

// A primal point. slack is flat: node by node, row by row.
struct TreeQpSolution {
  std::vector<StateVector> z;
  std::vector<InputVector> u;
  std::vector<double> slack;
};

// Objective of the QP at x (the same formula for every backend, constants dropped).
double Objective(const TreeQp& qp, const TreeQpSolution& x);
// Largest violation of dynamics, boxes and slack >= 0, and of g'z <= h + s (0 when feasible).
double MaxViolation(const TreeQp& qp, const TreeQpSolution& x);
// The cheapest slacks for given z: s = max(0, g'z - h).
void SetOptimalSlacks(const TreeQp& qp, TreeQpSolution* x);

enum class TreeQpStatus { kConverged, kMaxIterations, kNumericalFailure };
const char* ToString(TreeQpStatus status);

struct TreeQpSummary {
  TreeQpStatus status = TreeQpStatus::kNumericalFailure;
  int iterations = 0;
  double objective = 0.0;
  double primal_residual = 0.0;  // max |residual| of dynamics and inequality rows
  double dual_residual = 0.0;    // max |gradient of the Lagrangian|
  double complementarity = 0.0;  // mean t*y (the barrier parameter mu)
  double solve_time_s = 0.0;
  std::string message;
  std::string BriefReport() const;
};

// Interface shared by the tree solver and the Ipopt reference, so the planner and the tests
// can run either on the same QP.
class TreeQpBackend {
 public:
  virtual ~TreeQpBackend() = default;
  // Solves qp into *solution. `initial` (may be null) is a starting primal point of matching
  // shape; it is a hint only. Returns the outcome; never throws for solver outcomes.
  virtual TreeQpSummary Solve(const TreeQp& qp, TreeQpSolution* solution,
                              const TreeQpSolution* initial) = 0;
  virtual const char* Name() const = 0;
};

struct TreeQpOptions {
  int max_iterations = 60;         // interior-point iterations; 15-30 is typical
  double tolerance = 1e-8;         // relative: primal residual / (1 + max |z0|, |c|, |h|),
                                   // dual residual and mean t*y / (1 + max |q|, |r|, penalty)
  double step_fraction = 0.995;    // fraction-to-the-boundary rule
  double min_initial_slack = 1e-1; // inequality slacks start at least this far from 0
  double initial_mu = 10.0;        // initial duals sit on the central path t * y = initial_mu
                                   // (capped by the penalty): far-inactive rows start with
                                   // small multipliers, so a good primal hint pays off
  int stall_iterations = 10;       // after 2x this many iterations, stop (kMaxIterations, best
                                   // iterate returned) when the scaled KKT error fell by
                                   // < 10 % over the last this-many iterations

  bool IsValid(std::string* why) const;
};

class TreeQpSolver final : public TreeQpBackend {
 public:
  explicit TreeQpSolver(TreeQpOptions options = {});
  ~TreeQpSolver() override;
  TreeQpSolver(TreeQpSolver&&) noexcept;
  TreeQpSolver& operator=(TreeQpSolver&&) noexcept;
  TreeQpSummary Solve(const TreeQp& qp, TreeQpSolution* solution,
                      const TreeQpSolution* initial) override;
  const char* Name() const override { return "tree"; }
  const TreeQpOptions& options() const { return options_; }

 private:
  // The interior-point iterates, Riccati factors and soft-row work, per node (tree_qp.cpp).
  struct Workspace;
  // The solver's passes for the box entries of v = (z, u) kept per node: NB = 8 (all), or 4
  // (the last two of z and the input, when no node bounds the first four state entries, as
  // in the planner's QPs) (tree_qp.cpp).
  template <int NB>
  struct Core;

  TreeQpOptions options_;
  std::unique_ptr<Workspace> ws_;
};

}  // namespace cogdrive::planner
