// Planner::Impl, part: The forecast seen by the planner: agent boxes and relevance, the
// mode tree (branches, pruning and merging), the tree layout and the nominal from the
// ego's own forecast.
#include "planner_impl.h"

namespace cogdrive::planner {

void Planner::Impl::PrepareForecast(const JointForecast& f) {
  M = static_cast<int>(f.agents.size());
  K = M > 0 ? f.NumModes() : 0;
  agent_boxes.resize(static_cast<size_t>(M) * K * (N + 1));
  for (int a = 0; a < M; ++a) {
    const AgentForecastTrack& track = f.agents[a];
    for (int k = 0; k < K; ++k) {
      const ForecastState held = f.At(a, k, opt.back_off_hold_s);
      for (int n = 0; n <= N; ++n) {
        // A mode that gives way (RightOfWay::Seen): no rows from then on, or, when it was
        // waiting, rows against where it stood then.
        const RightOfWay::View view = right_of_way.Seen(a, k, n * opt.dt_s);
        const ForecastState s = f.At(a, k, view.at_s);
        const ForecastState& sc =  // the back-off's covariance, held from back_off_hold_s on
            view.standing || view.at_s <= opt.back_off_hold_s ? s : held;
        AgentBox& ab = agent_boxes[(static_cast<size_t>(a) * K + k) * (N + 1) + n];
        ab.box = OrientedBox{Vec2{s.x, s.y} - origin, s.heading, track.length_m, track.width_m};
        ab.corners = ab.box.Corners();
        ab.reach = 0.5 * std::hypot(track.length_m, track.width_m);
        ab.speed = view.standing ? 0.0 : ForecastSpeed(f, a, k, n * opt.dt_s);
        ab.cov_xx = sc.cov_xx;
        ab.cov_xy = sc.cov_xy;
        ab.cov_yy = sc.cov_yy;
        ab.yields = !view.checked;
      }
    }
  }
  // Relevance: an agent matters when some mode brings its box, at some step, within
  // relevance_margin_m of the corridor (across the path) and of the stretch of it the ego
  // can reach by then (along the path: from behind the ego to v0 t + a_max t^2 / 2 ahead).
  // Irrelevant agents get no rows and do not keep modes apart; the independent check still
  // covers every agent. Agents are projected onto the nearest stretch of the whole path
  // (ProjectNearest): a local search from the path's start missed a car standing on the
  // exit leg of a sharp turn (08a8b0c9), which then had no rows and failed the check.
  relevant.assign(M, 0);
  int hint0 = ego_segment;
  const double s0 = ref.Project({0.0, 0.0}, &hint0).s;
  const double v0 = std::max(0.0, z_init[kV]);
  for (int a = 0; a < M; ++a) {
    for (int k = 0; k < K && !relevant[a]; ++k) {
      int hint = 0;
      for (int n = 0; n <= N && !relevant[a]; n += 2) {
        const AgentBox& ab = Agent(a, k, n);
        const double t = n * opt.dt_s;
        const double reach = std::min(v0 * t + 0.5 * opt.limits.max_acceleration * t * t,
                                      opt.limits.max_speed_mps * t);
        const ReferencePath::Point pr = ref.ProjectNearest(ab.box.center, &hint);
        const double margin = opt.relevance_margin_m + ab.reach + ego_reach;
        const bool across = pr.lateral <= pr.left + margin && -pr.lateral <= pr.right + margin;
        const bool along = pr.s >= s0 - margin && pr.s <= s0 + reach + margin;
        relevant[a] = across && along;
      }
    }
  }
}

void Planner::Impl::PrepareNominal(const EgoForecast& ef) {
  ego_forecast = ef.empty() ? nullptr : &ef;
  const size_t count = nodes.size();
  nominal_speed.assign(count, v_des);
  nominal_path_of.assign(count, -1);
  nominal_hint.assign(count, 0);
  nominal_paths.clear();
  if (!ego_forecast) return;
  // The mean covariance per step, held after back_off_hold_s (EgoLateralStd, every iterate).
  ego_cov.assign(N + 1, {0.0, 0.0, 0.0});
  for (int n = 1; n <= N; ++n) {
    const ForecastState m = ef.Mean(std::min(n * opt.dt_s, opt.back_off_hold_s));
    ego_cov[n] = {m.cov_xx, m.cov_xy, m.cov_yy};
  }
  const bool joint = static_cast<int>(ef.modes.size()) == K && K > 0;
  static const std::vector<int> kAll;
  auto subset_of = [&](int path) -> const std::vector<int>& {
    return path > 0 && joint ? branches[path - 1].modes : kAll;
  };
  const int num_paths = 1 + (joint ? static_cast<int>(branches.size()) : 0);
  std::vector<char> usable(num_paths, 0);
  std::vector<std::vector<double>> nominal_speed_of;
  for (int path = 0; path < num_paths; ++path) {
    Polyline line = {Vec2{0.0, 0.0}};
    double length = 0.0;
    bool inside = true;
    int hint = ego_segment;
    for (int n = 1; n <= N; ++n) {
      const ForecastState m = ef.Mean(n * opt.dt_s, subset_of(path));
      const Vec2 q = Vec2{m.x, m.y} - origin;
      length += Distance(q, line.back());
      line.push_back(q);
      const ReferencePath::Point pr = ref.Project(q, &hint);
      inside = inside && pr.lateral <= pr.left && -pr.lateral <= pr.right;
    }
    usable[path] = inside && length >= 2.0;
    nominal_speed_of.push_back(SpeedsAlong(line));
    nominal_paths.emplace_back();
    nominal_paths.back().Build(Corridor{line, {}, {}}, {0.0, 0.0}, 0.5, /*max_lateral_accel=*/0.0);
  }
  for (size_t i = 0; i < count; ++i) {
    const Node& node = nodes[i];
    const int path = node.branch >= 0 && joint ? node.branch + 1 : 0;
    if (usable[path]) nominal_path_of[i] = path;
    nominal_speed[i] = nominal_speed_of[path][std::min(node.step, N - 1)];
  }
}

void Planner::Impl::PrepareNudge(const JointForecast& f) {
  nudge_path = -1;
  constexpr double kSpacing = 1.0, kSpare = 0.2, kSlope = 0.2, kStanding = 1.0;
  const int S = static_cast<int>(ref.length() / kSpacing) + 1;
  if (S < 2 || M == 0) return;
  std::vector<double> lo(S, 0.0), hi(S, 0.0);  // required centre offset: >= lo > 0, <= hi < 0
  const double half = 0.5 * opt.geometry.width_m + opt.clearance_m + kSpare;
  // Held a pure-pursuit look-ahead (Controller) beyond the box each way: the tracking
  // controller cuts in towards its target point that far ahead.
  const double along = 0.5 * opt.geometry.length_m + kSpare + std::max(4.0, 1.2 * v_des);
  bool any = false;
  for (int a = 0; a < M; ++a) {
    if (!relevant[a]) continue;
    const std::vector<double>& p = f.agents[a].Probabilities(f.mode_probabilities);
    const int k = static_cast<int>(std::max_element(p.begin(), p.end()) - p.begin());
    const AgentBox& first = Agent(a, k, 0);
    if (Distance(first.box.center, Agent(a, k, N).box.center) > kStanding) continue;
    int hint = 0;
    const ReferencePath::Point pr = ref.ProjectNearest(first.box.center, &hint);
    const Vec2 tangent{pr.normal.y, -pr.normal.x};
    double lat_lo = kInf, lat_hi = -kInf, s_lo = kInf, s_hi = -kInf;
    for (const Vec2& c : first.corners) {
      lat_lo = std::min(lat_lo, Dot(c - pr.point, pr.normal));
      lat_hi = std::max(lat_hi, Dot(c - pr.point, pr.normal));
      s_lo = std::min(s_lo, pr.s + Dot(c - pr.point, tangent));
      s_hi = std::max(s_hi, pr.s + Dot(c - pr.point, tangent));
    }
    if (lat_lo >= half || lat_hi <= -half || s_hi < 0.0 || s_lo > ref.length()) continue;
    const double left = lat_hi + half, right = lat_lo - half;  // shifts that pass it
    const int i0 = std::max(0, static_cast<int>(std::floor((s_lo - along) / kSpacing)));
    const int i1 = std::min(S - 1, static_cast<int>(std::ceil((s_hi + along) / kSpacing)));
    for (int i = i0; i <= i1; ++i) {
      if (left <= -right) lo[i] = std::max(lo[i], left);
      else hi[i] = std::min(hi[i], right);
    }
    any = true;
  }
  if (!any) return;
  // Ramps in and out at kSlope, then one offset per sample (a squeeze from both sides: none).
  for (int pass = 0; pass < 2; ++pass)
    for (int j = 1; j < S; ++j) {
      const int i = pass == 0 ? j : S - 1 - j, prev = pass == 0 ? j - 1 : S - j;
      lo[i] = std::max(lo[i], lo[prev] - kSlope * kSpacing);
      hi[i] = std::min(hi[i], hi[prev] + kSlope * kSpacing);
    }
  Polyline line;
  int hint = 0;
  for (int i = 0; i < S; ++i) {
    const ReferencePath::Point pr = ref.Project(ref.PointAt(i * kSpacing), &hint);
    const double d = lo[i] > 0.0 && hi[i] < 0.0 ? 0.0 : lo[i] > 0.0 ? lo[i] : hi[i];
    line.push_back(pr.point + d * pr.normal);
  }
  nominal_paths.emplace_back();
  nominal_paths.back().Build(Corridor{line, {}, {}}, {0.0, 0.0}, 0.5, /*max_lateral_accel=*/0.0);
  nudge_path = static_cast<int>(nominal_paths.size()) - 1;
}

std::vector<double> Planner::Impl::SpeedsAlong(const Polyline& line) const {
  std::vector<double> v;
  for (size_t n = 0; n + 1 < line.size(); ++n)
    v.push_back(std::min(Distance(line[n + 1], line[n]) / opt.dt_s, opt.limits.max_speed_mps));
  return v;
}

double Planner::Impl::EgoLateralStd(int i, Vec2 n) const {
  const double t = std::min(nodes[i].step * opt.dt_s, opt.back_off_hold_s);
  if (!ego_forecast) return opt.ego_lateral_std_m + opt.ego_lateral_std_rate * t;
  if (nodes[i].step == 0) return 0.0;
  const std::array<double, 3>& c = ego_cov[nodes[i].step];
  const double var = n.x * n.x * c[0] + 2 * n.x * n.y * c[1] + n.y * n.y * c[2];
  return std::min(std::sqrt(std::max(var, 0.0)), opt.max_ego_lateral_std_m);
}

void Planner::Impl::SelectBranches(const JointForecast& f) {
  branches.clear();
  all_modes.resize(K);
  std::iota(all_modes.begin(), all_modes.end(), 0);
  if (K == 0) {
    branches.push_back({{}, 1.0});
    return;
  }
  std::vector<int> order = all_modes;
  std::stable_sort(order.begin(), order.end(), [&f](int a, int b) {
    return f.mode_probabilities[a] > f.mode_probabilities[b];
  });
  std::vector<int> representative;
  for (int k : order) {
    const double p = f.mode_probabilities[k];
    if (p < opt.min_mode_probability && !branches.empty()) continue;
    bool merged = false;
    for (size_t b = 0; b < branches.size() && !merged; ++b) {
      const int r = representative[b];
      double worst = 0.0;
      for (int a = 0; a < M && worst <= opt.merge_distance_m; ++a)
        for (int n = 1; n <= N && relevant[a]; ++n) {
          const AgentBox &bk = Agent(a, k, n), &br = Agent(a, r, n);
          const double dh = std::abs(WrapAngle(bk.box.heading - br.box.heading));
          worst = std::max({worst, Distance(bk.box.center, br.box.center) + 0.5 * bk.box.length_m * dh});
          if (worst > opt.merge_distance_m) break;
        }
      if (worst <= opt.merge_distance_m) {
        branches[b].modes.push_back(k);
        branches[b].probability += p;
        merged = true;
      }
    }
    if (!merged && static_cast<int>(branches.size()) < opt.max_branches) {
      branches.push_back({{k}, p});
      representative.push_back(k);
    }
  }
  double total = 0.0;
  for (const BranchInfo& b : branches) total += b.probability;
  for (BranchInfo& b : branches)
    b.probability = total > 0 ? b.probability / total : 1.0 / branches.size();
}

void Planner::Impl::BuildTree() {
  nodes.clear();
  for (int n = 0; n <= nb; ++n) nodes.push_back({n - 1, n, -1, 1.0});
  for (size_t b = 0; b < branches.size(); ++b)
    for (int n = nb + 1; n <= N; ++n) {
      const int parent = n == nb + 1 ? nb : static_cast<int>(nodes.size()) - 1;
      nodes.push_back({parent, n, static_cast<int>(b), branches[b].probability});
    }
  const size_t count = nodes.size();
  has_children.assign(count, 0);
  for (size_t i = 1; i < count; ++i) has_children[nodes[i].parent] = 1;
  hints.assign(count, ego_segment);
  qp.nodes.resize(count);
  qp_try.nodes.resize(count);
  // Zeros, not resize(): Eigen's fixed-size vectors are left uninitialised by a resize,
  // and a stale or garbage entry made a run's result depend on what the heap held before
  // (a scene simulated alone and inside a folder gave different runs; found by valgrind).
  z.assign(count, StateVector::Zero());
  u.assign(count, InputVector::Zero());
  z_try.assign(count, StateVector::Zero());
  u_try.assign(count, InputVector::Zero());
}

TrajectoryPoint Planner::Impl::PointOf(int i) const {
  TrajectoryPoint p;
  p.t = nodes[i].step * opt.dt_s;
  p.x = z[i][kX] + origin.x;
  p.y = z[i][kY] + origin.y;
  p.v = z[i][kV];
  p.heading = WrapAngle(z[i][kPsi]);
  p.acceleration = z[i][kA];
  p.steering = z[i][kDelta];
  if (has_children[i]) {
    p.jerk = u[i][0];
    p.steering_rate = u[i][1];
  }
  return p;
}

TrajectoryTree Planner::Impl::MakeTree() const {
  TrajectoryTree tree;
  for (int i = 0; i <= nb; ++i) tree.root.push_back(PointOf(i));
  tree.branches.resize(branches.size());
  for (size_t b = 0; b < branches.size(); ++b) {
    tree.branches[b].modes = branches[b].modes;
    tree.branches[b].probability = branches[b].probability;
  }
  for (size_t i = nb + 1; i < nodes.size(); ++i)
    tree.branches[nodes[i].branch].states.push_back(PointOf(static_cast<int>(i)));
  return tree;
}

int Planner::Impl::BestBranch() const {
  int best = 0;
  for (size_t b = 1; b < branches.size(); ++b)
    if (branches[b].probability > branches[best].probability) best = static_cast<int>(b);
  return best;
}

}  // namespace cogdrive::planner
