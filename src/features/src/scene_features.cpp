#include "cogdrive/features/scene_features.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

#include "cogdrive/core/error.h"
#include "cogdrive/map/lane_graph.h"
#include "cogdrive/map/map.h"
#include "cogdrive/map/polyline.h"

namespace cogdrive::features {

std::array<float, kNumRelChannels> RelativePose(const Pose2& i, const Pose2& j) {
  const double dtheta = WrapAngle(j.heading - i.heading);
  const Vec2 local = i.ToLocal(j.position);
  const double d = Norm(local);
  const double beta = d > 1e-9 ? std::atan2(local.y, local.x) : 0.0;
  return {static_cast<float>(std::sin(dtheta)), static_cast<float>(std::cos(dtheta)),
          static_cast<float>(std::sin(beta)), static_cast<float>(std::cos(beta)),
          static_cast<float>(d)};
}

bool FeatureOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& msg) {
    if (why) *why = msg;
    return false;
  };
  if (history_steps < 2) return fail("history_steps: expected >= 2");
  if (future_steps < 1) return fail("future_steps: expected >= 1");
  if (!(agent_radius_m > 0.0)) return fail("agent_radius_m: expected > 0");
  if (max_agents < 1) return fail("max_agents: expected >= 1");
  if (!(lane_radius_m >= 0.0)) return fail("lane_radius_m: expected >= 0");
  if (max_lanes < 0) return fail("max_lanes: expected >= 0");
  if (!(lane_segment_length_m > 0.5)) return fail("lane_segment_length_m: expected > 0.5");
  if (lane_points < 2) return fail("lane_points: expected >= 2");
  if (num_neighbors < 0) return fail("num_neighbors: expected >= 0");
  if (route_lane_neighbors < 0 || route_lane_neighbors > num_neighbors)
    return fail("route_lane_neighbors: expected in [0, num_neighbors]");
  if (!(route_reach_s >= 0.0) || !(route_reach_min_m >= 0.0))
    return fail("route_reach_s / route_reach_min_m: expected >= 0");
  std::string inner;
  if (!interaction.IsValid(&inner)) return fail("interaction." + inner);
  return true;
}

std::string CenterTrackId(const Scenario& s, int t) {
  auto valid_at = [&](const Track* track) {
    return track && t >= 0 && t < static_cast<int>(track->states.size()) && track->states[t].valid;
  };
  if (valid_at(s.Focal())) return s.focal_track_id;
  if (valid_at(s.Ego())) return s.ego_track_id;
  for (const auto& track : s.tracks)
    if (valid_at(&track)) return track.id;
  return {};
}

namespace {

struct LanePiece {
  int64_t lane_id;
  LaneType type;
  bool intersection;
  double s0, s1;  // arc length of the piece on its lane, m
  Polyline points;
  Pose2 pose;
  double distance;
};

// Cuts every centreline near `center` into pieces of at most `seg_len` metres.
std::vector<LanePiece> CutLanes(const Map& map, Vec2 center, const FeatureOptions& opt) {
  std::vector<LanePiece> pieces;
  const double reach = opt.lane_radius_m + opt.lane_segment_length_m;
  for (const auto& lane : map.lane_segments) {
    const Polyline& line = lane.centerline;
    if (line.size() < 2) continue;
    if (Project(line, center).distance > reach) continue;
    const double length = Length(line);
    if (!(length > 1e-3)) continue;
    const int n = std::max(1, static_cast<int>(std::ceil(length / opt.lane_segment_length_m - 1e-9)));
    for (int p = 0; p < n; ++p) {
      const double s0 = length * p / n, s1 = length * (p + 1) / n;
      LanePiece piece{lane.id, lane.lane_type, lane.is_intersection, s0, s1, {}, {}, 0.0};
      piece.points.reserve(opt.lane_points);
      Vec2 sum;
      for (int k = 0; k < opt.lane_points; ++k) {
        const Vec2 q = Interpolate(line, s0 + (s1 - s0) * k / (opt.lane_points - 1));
        piece.points.push_back(q);
        sum = sum + q;
      }
      const Vec2 centroid = (1.0 / opt.lane_points) * sum;
      const Vec2 dir = piece.points.back() - piece.points.front();
      piece.pose = {centroid, std::atan2(dir.y, dir.x)};
      piece.distance = Distance(centroid, center);
      if (piece.distance <= opt.lane_radius_m) pieces.push_back(std::move(piece));
    }
  }
  std::stable_sort(pieces.begin(), pieces.end(),
                   [](const LanePiece& a, const LanePiece& b) { return a.distance < b.distance; });
  if (static_cast<int>(pieces.size()) > opt.max_lanes) pieces.resize(opt.max_lanes);
  return pieces;
}

// Lane pieces (indices into `pieces`) on the lane routes ahead of an agent at `pose` moving
// at `speed`, nearest along the route first: Dijkstra over successors from the lanes it is
// on, route distance = from the agent's projection to the start of the piece.
std::vector<int> RoutePieces(const LaneGraph& graph, const std::vector<LanePiece>& pieces,
                             const std::unordered_multimap<int64_t, int>& pieces_of_lane,
                             const Pose2& pose, double speed, const FeatureOptions& opt) {
  constexpr double kOnLaneRadiusM = 4.0, kMaxHeadingErrorRad = 1.5707963267948966;
  constexpr int kMaxStartLanes = 3;
  const double reach = opt.route_reach_min_m + opt.route_reach_s * std::max(0.0, speed);
  // distance along the route from the agent to the start of each reached lane (may be < 0)
  std::unordered_map<int64_t, double> start_of;
  std::vector<std::pair<double, int64_t>> frontier;
  int starts = 0;
  for (const LaneMatch& m : graph.NearestLanes(pose.position, kOnLaneRadiusM, pose.heading)) {
    if (std::abs(m.heading_error) > kMaxHeadingErrorRad) continue;
    if (start_of.emplace(m.lane_id, -m.s).second) frontier.push_back({-m.s, m.lane_id});
    if (++starts >= kMaxStartLanes) break;
  }
  while (!frontier.empty()) {
    auto best = std::min_element(frontier.begin(), frontier.end());
    const auto [d, id] = *best;
    frontier.erase(best);
    if (d > start_of[id]) continue;  // a shorter way was found after this entry
    const LaneSegment* lane = graph.Find(id);
    const double end = d + (lane ? Length(lane->centerline) : 0.0);
    if (end >= reach) continue;
    for (int64_t next : graph.Successors(id)) {
      auto [it, fresh] = start_of.emplace(next, end);
      if (!fresh && it->second <= end) continue;
      it->second = end;
      frontier.push_back({end, next});
    }
  }
  std::vector<std::pair<double, int>> ranked;
  for (const auto& [id, d] : start_of) {
    auto range = pieces_of_lane.equal_range(id);
    for (auto it = range.first; it != range.second; ++it) {
      const LanePiece& piece = pieces[it->second];
      if (d + piece.s1 <= 0.0 || d + piece.s0 >= reach) continue;  // behind, or too far
      ranked.push_back({std::max(0.0, d + piece.s0), it->second});
    }
  }
  std::sort(ranked.begin(), ranked.end());
  std::vector<int> out;
  for (const auto& r : ranked) out.push_back(r.second);
  return out;
}

}  // namespace

SceneFeatures ExtractSceneFeatures(const Scenario& s, int t0, const FeatureOptions& opt,
                                   const std::vector<std::string>& required_ids,
                                   const std::string& center_request) {
  std::string why;
  if (!opt.IsValid(&why)) throw ConfigError("features." + why.substr(0, why.find(':')), why.substr(why.find(':') + 2));
  if (t0 < 0 || t0 >= s.num_timesteps)
    throw Error("scene " + s.id + ": current step " + std::to_string(t0) + " outside [0, " +
                std::to_string(s.num_timesteps) + ")");
  if (!center_request.empty()) {
    const Track* tr = s.FindTrack(center_request);
    if (!tr) throw Error("scene " + s.id + ": no track '" + center_request + "' to centre the features on (the ego)");
    if (!tr->ValidAt(t0))
      throw Error("scene " + s.id + ": track '" + center_request + "' (the ego) is not valid at step " +
                  std::to_string(t0) + ", the features cannot be centred on it");
  }
  const std::string center_id = center_request.empty() ? CenterTrackId(s, t0) : center_request;
  if (center_id.empty())
    throw Error("scene " + s.id + ": no track is valid at step " + std::to_string(t0));

  SceneFeatures f;
  f.scenario_id = s.id;
  f.current_step = t0;
  f.history_steps = opt.history_steps;
  f.future_steps = opt.future_steps;
  f.lane_points = opt.lane_points;

  // --- Agents: centre first, then the required ids, then the nearest others.
  const Track* center = s.FindTrack(center_id);
  const Vec2 c = center->states[t0].position();
  std::vector<const Track*> agents{center};
  std::vector<const Track*> others;
  auto valid_now = [&](const Track& tr) {
    return t0 < static_cast<int>(tr.states.size()) && tr.states[t0].valid;
  };
  for (const auto& id : required_ids) {
    const Track* tr = s.FindTrack(id);
    if (tr && tr != center && valid_now(*tr) &&
        std::find(agents.begin(), agents.end(), tr) == agents.end())
      agents.push_back(tr);
  }
  const size_t num_required = agents.size();
  for (const auto& tr : s.tracks) {
    if (&tr == center || !valid_now(tr)) continue;
    if (std::find(agents.begin(), agents.begin() + num_required, &tr) != agents.begin() + num_required) continue;
    if (Distance(tr.states[t0].position(), c) <= opt.agent_radius_m) others.push_back(&tr);
  }
  std::stable_sort(others.begin(), others.end(), [&](const Track* a, const Track* b) {
    return Distance(a->states[t0].position(), c) < Distance(b->states[t0].position(), c);
  });
  for (const Track* tr : others) {
    if (static_cast<int>(agents.size()) >= std::max<int>(opt.max_agents, num_required)) break;
    agents.push_back(tr);
  }

  const int A = static_cast<int>(agents.size());
  const int Th = opt.history_steps, Tf = opt.future_steps;
  f.num_agents = A;
  f.agent_history.assign(static_cast<size_t>(A) * Th * kNumAgentHistoryChannels, 0.0f);
  f.future.assign(static_cast<size_t>(A) * Tf * 3, 0.0f);
  f.future_valid.assign(static_cast<size_t>(A) * Tf, 0);
  for (int a = 0; a < A; ++a) {
    const Track& tr = *agents[a];
    const AgentState& now = tr.states[t0];
    const Pose2 frame{now.position(), now.heading};
    f.agent_ids.push_back(tr.id);
    f.agent_types.push_back(tr.type);
    f.agent_poses.push_back(frame);
    const double ch = std::cos(frame.heading), sh = std::sin(frame.heading);
    for (int k = 0; k < Th; ++k) {
      const int t = t0 - (Th - 1) + k;
      if (t < 0 || t >= static_cast<int>(tr.states.size()) || !tr.states[t].valid) continue;
      const AgentState& st = tr.states[t];
      float* out = &f.agent_history[f.AgentStepOffset(a, k)];
      const Vec2 p = frame.ToLocal(st.position());
      out[kHistX] = static_cast<float>(p.x);
      out[kHistY] = static_cast<float>(p.y);
      if (t > 0 && tr.states[t - 1].valid) {
        const Vec2 q = frame.ToLocal(tr.states[t - 1].position());
        out[kHistDx] = static_cast<float>(p.x - q.x);
        out[kHistDy] = static_cast<float>(p.y - q.y);
      }
      const double dh = st.heading - frame.heading;
      out[kHistCos] = static_cast<float>(std::cos(dh));
      out[kHistSin] = static_cast<float>(std::sin(dh));
      out[kHistVx] = static_cast<float>(ch * st.vx + sh * st.vy);
      out[kHistVy] = static_cast<float>(-sh * st.vx + ch * st.vy);
      out[kHistValid] = 1.0f;
    }
    for (int k = 0; k < Tf; ++k) {
      const int t = t0 + 1 + k;
      if (t >= static_cast<int>(tr.states.size()) || !tr.states[t].valid) continue;
      const AgentState& st = tr.states[t];
      const Vec2 p = frame.ToLocal(st.position());
      float* out = &f.future[f.FutureOffset(a, k) * 3];
      out[0] = static_cast<float>(p.x);
      out[1] = static_cast<float>(p.y);
      out[2] = static_cast<float>(WrapAngle(st.heading - frame.heading));
      f.future_valid[f.FutureOffset(a, k)] = 1;
    }
  }

  // --- Lane segments around the centre agent.
  std::vector<LanePiece> pieces;
  if (s.map && opt.max_lanes > 0) {
    pieces = CutLanes(*s.map, c, opt);
    f.num_lanes = static_cast<int>(pieces.size());
    f.lane_features.assign(static_cast<size_t>(f.num_lanes) * opt.lane_points * kNumLanePointChannels, 0.0f);
    for (int l = 0; l < f.num_lanes; ++l) {
      const LanePiece& piece = pieces[l];
      f.lane_ids.push_back(piece.lane_id);
      f.lane_types.push_back(piece.type);
      f.lane_poses.push_back(piece.pose);
      const int P = opt.lane_points;
      for (int k = 0; k < P; ++k) {
        const Vec2 p = piece.pose.ToLocal(piece.points[k]);
        const Vec2 a = piece.points[std::max(0, std::min(k, P - 2))];
        const Vec2 b = piece.points[std::max(1, std::min(k + 1, P - 1))];
        const Vec2 d = b - a;
        const double n = Norm(d);
        const double dir = n > 1e-9 ? std::atan2(d.y, d.x) - piece.pose.heading : 0.0;
        float* out = &f.lane_features[f.LanePointOffset(l, k)];
        out[kLaneX] = static_cast<float>(p.x);
        out[kLaneY] = static_cast<float>(p.y);
        out[kLaneTx] = static_cast<float>(std::cos(dir));
        out[kLaneTy] = static_cast<float>(std::sin(dir));
        out[kLaneIntersection] = piece.intersection ? 1.0f : 0.0f;
      }
    }
  }

  // --- k-nearest-token edges with relative poses.
  const int N = f.num_tokens();
  std::vector<Pose2> poses = f.agent_poses;
  poses.insert(poses.end(), f.lane_poses.begin(), f.lane_poses.end());
  const int k = std::min(opt.num_neighbors, std::max(0, N - 1));
  f.edges_per_token = 1 + opt.num_neighbors;
  f.edge_index.assign(static_cast<size_t>(N) * f.edges_per_token, -1);
  f.edge_rel.assign(static_cast<size_t>(N) * f.edges_per_token * kNumRelChannels, 0.0f);
  std::vector<int> order(N);
  std::vector<double> dist2(N);  // squared distances: the same order as distances, no hypot
  // Route lanes ahead of each agent (route_lane_neighbors > 0): lane token numbers.
  std::vector<std::vector<int>> route_tokens(A);
  if (opt.route_lane_neighbors > 0 && !pieces.empty()) {
    const LaneGraph graph(s.map);
    std::unordered_multimap<int64_t, int> pieces_of_lane;
    for (int l = 0; l < static_cast<int>(pieces.size()); ++l) pieces_of_lane.emplace(pieces[l].lane_id, l);
    for (int a = 0; a < A; ++a) {
      const AgentState& now = agents[a]->states[t0];
      for (int l : RoutePieces(graph, pieces, pieces_of_lane, f.agent_poses[a], std::hypot(now.vx, now.vy), opt)) {
        route_tokens[a].push_back(A + l);
        if (static_cast<int>(route_tokens[a].size()) >= opt.route_lane_neighbors) break;
      }
    }
  }
  std::vector<int> chosen;
  const std::vector<int> no_route;  // lane tokens: k nearest only
  for (int i = 0; i < N; ++i) {
    const Vec2 pi = poses[i].position;
    for (int j = 0; j < N; ++j) {
      const double dx = poses[j].position.x - pi.x, dy = poses[j].position.y - pi.y;
      dist2[j] = dx * dx + dy * dy;
    }
    order.resize(N);
    std::iota(order.begin(), order.end(), 0);
    order.erase(order.begin() + i);
    // sorted far enough for the fill-up below (at most |route| of them are route lanes); the
    // index breaks ties, so the order is total and the selection deterministic
    const int sorted = std::min<int>(order.size(), 2 * k);
    const auto closer = [&](int a, int b) { return dist2[a] < dist2[b] || (dist2[a] == dist2[b] && a < b); };
    if (sorted < static_cast<int>(order.size()))
      std::nth_element(order.begin(), order.begin() + sorted, order.end(), closer);
    std::sort(order.begin(), order.begin() + sorted, closer);
    // Edges: the k - |route| nearest, then the route lanes not already among them, then the
    // next nearest when the route has fewer (k edges in all).
    chosen.clear();
    const std::vector<int>& route = i < A ? route_tokens[i] : no_route;
    const int nearest = k - std::min<int>(k, route.size());
    chosen.assign(order.begin(), order.begin() + nearest);
    for (int j : route)
      if (std::find(chosen.begin(), chosen.end(), j) == chosen.end()) chosen.push_back(j);
    for (int e = nearest; static_cast<int>(chosen.size()) < k && e < static_cast<int>(order.size()); ++e)
      if (std::find(chosen.begin(), chosen.end(), order[e]) == chosen.end()) chosen.push_back(order[e]);
    for (int e = 0; e <= k; ++e) {
      const int j = e == 0 ? i : chosen[e - 1];
      f.edge_index[f.EdgeOffset(i, e)] = j;
      const auto r = RelativePose(poses[i], poses[j]);
      std::copy(r.begin(), r.end(), &f.edge_rel[f.EdgeOffset(i, e) * kNumRelChannels]);
    }
  }

  // --- Interaction-mode labels of the centre agent (only when it is the scene's focal).
  if (t0 == s.num_observed - 1 && center_id == s.focal_track_id && opt.interaction.num_neighbors > 0) {
    std::unordered_map<std::string, int> index_of;
    for (int a = 0; a < A; ++a) index_of[f.agent_ids[a]] = a;
    const std::vector<InteractionLabel> labels = ComputeInteractionLabels(s, opt.interaction);
    for (const auto& label : labels) {
      auto it = index_of.find(label.neighbor_id);
      if (it == index_of.end()) continue;
      const Vec2 rel = f.agent_poses[it->second].position - c;
      const Vec2 h{std::cos(f.agent_poses[0].heading), std::sin(f.agent_poses[0].heading)};
      const double d = Norm(rel);
      const double cs = d > 1e-9 ? Cross(h, rel) / d : 0.0;
      f.neighbor_index.push_back(it->second);
      f.neighbor_mode.push_back(label.mode);
      f.neighbor_side.push_back(std::abs(cs) > 1e-3 ? (cs > 0 ? 1.0f : -1.0f) : 0.0f);
    }
  }
  return f;
}

}  // namespace cogdrive::features
