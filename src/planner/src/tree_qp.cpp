#include "cogdrive/planner/tree_qp.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

namespace cogdrive::planner {

namespace {

bool AllFinite(const Eigen::Ref<const Eigen::MatrixXd>& m) { return m.allFinite(); }

bool Fail(std::string* why, const std::string& msg) {
  if (why) *why = msg;
  return false;
}

}  // namespace

// ----------------------------------------------------------------------------- TreeQp

bool TreeQp::IsValid(std::string* why) const {
  if (nodes.empty()) return Fail(why, "nodes: empty tree");
  if (nodes[0].parent != -1) return Fail(why, "nodes[0].parent: the root must have parent -1");
  if (!z0.allFinite()) return Fail(why, "z0: not finite");
  const std::vector<char> has_children = HasChildren();
  for (size_t i = 0; i < nodes.size(); ++i) {
    const TreeQpNode& n = nodes[i];
    const std::string at = "nodes[" + std::to_string(i) + "].";
    if (i > 0 && (n.parent < 0 || n.parent >= static_cast<int>(i)))
      return Fail(why, at + "parent: must be in [0, index)");
    if (!AllFinite(n.Q) || !AllFinite(n.q) || !AllFinite(n.R) || !AllFinite(n.r) ||
        !AllFinite(n.A) || !AllFinite(n.B) || !AllFinite(n.c))
      return Fail(why, at + "Q/q/R/r/A/B/c: not finite");
    if ((n.z_lower.array() > n.z_upper.array()).any() ||
        (n.u_lower.array() > n.u_upper.array()).any())
      return Fail(why, at + "bounds: lower > upper");
    if (n.z_lower.hasNaN() || n.z_upper.hasNaN() || n.u_lower.hasNaN() || n.u_upper.hasNaN())
      return Fail(why, at + "bounds: NaN");
    if (has_children[i]) {
      Eigen::LLT<InputMatrix> llt(0.5 * (n.R + n.R.transpose()));
      if (llt.info() != Eigen::Success) return Fail(why, at + "R: not positive definite");
    }
    for (const SoftRow& row : n.soft)
      if (!row.g.allFinite() || !std::isfinite(row.h) || !(row.penalty > 0) ||
          !std::isfinite(row.penalty))
        return Fail(why, at + "soft: g, h must be finite and penalty > 0");
  }
  return true;
}

std::vector<char> TreeQp::HasChildren() const {
  std::vector<char> has(nodes.size(), 0);
  for (size_t i = 1; i < nodes.size(); ++i)
    if (nodes[i].parent >= 0) has[nodes[i].parent] = 1;
  return has;
}

int TreeQp::NumSoftRows() const {
  int m = 0;
  for (const TreeQpNode& n : nodes) m += static_cast<int>(n.soft.size());
  return m;
}

double Objective(const TreeQp& qp, const TreeQpSolution& x) {
  const std::vector<char> has_children = qp.HasChildren();
  double f = 0.0;
  size_t k = 0;
  for (size_t i = 0; i < qp.nodes.size(); ++i) {
    const TreeQpNode& n = qp.nodes[i];
    f += 0.5 * x.z[i].dot(n.Q * x.z[i]) + n.q.dot(x.z[i]);
    if (has_children[i]) f += 0.5 * x.u[i].dot(n.R * x.u[i]) + n.r.dot(x.u[i]);
    for (const SoftRow& row : n.soft) {
      if (i > 0) f += row.penalty * x.slack[k];
      ++k;
    }
  }
  return f;
}

double MaxViolation(const TreeQp& qp, const TreeQpSolution& x) {
  const std::vector<char> has_children = qp.HasChildren();
  double v = (x.z[0] - qp.z0).lpNorm<Eigen::Infinity>();
  size_t k = 0;
  for (size_t i = 0; i < qp.nodes.size(); ++i) {
    const TreeQpNode& n = qp.nodes[i];
    if (i > 0) {
      const int p = n.parent;
      v = std::max(v, (x.z[i] - n.A * x.z[p] - n.B * x.u[p] - n.c).lpNorm<Eigen::Infinity>());
      v = std::max(v, (n.z_lower - x.z[i]).maxCoeff());
      v = std::max(v, (x.z[i] - n.z_upper).maxCoeff());
    }
    if (has_children[i]) {
      v = std::max(v, (n.u_lower - x.u[i]).maxCoeff());
      v = std::max(v, (x.u[i] - n.u_upper).maxCoeff());
    }
    for (const SoftRow& row : n.soft) {
      if (i > 0) {
        v = std::max(v, -x.slack[k]);
        v = std::max(v, row.g.dot(x.z[i]) - row.h - x.slack[k]);
      }
      ++k;
    }
  }
  return std::max(v, 0.0);
}

void SetOptimalSlacks(const TreeQp& qp, TreeQpSolution* x) {
  x->slack.resize(qp.NumSoftRows());
  size_t k = 0;
  for (size_t i = 0; i < qp.nodes.size(); ++i)
    for (const SoftRow& row : qp.nodes[i].soft)
      x->slack[k++] = i > 0 ? std::max(0.0, row.g.dot(x->z[i]) - row.h) : 0.0;
}

const char* ToString(TreeQpStatus status) {
  switch (status) {
    case TreeQpStatus::kConverged: return "converged";
    case TreeQpStatus::kMaxIterations: return "max_iterations";
    case TreeQpStatus::kNumericalFailure: return "numerical_failure";
  }
  return "unknown";
}

std::string TreeQpSummary::BriefReport() const {
  char buf[256];
  std::snprintf(buf, sizeof(buf),
                "%s after %d iterations: objective %.9g, primal %.2e, dual %.2e, mu %.2e, "
                "%.3f ms%s%s",
                ToString(status), iterations, objective, primal_residual, dual_residual,
                complementarity, 1e3 * solve_time_s, message.empty() ? "" : ": ",
                message.c_str());
  return buf;
}

bool TreeQpOptions::IsValid(std::string* why) const {
  if (max_iterations < 1) return Fail(why, "max_iterations: must be >= 1");
  if (!(tolerance > 0)) return Fail(why, "tolerance: must be > 0");
  if (!(step_fraction > 0 && step_fraction < 1)) return Fail(why, "step_fraction: in (0, 1)");
  if (!(min_initial_slack > 0)) return Fail(why, "min_initial_slack: must be > 0");
  if (stall_iterations < 1) return Fail(why, "stall_iterations: must be >= 1");
  if (!(initial_mu > 0) || !std::isfinite(initial_mu))
    return Fail(why, "initial_mu: must be finite and > 0");
  return true;
}

// ----------------------------------------------------------------------------- solver

namespace {
// NB: the box entries kept, the last NB of v = (z, u) (Core).
template <int NB>
struct NodeWork {
  using VecB = Eigen::Matrix<double, NB, 1>;
  StateVector z, dz, lam, res, rdz;
  InputVector u, du, rdu;
  // Boxes on the last NB entries of v = (z, u): slacks t, duals y, masks (1 = finite
  // bound), steps.
  VecB lo, up, act_lo, act_up, tl, yl, tu, yu, dtl, dyl, dtu, dyu, adtl, adyl, adtu, adyu;
  // wl = yl / tl, inv_tl = 1 / tl, inv_yl = 1 / yl (0 where masked; Factor).
  VecB rpl, rpu, wl, wu, inv_tl, inv_tu, inv_yl, inv_yu;
  // Riccati factor and accumulators.
  StateMatrix Qt, P, Hzz;
  InputMatrix Huu, Huu_inv;
  Eigen::Matrix<double, kNu, kNx> Huz, K;
  StateVector qt, gz, p;
  InputVector rt, gu, k;
  // The node's soft rows are SoftArrays entries [soft_begin, soft_end). When they touch at
  // most four state columns (cols; the planner's: x, y, v, heading) they are kept as
  // 4-vectors (SoftArrays::g4), so every row costs 4-element work instead of 6.
  int soft_begin = 0, soft_end = 0;
  bool compact = false;
  int cols[4] = {0, 1, 2, 3};
  bool has_children = false;
  bool accumulated = false;  // Factor: Hzz, Huz, Huu hold a child's terms
};
// The soft rows g' z <= h + s, s >= 0 of every node, as a structure of arrays (one entry per
// row, node by node). What a row's step needs of its node (g' z, g' dz, and the sums of g
// times a row term into the node's gradient and Hessian) is taken node by node; everything
// else, with all the divisions, is one vectorised array expression over the rows.
// Per row: slack s (dual y2, s >= 0) and the row's own slack t1 (dual y1), their steps, the
// affine (predictor) steps a*, residual rp1, 1 / t1 and 1 / s, the condensed weights
// w1 = y1 / t1, w2 = y2 / s, inv12 = 1 / (w1 + w2), omega = w1 w2 inv12, and the Newton
// right-hand-side terms.
struct SoftArrays {
  std::vector<Eigen::Vector4d> g4;  // the row on NodeWork::cols (compact nodes)
  Eigen::ArrayXd h, penalty, s, t1, y1, y2, ds, dt1, dy1, dy2, ads, adt1, ady1, ady2;
  Eigen::ArrayXd rp1, inv_t1, inv_s, inv_y1, inv_y2, w1, w2, inv12, omega, beta1, gamma, rc2, gd, coef;
  // Rows [0, size) are in use; the arrays keep their largest size (an Eigen resize to another
  // size reallocates), so a solve allocates only when a QP has more rows than any before.
  // Rows [live_begin, size) belong to nodes > 0 (Live); the root's rows, before, are ignored.
  int size = 0, live_begin = 0;
  int live() const { return size - live_begin; }
  Eigen::ArrayXd::SegmentReturnType Live(Eigen::ArrayXd& x) const { return x.segment(live_begin, live()); }
  Eigen::ArrayXd::ConstSegmentReturnType Live(const Eigen::ArrayXd& x) const {
    return x.segment(live_begin, live());
  }
  void Resize(int n) {
    size = n;
    if (n <= static_cast<int>(h.size())) return;
    g4.resize(n);
    for (Eigen::ArrayXd* a : {&h, &penalty, &s, &t1, &y1, &y2, &ds, &dt1, &dy1, &dy2, &ads, &adt1,
                              &ady1, &ady2, &rp1, &inv_t1, &inv_s, &inv_y1, &inv_y2, &w1, &w2, &inv12, &omega, &beta1,
                              &gamma, &rc2, &gd, &coef})
      a->resize(n);
  }
};
// Best iterate seen (smallest scaled KKT error) and the rolling error history, so that a
// stalled solve returns its best point instead of its last.
struct BestPoint {
  std::vector<StateVector> z;
  std::vector<InputVector> u;
  Eigen::ArrayXd s;
  double error = kInf, primal = 0, dual = 0, mu = 0;
  int iteration = 0;
};
}  // namespace

struct TreeQpSolver::Workspace {
  std::vector<NodeWork<8>> work8;
  std::vector<NodeWork<4>> work4;
  template <int NB>
  std::vector<NodeWork<NB>>& Work() {
    if constexpr (NB == 8) return work8;
    else return work4;
  }
  SoftArrays soft;
  BestPoint best;
  std::vector<double> stall_history;
  int num_complementarity = 0;
};

TreeQpSolver::TreeQpSolver(TreeQpOptions options)
    : options_(options), ws_(std::make_unique<Workspace>()) {}
TreeQpSolver::~TreeQpSolver() = default;
TreeQpSolver::TreeQpSolver(TreeQpSolver&&) noexcept = default;
TreeQpSolver& TreeQpSolver::operator=(TreeQpSolver&&) noexcept = default;

namespace {

// Columns a node's soft rows touch; returns false when more than four.
bool CompactColumns(const TreeQpNode& node, int cols[4]) {
  unsigned mask = 0;
  for (const SoftRow& row : node.soft)
    for (int j = 0; j < kNx; ++j)
      if (row.g[j] != 0.0) mask |= 1u << j;
  int n = 0;
  for (int j = 0; j < kNx; ++j)
    if (mask & (1u << j)) {
      if (n == 4) return false;
      cols[n++] = j;
    }
  // Pad with untouched columns (their entries are zero).
  for (int j = 0; j < kNx && n < 4; ++j)
    if (!(mask & (1u << j))) cols[n++] = j;
  return true;
}

inline Eigen::Vector4d Pick(const StateVector& v, const int cols[4]) {
  return {v[cols[0]], v[cols[1]], v[cols[2]], v[cols[3]]};
}

// Largest step in (0, 1] keeping x + alpha dx >= 0 over the live rows (entries with dx >= 0
// do not limit), from inv_x = 1 / x (x > 0): 1 / max(1, max -dx / x).
inline double StepLimit(const SoftArrays& sa, const Eigen::ArrayXd& inv_x, const Eigen::ArrayXd& dx) {
  if (sa.live() <= 0) return 1.0;
  return 1.0 / std::max(1.0, (-sa.Live(dx) * sa.Live(inv_x)).maxCoeff());
}

// Inverse of a symmetric positive definite 2x2 matrix; false when it is not.
inline bool InvertSpd2(const InputMatrix& h, InputMatrix* inv) {
  const double a = h(0, 0), b = 0.5 * (h(0, 1) + h(1, 0)), d = h(1, 1);
  const double det = a * d - b * b;
  if (!(a > 0) || !(det > 1e-300 * std::max(1.0, a * d)) || !std::isfinite(det)) return false;
  (*inv) << d / det, -b / det, -b / det, a / det;
  return true;
}

}  // namespace

template <int NB>
struct TreeQpSolver::Core {
  using VecB = Eigen::Matrix<double, NB, 1>;
  using NodeWorkB = NodeWork<NB>;
  static constexpr int O = kNx + kNu - NB;  // the first box entry of v = (z, u)
  static constexpr int NZ = kNx - O;        // box entries in z (its last NZ)
  static_assert(NZ >= 0 && NZ <= kNx, "the box entries include the whole input");
  Workspace* ws_;
  const TreeQpOptions& options_;
  std::vector<NodeWorkB>& work;

  TreeQpSummary Solve(const TreeQp& qp, TreeQpSolution* solution, const TreeQpSolution* initial);
  void Initialize(const TreeQp& qp, const TreeQpSolution* initial);
  // Residuals; returns mu. Fills primal/dual residual norms.
  double ComputeResiduals(const TreeQp& qp, double* primal, double* dual);
  bool Factor(const TreeQp& qp);
  // Solves the Newton system for complementarity targets (t*y - sigma_mu [+ affine term]).
  void SolveNewton(const TreeQp& qp, double sigma_mu, bool corrector);
  double MaxStep() const;
};

template <int NB>
void TreeQpSolver::Core<NB>::Initialize(const TreeQp& qp, const TreeQpSolution* initial) {
  const size_t n = qp.nodes.size();
  work.resize(n);
  const std::vector<char> has_children = qp.HasChildren();
  const bool use_initial = initial && initial->z.size() == n && initial->u.size() == n;
  const double t0 = options_.min_initial_slack;
  const double mu0 = options_.initial_mu;
  ws_->num_complementarity = 0;
  int soft_count = 0;
  for (size_t i = 0; i < n; ++i) soft_count += static_cast<int>(qp.nodes[i].soft.size());
  SoftArrays& sa = ws_->soft;
  sa.Resize(soft_count);
  sa.live_begin = static_cast<int>(qp.nodes[0].soft.size());
  int k = 0;
  for (size_t i = 0; i < n; ++i) {
    const TreeQpNode& node = qp.nodes[i];
    NodeWorkB& w = work[i];
    w.has_children = has_children[i];
    w.compact = CompactColumns(node, w.cols);
    // Primal start: the hint, else a rollout of the dynamics with zero input.
    if (use_initial) {
      w.z = initial->z[i];
      w.u = w.has_children ? initial->u[i] : InputVector::Zero();
    } else {
      w.u.setZero();
      w.z = i == 0 ? qp.z0
                   : StateVector(node.A * work[node.parent].z + node.B * work[node.parent].u +
                                 node.c);
    }
    if (i == 0) w.z = qp.z0;
    w.lam.setZero();
    // Boxes (ignored at the root and for the input of leaves).
    w.lo.template head<NZ>() = node.z_lower.template tail<NZ>();
    w.up.template head<NZ>() = node.z_upper.template tail<NZ>();
    w.lo.template tail<kNu>() = node.u_lower;
    w.up.template tail<kNu>() = node.u_upper;
    VecB v;
    v.template head<NZ>() = w.z.template tail<NZ>();
    v.template tail<kNu>() = w.u;
    for (int j = 0; j < NB; ++j) {
      const bool var_exists = (j < NZ) ? i > 0 : w.has_children;
      w.act_lo[j] = (var_exists && std::isfinite(w.lo[j])) ? 1.0 : 0.0;
      w.act_up[j] = (var_exists && std::isfinite(w.up[j])) ? 1.0 : 0.0;
      // Start strictly inside the box when both bounds exist.
      if (w.act_lo[j] > 0 && w.act_up[j] > 0) {
        const double width = w.up[j] - w.lo[j];
        const double m = std::min(t0, 0.25 * width);
        v[j] = std::clamp(v[j], w.lo[j] + m, w.up[j] - m);
      }
      w.tl[j] = w.act_lo[j] > 0 ? std::max(v[j] - w.lo[j], t0) : 1.0;
      w.tu[j] = w.act_up[j] > 0 ? std::max(w.up[j] - v[j], t0) : 1.0;
      // Duals on the central path of mu0 (t y = mu0), capped at 1.
      w.yl[j] = w.act_lo[j] * std::min(1.0, mu0 / w.tl[j]);
      w.yu[j] = w.act_up[j] * std::min(1.0, mu0 / w.tu[j]);
      ws_->num_complementarity += static_cast<int>(w.act_lo[j] + w.act_up[j]);
    }
    w.u = v.template tail<kNu>();
    if (i > 0) w.z.template tail<NZ>() = v.template head<NZ>();
    // Inactive bounds (infinite, or of a variable that does not exist) become 0: the masked
    // residuals stay finite (inf * 0 would be NaN).
    for (int j = 0; j < NB; ++j) {
      if (w.act_lo[j] == 0) w.lo[j] = 0;
      if (w.act_up[j] == 0) w.up[j] = 0;
    }
    w.soft_begin = k;
    for (const SoftRow& row : node.soft) {
      sa.g4[k] = w.compact ? Eigen::Vector4d(row.g[w.cols[0]], row.g[w.cols[1]], row.g[w.cols[2]], row.g[w.cols[3]])
                           : Eigen::Vector4d::Zero();
      sa.h[k] = row.h;
      sa.penalty[k] = row.penalty;
      // Dual feasible for the slack's own row (y1 + y2 = penalty) and near the central path
      // of mu0: a row far from active starts with a small multiplier y1 and a small slack s.
      const double viol = row.g.dot(w.z) - row.h;
      sa.t1[k] = std::max(-viol, t0);
      sa.y1[k] = std::min(0.5 * row.penalty, mu0 / sa.t1[k]);
      sa.y2[k] = row.penalty - sa.y1[k];
      sa.s[k] = std::max(viol, 0.0) + std::max(mu0 / sa.y2[k], 1e-3 * t0);
      if (i > 0) ws_->num_complementarity += 2;
      ++k;
    }
    w.soft_end = k;
  }
}

template <int NB>
double TreeQpSolver::Core<NB>::ComputeResiduals(const TreeQp& qp, double* primal, double* dual) {
  const size_t n = qp.nodes.size();
  double rp = 0.0, rd = 0.0, comp = 0.0;
  for (size_t i = 0; i < n; ++i) {
    NodeWorkB& w = work[i];
    const TreeQpNode& node = qp.nodes[i];
    // Dynamics residual res = z - A z_p - B u_p - c (root: z - z0).
    if (i == 0) {
      w.res = w.z - qp.z0;
    } else {
      const NodeWorkB& p = work[node.parent];
      w.res = w.z - node.c;
      w.res.noalias() -= node.A * p.z;
      w.res.noalias() -= node.B * p.u;
    }
    rp = std::max(rp, w.res.template lpNorm<Eigen::Infinity>());
    // Gradient without the equality multipliers.
    w.rdz = node.q;
    w.rdz.noalias() += node.Q * w.z;
    if (w.has_children) {
      w.rdu = node.r;
      w.rdu.noalias() += node.R * w.u;
    } else {
      w.rdu.setZero();
    }
    VecB v;
    v.template head<NZ>() = w.z.template tail<NZ>();
    v.template tail<kNu>() = w.u;
    // Inactive entries: act = 0 and t = 1, y = 0 stay untouched, and their bounds were set
    // to 0 (Initialize), so the masks suffice.
    w.rpl = (w.lo - v + w.tl).cwiseProduct(w.act_lo);
    w.rpu = (v + w.tu - w.up).cwiseProduct(w.act_up);
    rp = std::max({rp, w.rpl.template lpNorm<Eigen::Infinity>(), w.rpu.template lpNorm<Eigen::Infinity>()});
    const VecB ybox = w.yu.cwiseProduct(w.act_up) - w.yl.cwiseProduct(w.act_lo);
    w.rdz.template tail<NZ>() += ybox.template head<NZ>();
    w.rdu += ybox.template tail<kNu>();
    comp += w.tl.cwiseProduct(w.yl).dot(w.act_lo) + w.tu.cwiseProduct(w.yu).dot(w.act_up);
    if (i == 0) continue;
    // Soft rows: rp1 = g' z - s - h + t1, and their multipliers' share g y1 of the gradient.
    const int b = w.soft_begin, m = w.soft_end - w.soft_begin;
    if (m == 0) continue;
    SoftArrays& sa = ws_->soft;
    if (w.compact) {
      const Eigen::Vector4d z4 = Pick(w.z, w.cols);
      Eigen::Vector4d grad = Eigen::Vector4d::Zero();
      for (int k = b; k < b + m; ++k) {
        sa.rp1[k] = sa.g4[k].dot(z4) - sa.s[k] - sa.h[k] + sa.t1[k];
        grad += sa.g4[k] * sa.y1[k];
      }
      for (int a = 0; a < 4; ++a) w.rdz[w.cols[a]] += grad[a];
    } else {
      for (int k = b; k < b + m; ++k) {
        const SoftRow& row = node.soft[k - b];
        sa.rp1[k] = row.g.dot(w.z) - sa.s[k] - sa.h[k] + sa.t1[k];
        w.rdz += row.g.transpose() * sa.y1[k];
      }
    }
    rp = std::max(rp, sa.rp1.segment(b, m).abs().maxCoeff());
  }
  {
    // The slacks' own dual rows (penalty = y1 + y2) and complementarity, rows of nodes > 0.
    const SoftArrays& sa = ws_->soft;
    if (sa.live() > 0) {
      rd = std::max(rd, (sa.Live(sa.penalty) - sa.Live(sa.y1) - sa.Live(sa.y2)).abs().maxCoeff());
      comp += (sa.Live(sa.t1) * sa.Live(sa.y1) + sa.Live(sa.s) * sa.Live(sa.y2)).sum();
    }
  }
  // Equality multipliers eliminated: choose lam so that every z-row of the Lagrangian
  // gradient vanishes (leaves to root: lam_i = -rdz_i + sum_children A' lam_c); what remains
  // is the u-rows' residual rdu_i - sum_children B' lam_c (and the slack rows above).
  for (size_t i = 0; i < n; ++i) {
    work[i].lam = -work[i].rdz;
    work[i].gu = work[i].rdu;  // scratch
  }
  for (size_t i = n - 1; i >= 1; --i) {
    const TreeQpNode& node = qp.nodes[i];
    NodeWorkB& p = work[node.parent];
    p.lam.noalias() += node.A.transpose() * work[i].lam;
    p.gu.noalias() -= node.B.transpose() * work[i].lam;
  }
  for (size_t i = 0; i < n; ++i)
    if (work[i].has_children) rd = std::max(rd, work[i].gu.template lpNorm<Eigen::Infinity>());
  *primal = rp;
  *dual = rd;
  return ws_->num_complementarity > 0 ? comp / ws_->num_complementarity : 0.0;
}

template <int NB>
bool TreeQpSolver::Core<NB>::Factor(const TreeQp& qp) {
  const size_t n = qp.nodes.size();
  // A node's accumulators (Hzz, Huz, Huu) are set by its first child processed (children
  // come after their parent, and are processed first), added to by the others.
  for (size_t i = 0; i < n; ++i) work[i].accumulated = false;
  // The soft rows' condensed weights: eliminating s, t1 and their duals leaves
  // omega = w1 w2 / (w1 + w2) on g g' (rows of nodes > 0).
  SoftArrays& sa = ws_->soft;
  if (sa.live() > 0) {
    auto L = [&sa](Eigen::ArrayXd& x) { return sa.Live(x); };
    L(sa.inv_t1) = L(sa.t1).inverse();
    L(sa.inv_s) = L(sa.s).inverse();
    L(sa.inv_y1) = L(sa.y1).inverse();
    L(sa.inv_y2) = L(sa.y2).inverse();
    L(sa.w1) = L(sa.y1) * L(sa.inv_t1);
    L(sa.w2) = L(sa.y2) * L(sa.inv_s);
    L(sa.inv12) = (L(sa.w1) + L(sa.w2)).inverse();
    L(sa.omega) = L(sa.w1) * L(sa.w2) * L(sa.inv12);
  }
  for (size_t ii = n; ii-- > 0;) {
    NodeWorkB& w = work[ii];
    const TreeQpNode& node = qp.nodes[ii];
    w.inv_tl = w.tl.cwiseInverse().cwiseProduct(w.act_lo);
    w.inv_tu = w.tu.cwiseInverse().cwiseProduct(w.act_up);
    w.wl = w.yl.cwiseProduct(w.inv_tl);
    w.wu = w.yu.cwiseProduct(w.inv_tu);
    w.inv_yl = (w.act_lo.array() > 0).select(w.yl.array().inverse(), 0.0);
    w.inv_yu = (w.act_up.array() > 0).select(w.yu.array().inverse(), 0.0);
    const VecB wbox = w.wl + w.wu;
    w.Qt = node.Q;
    w.Qt.diagonal().template tail<NZ>() += wbox.template head<NZ>();
    const int b = w.soft_begin, m = w.soft_end - w.soft_begin;
    if (ii > 0 && m > 0) {
      // sum_k omega_k g_k g_k'
      if (w.compact) {
        Eigen::Matrix4d S = Eigen::Matrix4d::Zero();
        for (int k = b; k < b + m; ++k) S.noalias() += (sa.omega[k] * sa.g4[k]) * sa.g4[k].transpose();
        for (int a = 0; a < 4; ++a)
          for (int c = 0; c < 4; ++c) w.Qt(w.cols[a], w.cols[c]) += S(a, c);
      } else {
        for (int k = b; k < b + m; ++k) {
          const StateRow& g = node.soft[k - b].g;
          w.Qt.noalias() += sa.omega[k] * g.transpose() * g;
        }
      }
    }
    if (w.has_children)
      w.Hzz += w.Qt;
    else
      w.Hzz = w.Qt;
    if (w.has_children) {
      w.Huu += node.R;
      w.Huu.diagonal() += wbox.template tail<kNu>();
      if (!InvertSpd2(w.Huu, &w.Huu_inv)) return false;
      w.K.noalias() = -w.Huu_inv * w.Huz;
      w.P = w.Hzz;
      w.P.noalias() += w.Huz.transpose() * w.K;
    } else {
      w.P = w.Hzz;
    }
    w.P = 0.5 * (w.P + w.P.transpose()).eval();
    if (!w.P.allFinite()) return false;
    if (ii > 0) {
      NodeWorkB& p = work[node.parent];
      StateMatrix PA;
      PA.noalias() = w.P * node.A;
      ControlMatrix PB;
      PB.noalias() = w.P * node.B;
      if (p.accumulated) {
        p.Hzz.noalias() += node.A.transpose() * PA;
        p.Huz.noalias() += node.B.transpose() * PA;
        p.Huu.noalias() += node.B.transpose() * PB;
      } else {
        p.Hzz.noalias() = node.A.transpose() * PA;
        p.Huz.noalias() = node.B.transpose() * PA;
        p.Huu.noalias() = node.B.transpose() * PB;
        p.accumulated = true;
      }
    }
  }
  return true;
}

template <int NB>
void TreeQpSolver::Core<NB>::SolveNewton(const TreeQp& qp, double sigma_mu, bool corrector) {
  const size_t n = qp.nodes.size();
  // Condensed right-hand sides and backward pass.
  for (size_t i = 0; i < n; ++i) {
    work[i].gz.setZero();
    work[i].gu.setZero();
  }
  // Soft rows (nodes > 0): complementarity residuals r_c1 = t1 y1 - sigma mu, r_c2 = s y2 -
  // sigma mu (+ the affine steps' products); beta1 = (y1 r_p1 - r_c1) / t1, gamma = -(penalty -
  // y1 - y2) + beta1 - r_c2 / s; the row's right-hand side coef = beta1 - w1 gamma / (w1 + w2).
  SoftArrays& sa = ws_->soft;
  auto seg = [&sa](Eigen::ArrayXd& x) { return sa.Live(x); };
  if (sa.live() > 0) {
    if (corrector) {
      seg(sa.beta1) = seg(sa.t1) * seg(sa.y1) - sigma_mu + seg(sa.adt1) * seg(sa.ady1);  // r_c1
      seg(sa.rc2) = seg(sa.s) * seg(sa.y2) - sigma_mu + seg(sa.ads) * seg(sa.ady2);
    } else {
      seg(sa.beta1) = seg(sa.t1) * seg(sa.y1) - sigma_mu;
      seg(sa.rc2) = seg(sa.s) * seg(sa.y2) - sigma_mu;
    }
    seg(sa.beta1) = (seg(sa.y1) * seg(sa.rp1) - seg(sa.beta1)) * seg(sa.inv_t1);
    seg(sa.gamma) = seg(sa.y1) + seg(sa.y2) - seg(sa.penalty) + seg(sa.beta1) - seg(sa.rc2) * seg(sa.inv_s);
    seg(sa.coef) = seg(sa.beta1) - seg(sa.w1) * seg(sa.gamma) * seg(sa.inv12);
  }
  for (size_t ii = n; ii-- > 0;) {
    NodeWorkB& w = work[ii];
    const TreeQpNode& node = qp.nodes[ii];
    // Complementarity residuals r_c = t y (+ dt_aff dy_aff) - sigma mu; beta = (y r_p - r_c)/t.
    VecB rcl = w.tl.cwiseProduct(w.yl) - VecB::Constant(sigma_mu);
    VecB rcu = w.tu.cwiseProduct(w.yu) - VecB::Constant(sigma_mu);
    if (corrector) {
      rcl += w.adtl.cwiseProduct(w.adyl);
      rcu += w.adtu.cwiseProduct(w.adyu);
    }
    const VecB bl = (w.yl.cwiseProduct(w.rpl) - rcl).cwiseProduct(w.inv_tl);
    const VecB bu = (w.yu.cwiseProduct(w.rpu) - rcu).cwiseProduct(w.inv_tu);
    // Stored for the recovery of the box steps.
    w.dtl = bl;
    w.dtu = bu;
    const VecB box = bu - bl;
    w.qt = w.rdz;
    w.qt.template tail<NZ>() += box.template head<NZ>();
    w.rt = w.rdu + box.template tail<kNu>();
    if (ii > 0 && w.soft_end > w.soft_begin) {
      const int b = w.soft_begin, m = w.soft_end - w.soft_begin;
      if (w.compact) {
        Eigen::Vector4d acc = Eigen::Vector4d::Zero();
        for (int k = b; k < b + m; ++k) acc += sa.g4[k] * sa.coef[k];
        for (int a = 0; a < 4; ++a) w.qt[w.cols[a]] += acc[a];
      } else {
        for (int k = b; k < b + m; ++k) w.qt += node.soft[k - b].g.transpose() * sa.coef[k];
      }
    }
    const StateVector gz = w.qt + w.gz;
    if (w.has_children) {
      const InputVector gu = w.rt + w.gu;
      w.k.noalias() = -w.Huu_inv * gu;
      w.p = gz;
      w.p.noalias() += w.K.transpose() * gu;
    } else {
      w.p = gz;
    }
    if (ii > 0) {
      NodeWorkB& p = work[node.parent];
      StateVector v = w.p;
      v.noalias() -= w.P * w.res;
      p.gz.noalias() += node.A.transpose() * v;
      p.gu.noalias() += node.B.transpose() * v;
    }
  }
  // Forward pass.
  for (size_t i = 0; i < n; ++i) {
    NodeWorkB& w = work[i];
    const TreeQpNode& node = qp.nodes[i];
    if (i == 0) {
      w.dz = -w.res;
    } else {
      const NodeWorkB& p = work[node.parent];
      w.dz = -w.res;
      w.dz.noalias() += node.A * p.dz;
      w.dz.noalias() += node.B * p.du;
    }
    if (w.has_children) {
      w.du = w.k;
      w.du.noalias() += w.K * w.dz;
    } else {
      w.du.setZero();
    }
    // Box steps: lower a = -e_j: dt = -r_p + dv, dy = beta - w dv; upper: dt = -r_p - dv,
    // dy = beta + w dv.
    VecB dv;
    dv.template head<NZ>() = w.dz.template tail<NZ>();
    dv.template tail<kNu>() = w.du;
    const VecB bl = w.dtl, bu = w.dtu;
    w.dtl = (-w.rpl + dv).cwiseProduct(w.act_lo);
    w.dyl = (bl - w.wl.cwiseProduct(dv)).cwiseProduct(w.act_lo);
    w.dtu = (-w.rpu - dv).cwiseProduct(w.act_up);
    w.dyu = (bu + w.wu.cwiseProduct(dv)).cwiseProduct(w.act_up);
    // The rows' g' dz (their steps follow below, row by row).
    if (i > 0 && w.soft_end > w.soft_begin) {
      const int b = w.soft_begin, m = w.soft_end - w.soft_begin;
      if (w.compact) {
        const Eigen::Vector4d dz4 = Pick(w.dz, w.cols);
        for (int k = b; k < b + m; ++k) sa.gd[k] = sa.g4[k].dot(dz4);
      } else {
        for (int k = b; k < b + m; ++k) sa.gd[k] = node.soft[k - b].g.dot(w.dz);
      }
    }
  }
  // Soft-row steps: ds = (w1 g'dz + gamma) / (w1 + w2), dt1 = -r_p1 - (g'dz - ds),
  // dy1 = beta1 + w1 (g'dz - ds), dy2 = -r_c2 / s - w2 ds.
  if (sa.live() > 0) {
    seg(sa.ds) = (seg(sa.w1) * seg(sa.gd) + seg(sa.gamma)) * seg(sa.inv12);
    seg(sa.dt1) = -seg(sa.rp1) - (seg(sa.gd) - seg(sa.ds));
    seg(sa.dy1) = seg(sa.beta1) + seg(sa.w1) * (seg(sa.gd) - seg(sa.ds));
    seg(sa.dy2) = -seg(sa.rc2) * seg(sa.inv_s) - seg(sa.w2) * seg(sa.ds);
  }
}

template <int NB>
double TreeQpSolver::Core<NB>::MaxStep() const {
  // The largest ratio -dx / x over every slack and dual x (> 0) with its step dx; the step
  // is 1 / that, at most 1. Inactive box entries have zero steps and inverses (masked), so
  // they never limit it.
  double ratio = 1.0;
  for (const NodeWorkB& w : work)
    ratio = std::max({ratio, (-w.dtl.array() * w.inv_tl.array()).maxCoeff(),
                      (-w.dyl.array() * w.inv_yl.array()).maxCoeff(),
                      (-w.dtu.array() * w.inv_tu.array()).maxCoeff(),
                      (-w.dyu.array() * w.inv_yu.array()).maxCoeff()});
  const SoftArrays& sa = ws_->soft;
  return std::min({1.0 / ratio, StepLimit(sa, sa.inv_s, sa.ds), StepLimit(sa, sa.inv_t1, sa.dt1),
                   StepLimit(sa, sa.inv_y1, sa.dy1), StepLimit(sa, sa.inv_y2, sa.dy2)});
}

template <int NB>
TreeQpSummary TreeQpSolver::Core<NB>::Solve(const TreeQp& qp, TreeQpSolution* solution,
                                            const TreeQpSolution* initial) {
  const auto start = std::chrono::steady_clock::now();
  TreeQpSummary summary;
  std::string why;
  if (!options_.IsValid(&why) || !qp.IsValid(&why)) {
    summary.message = why;
    return summary;
  }
  Initialize(qp, initial);
  const size_t n = qp.nodes.size();
  const double tol = options_.tolerance;
  // Residuals are judged relative to the size of the data (as OSQP and Ipopt do).
  double primal_scale = 1.0 + qp.z0.lpNorm<Eigen::Infinity>(), dual_scale = 1.0;
  for (const TreeQpNode& node : qp.nodes) {
    primal_scale = std::max(primal_scale, node.c.lpNorm<Eigen::Infinity>());
    dual_scale = std::max({dual_scale, node.q.lpNorm<Eigen::Infinity>(),
                           node.r.lpNorm<Eigen::Infinity>()});
    for (const SoftRow& row : node.soft) {
      primal_scale = std::max(primal_scale, std::abs(row.h));
      dual_scale = std::max(dual_scale, row.penalty);
    }
  }
  ws_->best.error = kInf;
  ws_->best.z.resize(n);
  ws_->best.u.resize(n);
  if (ws_->best.s.size() < ws_->soft.size) ws_->best.s.resize(ws_->soft.h.size());  // keeps its largest size
  std::vector<double>& history = ws_->stall_history;
  history.clear();
  summary.status = TreeQpStatus::kMaxIterations;
  double primal = 0, dual = 0, mu = 0;
  int iter = 0;
  bool stalled = false;
  for (;; ++iter) {
    mu = ComputeResiduals(qp, &primal, &dual);
    if (!std::isfinite(mu) || !std::isfinite(primal) || !std::isfinite(dual)) {
      summary.status = TreeQpStatus::kNumericalFailure;
      summary.message = "non-finite residual";
      break;
    }
    // Complementarity much tighter than the residuals: near degenerate (weakly active)
    // rows the primal error scales like sqrt(mu).
    if (primal <= tol * primal_scale && dual <= tol * dual_scale &&
        mu <= 1e-3 * tol * dual_scale) {
      summary.status = TreeQpStatus::kConverged;
      break;
    }
    // Keep the best iterate by its scaled KKT error; stop when it has stalled.
    const double error =
        std::max({primal / primal_scale, dual / dual_scale, 1e3 * mu / dual_scale});
    if (error < ws_->best.error) {
      ws_->best.error = error;
      ws_->best.primal = primal;
      ws_->best.dual = dual;
      ws_->best.mu = mu;
      ws_->best.iteration = iter;
      for (size_t i = 0; i < n; ++i) {
        ws_->best.z[i] = work[i].z;
        ws_->best.u[i] = work[i].u;
      }
      ws_->best.s.head(ws_->soft.size) = ws_->soft.s.head(ws_->soft.size);
    }
    history.push_back(ws_->best.error);
    const int window = options_.stall_iterations;
    if (iter >= 2 * window &&
        !(history.back() < 0.9 * history[history.size() - 1 - window])) {
      stalled = true;
      break;
    }
    if (iter >= options_.max_iterations) break;
    if (!Factor(qp)) {
      summary.status = TreeQpStatus::kNumericalFailure;
      summary.message = "Riccati factorisation failed";
      break;
    }
    // Predictor (affine scaling) step.
    SolveNewton(qp, 0.0, false);
    const double alpha_aff = std::min(1.0, MaxStep());
    double comp_aff = 0.0;
    for (NodeWorkB& w : work) {
      comp_aff += (w.tl + alpha_aff * w.dtl).cwiseProduct(w.yl + alpha_aff * w.dyl).dot(w.act_lo);
      comp_aff += (w.tu + alpha_aff * w.dtu).cwiseProduct(w.yu + alpha_aff * w.dyu).dot(w.act_up);
      w.adtl = w.dtl;
      w.adyl = w.dyl;
      w.adtu = w.dtu;
      w.adyu = w.dyu;
    }
    SoftArrays& sa = ws_->soft;
    auto seg = [&sa](Eigen::ArrayXd& x) { return sa.Live(x); };
    if (sa.live() > 0)
      comp_aff += ((seg(sa.t1) + alpha_aff * seg(sa.dt1)) * (seg(sa.y1) + alpha_aff * seg(sa.dy1)) +
                   (seg(sa.s) + alpha_aff * seg(sa.ds)) * (seg(sa.y2) + alpha_aff * seg(sa.dy2)))
                      .sum();
    // The affine steps are kept for the corrector, which writes every live step anew before
    // it reads one: the arrays trade places instead of being copied.
    sa.ads.swap(sa.ds);
    sa.adt1.swap(sa.dt1);
    sa.ady1.swap(sa.dy1);
    sa.ady2.swap(sa.dy2);
    const double mu_aff = ws_->num_complementarity > 0 ? comp_aff / ws_->num_complementarity : 0.0;
    const double ratio = mu > 0 ? mu_aff / mu : 0.0;
    const double sigma = std::clamp(ratio * ratio * ratio, 0.0, 1.0);
    // Corrector-centering step.
    SolveNewton(qp, sigma * mu, true);
    const double alpha = std::min(1.0, options_.step_fraction * MaxStep());
    for (size_t i = 0; i < n; ++i) {
      NodeWorkB& w = work[i];
      w.z += alpha * w.dz;
      if (w.has_children) w.u += alpha * w.du;
      w.tl += alpha * w.dtl;
      w.yl += alpha * w.dyl;
      w.tu += alpha * w.dtu;
      w.yu += alpha * w.dyu;
    }
    if (sa.live() > 0) {
      seg(sa.s) += alpha * seg(sa.ds);
      seg(sa.t1) += alpha * seg(sa.dt1);
      seg(sa.y1) += alpha * seg(sa.dy1);
      seg(sa.y2) += alpha * seg(sa.dy2);
    }
  }
  // Output: the last iterate when converged, else the best one seen.
  const bool use_best = summary.status != TreeQpStatus::kConverged && ws_->best.error < kInf;
  solution->z.resize(n);
  solution->u.resize(n);
  solution->slack.resize(ws_->soft.size);
  for (size_t i = 0; i < n; ++i) {
    const StateVector& z = use_best ? ws_->best.z[i] : work[i].z;
    const InputVector& u = use_best ? ws_->best.u[i] : work[i].u;
    solution->z[i] = z;
    solution->u[i] = work[i].has_children ? u : InputVector::Zero();
    for (int k = work[i].soft_begin; k < work[i].soft_end; ++k)
      solution->slack[k] = i > 0 ? std::max(0.0, use_best ? ws_->best.s[k] : ws_->soft.s[k]) : 0.0;
  }
  solution->z[0] = qp.z0;
  if (use_best && summary.status == TreeQpStatus::kMaxIterations) {
    primal = ws_->best.primal;
    dual = ws_->best.dual;
    mu = ws_->best.mu;
    char buf[96];
    std::snprintf(buf, sizeof(buf), "%s; best iterate %d returned",
                  stalled ? "stalled" : "iteration limit", ws_->best.iteration);
    summary.message = buf;
  }
  summary.iterations = iter;
  summary.primal_residual = primal;
  summary.dual_residual = dual;
  summary.complementarity = mu;
  summary.objective = Objective(qp, *solution);
  summary.solve_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

TreeQpSummary TreeQpSolver::Solve(const TreeQp& qp, TreeQpSolution* solution,
                                  const TreeQpSolution* initial) {
  // The four-entry layout when no node below the root bounds the first four state entries.
  bool tail = true;
  for (size_t i = 1; i < qp.nodes.size() && tail; ++i)
    for (int j = 0; j < kNx + kNu - 4; ++j)
      if (std::isfinite(qp.nodes[i].z_lower[j]) || std::isfinite(qp.nodes[i].z_upper[j])) tail = false;
  if (tail) return Core<4>{ws_.get(), options_, ws_->Work<4>()}.Solve(qp, solution, initial);
  return Core<8>{ws_.get(), options_, ws_->Work<8>()}.Solve(qp, solution, initial);
}

}  // namespace cogdrive::planner
