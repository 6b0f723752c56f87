// Planner::Impl, part: The forecast seen by the planner: agent boxes and relevance, the
// mode tree (branches, pruning and merging), the tree layout and the nominal from the
// ego's own forecast.
#include "planner_impl.h"

namespace cogdrive::planner {

void Planner::Impl::PrepareForecast(const JointForecast& f) {
  M = static_cast<int>(f.agents.size());
  K = M > 0 ? f.NumModes() : 0;
  forecast_in = &f;
  agent_boxes.resize(static_cast<size_t>(M) * K * (N + 1));
  for (int a = 0; a < M; ++a) {
    const AgentForecastTrack& track = f.agents[a];
    const double reach = 0.5 * std::hypot(track.length_m, track.width_m);
    const double clearance = opt.vulnerable_clearance_m >= 0 && track.length_m < opt.responsibility.min_yielding_length_m
                                 ? opt.vulnerable_clearance_m
                                 : opt.clearance_m;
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
        ab.reach = reach;
        ab.clearance = clearance;
        ab.standing = view.standing;
        ab.framed = false;  // below for the relevant agents, else on use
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
  for (int a = 0; a < M; ++a)
    if (relevant[a])
      for (int k = 0; k < K; ++k)
        for (int n = 0; n <= N; ++n) Framed(a, k, n);
}

const AgentBox& Planner::Impl::Framed(int a, int k, int n) const {
  AgentBox& ab = agent_boxes[(static_cast<size_t>(a) * K + k) * (N + 1) + n];
  if (!ab.framed) {
    ab.frame = BoxFrame::Of(ab.box);
    ab.speed = ab.standing ? 0.0 : ForecastSpeed(*forecast_in, a, k, n * opt.dt_s);
    ab.framed = true;
  }
  return ab;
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
  nudge_offset.clear();
  constexpr double kSpacing = kNudgeSpacingM, kSpare = 0.2, kSlope = 0.2;
  const int S = static_cast<int>(ref.length() / kSpacing) + 1;
  if (S < 2 || M == 0) return;
  // Required centre offset: >= lo > 0, <= hi < 0; for the reference (nudge_reference) only
  // from the agents whose pass fits inside the lane.
  std::vector<double> lo(S, 0.0), hi(S, 0.0), lo_ref(S, 0.0), hi_ref(S, 0.0);
  const double half = 0.5 * opt.geometry.width_m + opt.clearance_m + kSpare;
  // The reference's berth (nudge_reference_clearance_m): an agent within it of the ego's
  // side is passed at that distance where it fits; the candidates keep clearance_m + kSpare.
  const double berth = std::max(opt.clearance_m, opt.nudge_reference_clearance_m);
  const double half_ref = 0.5 * opt.geometry.width_m + berth;
  const double reach = std::max(half, opt.nudge_reference ? half_ref : 0.0);  // agents considered
  // Held a pure-pursuit look-ahead (Controller) beyond the box each way: the tracking
  // controller cuts in towards its target point that far ahead.
  const double along = 0.5 * opt.geometry.length_m + kSpare + std::max(4.0, 1.2 * v_des);
  bool any = false, any_ref = false;
  for (int a = 0; a < M; ++a) {
    if (!relevant[a]) continue;
    const std::vector<double>& p = f.agents[a].Probabilities(f.mode_probabilities);
    const int k = static_cast<int>(std::max_element(p.begin(), p.end()) - p.begin());
    const AgentBox& first = Agent(a, k, 0);
    if (Distance(first.box.center, Agent(a, k, N).box.center) > kStandingMotionM) continue;
    int hint = 0;
    const ReferencePath::Point at = ref.ProjectNearest(first.box.center, &hint);
    const auto [lat_lo, lat_hi, s_lo, s_hi] = ExtentAbout(at, first.frame.corners);
    if (lat_lo >= reach || lat_hi <= -reach || s_hi < 0.0 || s_lo > ref.length()) continue;
    const double left = lat_hi + half, right = lat_lo - half;  // shifts that pass it
    const bool go_left = lat_hi + lat_lo <= 0.0;  // the side with the smaller shift
    const bool in_way = lat_lo < half && lat_hi > -half;  // of the candidates' nudge
    // The reference's shift keeps the berth (clearance_m unless more is asked) from the
    // agent, without the candidates' spare (the collision rows hold the clearance; the spare
    // is for the controller's rollout). It is used where the shifted ego's side stays within
    // the lane boundary.
    const double ref_left = lat_hi + half_ref, ref_right = lat_lo - half_ref;
    const double side = (go_left ? ref_left : -ref_right) + 0.5 * opt.geometry.width_m;
    const bool fits = side <= (go_left ? at.left : at.right);
    const int i0 = std::max(0, static_cast<int>(std::floor((s_lo - along) / kSpacing)));
    const int i1 = std::min(S - 1, static_cast<int>(std::ceil((s_hi + along) / kSpacing)));
    for (int i = i0; i <= i1; ++i) {
      if (in_way) {
        if (go_left) lo[i] = std::max(lo[i], left);
        else hi[i] = std::min(hi[i], right);
      }
      if (!fits) continue;
      if (go_left) lo_ref[i] = std::max(lo_ref[i], ref_left);
      else hi_ref[i] = std::min(hi_ref[i], ref_right);
    }
    any = any || in_way;
    any_ref = any_ref || fits;
  }
  if (!any && !any_ref) return;
  // Ramps in and out at kSlope, then one offset per sample (a squeeze from both sides: none).
  auto offsets = [&](std::vector<double>& l, std::vector<double>& h) {
    for (int pass = 0; pass < 2; ++pass)
      for (int j = 1; j < S; ++j) {
        const int i = pass == 0 ? j : S - 1 - j, prev = pass == 0 ? j - 1 : S - j;
        l[i] = std::max(l[i], l[prev] - kSlope * kSpacing);
        h[i] = std::min(h[i], h[prev] + kSlope * kSpacing);
      }
    std::vector<double> d(S);
    for (int i = 0; i < S; ++i) d[i] = l[i] > 0.0 && h[i] < 0.0 ? 0.0 : l[i] > 0.0 ? l[i] : h[i];
    return d;
  };
  if (opt.nudge_reference && any_ref) nudge_offset = offsets(lo_ref, hi_ref);
  if (!any) return;  // only the reference's berth: no candidate path to nudge
  const std::vector<double> d = offsets(lo, hi);
  Polyline line;
  int hint = 0;
  for (int i = 0; i < S; ++i) {
    const ReferencePath::Point pr = ref.Project(ref.PointAt(i * kSpacing), &hint);
    line.push_back(pr.point + d[i] * pr.normal);
  }
  nominal_paths.emplace_back();
  nominal_paths.back().Build(Corridor{line, {}, {}}, {0.0, 0.0}, 0.5, /*max_lateral_accel=*/0.0);
  nudge_path = static_cast<int>(nominal_paths.size()) - 1;
}

double Planner::Impl::NudgeOffsetAt(double s) const {
  if (nudge_offset.empty()) return 0.0;
  const double x = std::clamp(s / kNudgeSpacingM, 0.0, static_cast<double>(nudge_offset.size() - 1));
  const size_t i = std::min(static_cast<size_t>(x), nudge_offset.size() - 2);
  const double w = x - static_cast<double>(i);
  return (1.0 - w) * nudge_offset[i] + w * nudge_offset[i + 1];
}

std::vector<double> Planner::Impl::SpeedsAlong(const Polyline& line) const {
  std::vector<double> v;
  for (size_t n = 0; n + 1 < line.size(); ++n)
    v.push_back(std::min(Distance(line[n + 1], line[n]) / opt.dt_s, opt.limits.max_speed_mps));
  // The first step starts at the ego, not on the forecast: an offset between the ego and the
  // forecast's first point is not speed. Only its part along the forecast's next step counts
  // (an 8 m/s forecast 0.6 m beside the ego read 10 m/s, a jerk spike in the nominal).
  if (line.size() >= 3) {
    const Vec2 along = line[2] - line[1];
    const double len = Norm(along);
    if (len > 1e-6)
      v[0] = std::clamp(Dot(line[1] - line[0], along) / len / opt.dt_s, 0.0, opt.limits.max_speed_mps);
  }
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
  const int span = opt.branch_step;
  for (size_t b = 0; b < branches.size(); ++b)
    for (int n = nb + span; n <= N; n += span) {
      const int parent = n == nb + span ? nb : static_cast<int>(nodes.size()) - 1;
      nodes.push_back({parent, n, static_cast<int>(b), branches[b].probability, span});
    }
  const size_t count = nodes.size();
  has_children.assign(count, 0);
  child_span.assign(count, 1);
  for (size_t i = 1; i < count; ++i) {
    has_children[nodes[i].parent] = 1;
    child_span[nodes[i].parent] = nodes[i].span;
  }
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

TrajectoryPoint Planner::Impl::PointAt(const StateVector& zs, int step, const InputVector* us) const {
  TrajectoryPoint p;
  p.t = step * opt.dt_s;
  p.x = zs[kX] + origin.x;
  p.y = zs[kY] + origin.y;
  p.v = zs[kV];
  p.heading = WrapAngle(zs[kPsi]);
  p.acceleration = zs[kA];
  p.steering = zs[kDelta];
  if (us) {
    p.jerk = (*us)[0];
    p.steering_rate = (*us)[1];
  }
  return p;
}

TrajectoryPoint Planner::Impl::PointOf(int i) const {
  return PointAt(z[i], nodes[i].step, has_children[i] ? &u[i] : nullptr);
}

TrajectoryTree Planner::Impl::MakeTree() const {
  TrajectoryTree tree;
  for (int i = 0; i <= nb; ++i) tree.root.push_back(PointOf(i));
  tree.branches.resize(branches.size());
  for (size_t b = 0; b < branches.size(); ++b) {
    tree.branches[b].modes = branches[b].modes;
    tree.branches[b].probability = branches[b].probability;
  }
  for (size_t i = nb + 1; i < nodes.size(); ++i) {
    const Node& node = nodes[i];
    Trajectory& states = tree.branches[node.branch].states;
    // A node more than one step from its parent: the steps between, rolled out from the
    // parent with its held input, as Rollout steps them (the checks read every dt_s step).
    StateVector zs = z[node.parent];
    for (int j = 1; j < node.span; ++j) {
      zs = StepClamped(zs, u[node.parent]);
      states.push_back(PointAt(zs, nodes[node.parent].step + j, &u[node.parent]));
    }
    states.push_back(PointOf(static_cast<int>(i)));
  }
  return tree;
}

int Planner::Impl::BestBranch() const {
  int best = 0;
  for (size_t b = 1; b < branches.size(); ++b)
    if (branches[b].probability > branches[best].probability) best = static_cast<int>(b);
  return best;
}

void Planner::Impl::PrepareFollow(const JointForecast& f) {
  follow_v.clear();
  follow_a.clear();
  const FollowOptions& F = opt.follow;
  if (!F.enabled || M == 0 || K == 0) return;
  constexpr double kAligned = 0.7;  // |cos| of the heading against the path's: drives along it
  const double strip = 0.5 * opt.geometry.width_m + F.lateral_margin_m;
  const double ego_half = 0.5 * opt.geometry.length_m;
  const double room = opt.geometry.width_m + 2.0 * opt.clearance_m;  // to pass a standing agent
  // Per mode and step, the agents in the strip: arc length of the centre, half extent along
  // the path, speed along it.
  struct Ahead {
    double s, half, v;
  };
  std::vector<std::vector<Ahead>> ahead(static_cast<size_t>(K) * (N + 1));
  for (int a = 0; a < M; ++a) {
    if (!relevant[a]) continue;
    for (int k = 0; k < K; ++k) {
      int hint = ego_segment;
      if (Distance(Agent(a, k, 0).box.center, Agent(a, k, N).box.center) < kStandingMotionM) {
        // A standing agent is followed only where the lane leaves no room to pass it.
        const AgentBox& ab = Agent(a, k, 0);
        if (ab.yields) continue;
        const ReferencePath::Point pr = ref.Project(ab.box.center, &hint);
        const PathExtent e = ExtentAbout(pr, ab.frame.corners);
        if (e.lat_lo >= strip || e.lat_hi <= -strip || pr.left - e.lat_hi >= room || e.lat_lo + pr.right >= room)
          continue;
        const Ahead standing{0.5 * (e.s_lo + e.s_hi), 0.5 * (e.s_hi - e.s_lo), 0.0};
        for (int n = 0; n <= N; ++n) ahead[static_cast<size_t>(k) * (N + 1) + n].push_back(standing);
        continue;
      }
      for (int n = 0; n <= N; ++n) {
        const AgentBox& ab = Agent(a, k, n);
        if (ab.yields) continue;
        const ReferencePath::Point pr = ref.Project(ab.box.center, &hint);
        const double d = ab.box.heading - pr.heading;
        const double c = std::cos(d), sn = std::abs(std::sin(d));
        if (c < kAligned) continue;
        const double lateral_half = 0.5 * (ab.box.length_m * sn + ab.box.width_m * c);
        if (std::abs(pr.lateral) - lateral_half >= strip) continue;
        ahead[static_cast<size_t>(k) * (N + 1) + n].push_back(
            {pr.s, 0.5 * (ab.box.length_m * c + ab.box.width_m * sn), ab.speed * c});
      }
    }
  }
  // Per mode, the ego's rollout behind its leaders.
  const VehicleLimits& L = opt.limits;
  const double dt = opt.dt_s, sqrt_ab = std::sqrt(F.acceleration_mps2 * F.comfortable_deceleration_mps2);
  std::vector<double> vk(static_cast<size_t>(K) * (N + 1)), ak(vk.size());
  std::vector<char> led(K, 0);
  for (int k = 0; k < K; ++k) {
    double s = corridor_start.s_start, v = z_init[kV];
    for (int n = 0; n <= N; ++n) {
      const size_t at = static_cast<size_t>(k) * (N + 1) + n;
      const Ahead* leader = nullptr;
      for (const Ahead& c : ahead[at])
        if (c.s > s && (!leader || c.s - c.half < leader->s - leader->half)) leader = &c;
      const double v_free = FreeReference(s, n).v;
      double term = v < v_free && v_free > 0 ? 1.0 - std::pow(v / v_free, 4) : 0.0;
      if (leader) {
        led[k] = 1;
        const double gap = std::max(leader->s - leader->half - s - ego_half, 0.1);
        const double s_star = F.min_gap_m + std::max(0.0, v * F.headway_s + v * (v - leader->v) / (2.0 * sqrt_ab));
        term -= (s_star / gap) * (s_star / gap);
      }
      double acc = std::clamp(F.acceleration_mps2 * term, -L.max_deceleration, F.acceleration_mps2);
      if (v + acc * dt < 0.0) acc = -v / dt;
      vk[at] = v;
      ak[at] = acc;
      const double v_next = v + acc * dt;
      s += 0.5 * (v + v_next) * dt;
      v = v_next;
    }
  }
  if (std::none_of(led.begin(), led.end(), [](char c) { return c != 0; })) return;
  // Rows: each branch over its own modes, probability-weighted; the root over every mode
  // only when follow.root (measured: the root's mean over every mode slowed the ego behind
  // a car that, in its less probable modes, waits).
  const size_t rows = branches.size() + 1;
  follow_v.assign(rows * (N + 1), kInf);
  follow_a.assign(rows * (N + 1), 0.0);
  for (size_t r = F.root ? 0 : 1; r < rows; ++r) {
    const std::vector<int>& modes = r == 0 ? all_modes : branches[r - 1].modes;
    if (std::none_of(modes.begin(), modes.end(), [&](int k) { return led[k] != 0; })) continue;
    double total = 0.0;
    for (int k : modes) total += f.mode_probabilities[k];
    for (int n = 0; n <= N; ++n) {
      double v = 0.0, acc = 0.0;
      for (int k : modes) {
        const double w = total > 0 ? f.mode_probabilities[k] / total : 1.0 / modes.size();
        v += w * vk[static_cast<size_t>(k) * (N + 1) + n];
        acc += w * ak[static_cast<size_t>(k) * (N + 1) + n];
      }
      follow_v[r * (N + 1) + n] = v;
      follow_a[r * (N + 1) + n] = acc;
    }
  }
}

}  // namespace cogdrive::planner
