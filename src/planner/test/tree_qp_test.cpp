// Tree QP solver: golden closed forms, and agreement with the Ipopt reference backend.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "cogdrive/planner/ipopt_qp.h"
#include "cogdrive/planner/planner.h"
#include "cogdrive/planner/testing/scenes.h"
#include "cogdrive/planner/tree_qp.h"
#include "cogdrive/planner/vehicle.h"

namespace cogdrive::planner {
namespace {

// A two-node chain: z1 = A z0 + B u0 + c, cost 1/2 z1'Q z1 + q'z1 + 1/2 u0'R u0.
TreeQp TwoNodeChain() {
  TreeQp qp;
  qp.nodes.resize(2);
  qp.z0 << 1.0, -2.0, 3.0, 0.2, 0.5, -0.1;
  TreeQpNode& n = qp.nodes[1];
  n.parent = 0;
  StateMatrix A;
  ControlMatrix B;
  Linearize(qp.z0, InputVector(0.3, -0.2), 0.1, 2.8, &A, &B);
  n.A = A;
  n.B = B;
  n.c << 0.01, -0.02, 0.0, 0.03, 0.0, 0.0;
  n.Q = StateMatrix::Identity() * 2.0;
  n.q = StateVector::Constant(-1.0);
  qp.nodes[0].R << 0.3, 0.05, 0.05, 0.2;
  return qp;
}

TEST(TreeQp, UnconstrainedChainMatchesClosedForm) {
  const TreeQp qp = TwoNodeChain();
  const TreeQpNode& n = qp.nodes[1];
  // Stationarity: (R + B'QB) u = -B'(Q (A z0 + c) + q).
  const InputMatrix H = qp.nodes[0].R + n.B.transpose() * n.Q * n.B;
  const InputVector expected =
      -H.ldlt().solve(n.B.transpose() * (n.Q * (n.A * qp.z0 + n.c) + n.q));
  TreeQpSolver solver;
  TreeQpSolution x;
  const TreeQpSummary s = solver.Solve(qp, &x, nullptr);
  ASSERT_EQ(s.status, TreeQpStatus::kConverged) << s.BriefReport();
  EXPECT_NEAR(x.u[0][0], expected[0], 1e-9);
  EXPECT_NEAR(x.u[0][1], expected[1], 1e-9);
  EXPECT_LT((x.z[1] - (n.A * qp.z0 + n.B * x.u[0] + n.c)).norm(), 1e-9);
}

TEST(TreeQp, ActiveBoxAndSoftRowAtKnownValues) {
  // One input drives z1[4] = z0[4] + 0.1 u0[0]; cost pulls z1[4] to 10 (u0 = 95 unconstrained).
  TreeQp qp;
  qp.nodes.resize(2);
  qp.z0.setZero();
  qp.z0[4] = 0.5;
  TreeQpNode& n = qp.nodes[1];
  n.parent = 0;
  n.B(4, 0) = 0.1;
  n.B(5, 1) = 0.1;
  n.Q(4, 4) = 2.0;
  n.q(4) = -20.0;  // (z - 10)^2 up to a constant
  qp.nodes[0].R = InputMatrix::Identity() * 1e-3;
  qp.nodes[0].u_upper << 8.0, kInf;  // jerk bound active: u0 = 8, z1[4] = 1.3
  // Soft row z1[5] >= 1 (i.e. -z1[5] <= -1) with penalty 0.5, and a pull of z1[5] to 0 with
  // weight 1: the gradient at the bound is 2 > 0.5, so the row is violated; the optimum has
  // the slack where d/ds [ (1 - s)^2 ] = -0.5, s = 0.75: z1[5] = 0.25 (ignoring the tiny R).
  n.Q(5, 5) = 2.0;
  n.soft.push_back({StateRow::Unit(5) * -1.0, -1.0, 0.5});
  qp.nodes[0].R(1, 1) = 1e-9;
  TreeQpOptions options;
  options.tolerance = 1e-10;
  TreeQpSolver solver(options);
  TreeQpSolution x;
  const TreeQpSummary s = solver.Solve(qp, &x, nullptr);
  ASSERT_EQ(s.status, TreeQpStatus::kConverged) << s.BriefReport();
  EXPECT_NEAR(x.u[0][0], 8.0, 1e-7);
  EXPECT_NEAR(x.z[1][4], 1.3, 1e-8);
  EXPECT_NEAR(x.z[1][5], 0.25, 1e-5);
  EXPECT_NEAR(x.slack[0], 0.75, 1e-5);
}

TEST(TreeQp, RejectsMalformedTree) {
  TreeQp qp = TwoNodeChain();
  qp.nodes[1].parent = 1;  // not a parent index below its own
  TreeQpSolver solver;
  TreeQpSolution x;
  const TreeQpSummary s = solver.Solve(qp, &x, nullptr);
  EXPECT_EQ(s.status, TreeQpStatus::kNumericalFailure);
  EXPECT_NE(s.message.find("parent"), std::string::npos) << s.message;
}

// A random branching tree with vehicle-like dynamics, boxes and soft rows.
TreeQp RandomTree(unsigned seed, int root_len, int branches, int branch_len) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  TreeQp qp;
  qp.z0 << 0.0, 0.0, 8.0, 0.05, 0.2, 0.01;
  auto add = [&](int parent) {
    TreeQpNode n;
    n.parent = parent;
    StateVector zl;
    zl << 0, 0, 8 + U(rng), 0.1 * U(rng), 0.5 * U(rng), 0.05 * U(rng);
    Linearize(zl, InputVector::Zero(), 0.1, 2.8, &n.A, &n.B);
    n.c = 0.01 * StateVector::NullaryExpr([&] { return U(rng); });
    Eigen::Matrix<double, kNx, kNx> G = StateMatrix::NullaryExpr([&] { return U(rng); });
    n.Q = 0.2 * G * G.transpose();
    n.q = StateVector::NullaryExpr([&] { return U(rng); });
    n.R = InputMatrix::Identity() * (0.1 + 0.1 * (U(rng) + 1));
    n.r = 0.1 * InputVector::NullaryExpr([&] { return U(rng); });
    n.z_lower << -kInf, -kInf, -kInf, -kInf, -3.0, -0.4;
    n.z_upper << kInf, kInf, kInf, kInf, 1.0, 0.4;
    n.u_lower << -2.0, -0.3;
    n.u_upper << 2.0, 0.3;
    for (int r = 0; r < 4; ++r) {
      SoftRow row;
      row.g = StateRow::NullaryExpr([&] { return U(rng); });
      row.h = U(rng) + row.g.dot(zl);
      row.penalty = 5.0 + 5.0 * (U(rng) + 1);
      n.soft.push_back(row);
    }
    qp.nodes.push_back(n);
    return static_cast<int>(qp.nodes.size()) - 1;
  };
  qp.nodes.push_back(TreeQpNode{});
  int last = 0;
  for (int i = 0; i < root_len; ++i) last = add(last);
  for (int b = 0; b < branches; ++b) {
    int p = last;
    for (int i = 0; i < branch_len; ++i) p = add(p);
  }
  return qp;
}

double RelativeDifference(const TreeQpSolution& a, const TreeQpSolution& b) {
  double num = 0.0, den = 1.0;
  for (size_t i = 0; i < a.z.size(); ++i) {
    num = std::max({num, (a.z[i] - b.z[i]).lpNorm<Eigen::Infinity>(),
                    (a.u[i] - b.u[i]).lpNorm<Eigen::Infinity>()});
    den = std::max({den, a.z[i].lpNorm<Eigen::Infinity>(), a.u[i].lpNorm<Eigen::Infinity>()});
  }
  return num / den;
}

// The tree solver (tolerance 1e-8) against Ipopt on qp: both converge, the objectives agree
// to 1e-6, the solutions to solution_tol, and the tree's is feasible; its solution in *a.
void ExpectAgreesWithIpopt(const TreeQp& qp, double solution_tol, unsigned seed, TreeQpSolution* a) {
  TreeQpOptions options;
  options.tolerance = 1e-8;
  TreeQpSolution b;
  const TreeQpSummary sa = TreeQpSolver(options).Solve(qp, a, nullptr);
  const TreeQpSummary sb = IpoptQpSolver().Solve(qp, &b, nullptr);
  ASSERT_EQ(sa.status, TreeQpStatus::kConverged) << sa.BriefReport();
  ASSERT_EQ(sb.status, TreeQpStatus::kConverged) << sb.BriefReport();
  EXPECT_LT(std::abs(sa.objective - sb.objective), 1e-6 * std::max(1.0, std::abs(sb.objective)))
      << "seed " << seed << ": " << sa.objective << " vs " << sb.objective;
  EXPECT_LT(RelativeDifference(*a, b), solution_tol) << "seed " << seed;
  EXPECT_LT(MaxViolation(qp, *a), 1e-8) << "seed " << seed;
}

TEST(TreeQp, AgreesWithIpoptOnRandomTrees) {
  for (unsigned seed = 1; seed <= 4; ++seed) {
    TreeQpSolution a;
    ExpectAgreesWithIpopt(RandomTree(seed, 5, 3, 8), 1e-6, seed, &a);
  }
}

// Boxes on a state entry the planner never bounds (the speed): the solver keeps all eight box
// entries per node instead of the last four. Against Ipopt, with the speed box active.
TEST(TreeQp, BoxesOnEveryStateEntryAgreeWithIpopt) {
  for (unsigned seed = 1; seed <= 3; ++seed) {
    TreeQp qp = RandomTree(seed, 5, 3, 8);
    for (size_t i = 1; i < qp.nodes.size(); ++i) {
      qp.nodes[i].z_lower[2] = 7.95;
      qp.nodes[i].z_upper[2] = 8.05;
    }
    // The solutions differ by 1.7e-6 on seed 2 with the speed box active, the same with the
    // solver before it had two layouts; the objectives agree to 1e-6.
    TreeQpSolution a;
    ExpectAgreesWithIpopt(qp, 1e-5, seed, &a);
    ASSERT_FALSE(HasFatalFailure());
    int active = 0;
    for (size_t i = 1; i < qp.nodes.size(); ++i)
      active += std::abs(a.z[i][2] - 7.95) < 1e-6 || std::abs(a.z[i][2] - 8.05) < 1e-6;
    EXPECT_GT(active, 0) << "seed " << seed << ": the speed box never binds";
  }
}

// Finite but far bounds on the first four state entries switch the solver to its eight-entry
// box layout; the answer is the one of the four-entry layout without them.
TEST(TreeQp, BothBoxLayoutsGiveTheSameAnswer) {
  TreeQpSolver solver;
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const TreeQp qp4 = RandomTree(seed, 5, 3, 8);
    TreeQp qp8 = qp4;
    for (size_t i = 1; i < qp8.nodes.size(); ++i)
      for (int j = 0; j < 4; ++j) {
        qp8.nodes[i].z_lower[j] = -1e6;
        qp8.nodes[i].z_upper[j] = 1e6;
      }
    TreeQpSolution a, b;
    ASSERT_EQ(solver.Solve(qp4, &a, nullptr).status, TreeQpStatus::kConverged);
    ASSERT_EQ(solver.Solve(qp8, &b, nullptr).status, TreeQpStatus::kConverged);
    EXPECT_LT(RelativeDifference(a, b), 1e-7) << "seed " << seed;
  }
}

// The planner's own QP (crossing scene, last SQP iterate) solved by both backends.
TEST(TreeQp, AgreesWithIpoptOnPlannerQp) {
  for (const PlanningProblem& problem : {CrossingScene(), BenchmarkScene(6, 50)}) {
    PlannerOptions po;
    po.time_budget_s = 10.0;
    Planner planner(po);
    const PlanSummary plan = planner.Plan(problem);
    ASSERT_FALSE(plan.used_fallback()) << plan.BriefReport();
    const TreeQp& qp = planner.last_qp();
    TreeQpOptions options;
    options.tolerance = 1e-9;
    options.max_iterations = 100;
    TreeQpSolver tree(options);
    IpoptQpSolver ipopt;
    TreeQpSolution a, b;
    const TreeQpSummary sa = tree.Solve(qp, &a, nullptr);
    const TreeQpSummary sb = ipopt.Solve(qp, &b, nullptr);
    ASSERT_EQ(sa.status, TreeQpStatus::kConverged) << sa.BriefReport();
    ASSERT_EQ(sb.status, TreeQpStatus::kConverged) << sb.BriefReport();
    EXPECT_LT(std::abs(sa.objective - sb.objective), 1e-6 * std::max(1.0, std::abs(sb.objective)))
        << sa.objective << " vs " << sb.objective;
    // The solutions to 1e-5: the planner's QPs are ill-conditioned (rows from nearly parallel
    // planes), so Ipopt's KKT tolerance leaves a few 1e-6 in the iterate (1.9e-6 on the
    // benchmark scene since the right-of-way rule); the objectives agree to 1e-6 above.
    EXPECT_LT(RelativeDifference(a, b), 1e-5);
  }
}

TEST(TreeQp, WarmStartFromOptimumCutsIterations) {
  const TreeQp qp = RandomTree(7, 10, 4, 20);
  TreeQpOptions options;
  // 1e-8, not 1e-9: below mu ~ 1e-9 this problem's Newton systems lose the digits the dual
  // residual needs (it rises from 6e-10 to 2e-8 while mu falls). With 1e-9 it converged or
  // not by the last bits of the rounding: an x86-64-v3 build (Eigen's products with FMA)
  // ended in a failed Riccati factorisation at mu 3e-16. The solutions then agree to the
  // accuracy that tolerance gives, 1e-5 relative (as in the Ipopt comparison above).
  options.tolerance = 1e-8;
  TreeQpSolver solver(options);
  TreeQpSolution cold, warm;
  const TreeQpSummary sc = solver.Solve(qp, &cold, nullptr);
  // A slightly perturbed problem (the next cycle), warm-started from the previous optimum.
  TreeQp next = qp;
  for (TreeQpNode& n : next.nodes) n.q *= 1.02;
  TreeQpSolution fresh;
  const TreeQpSummary s_fresh = solver.Solve(next, &fresh, nullptr);
  const TreeQpSummary s_warm = solver.Solve(next, &warm, &cold);
  ASSERT_EQ(sc.status, TreeQpStatus::kConverged) << sc.BriefReport();
  ASSERT_EQ(s_warm.status, TreeQpStatus::kConverged);
  EXPECT_LE(s_warm.iterations, s_fresh.iterations);
  EXPECT_LT(RelativeDifference(warm, fresh), 1e-5);
}

}  // namespace
}  // namespace cogdrive::planner
