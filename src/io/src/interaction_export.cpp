// INTERACTION track CSVs and Lanelet2 OSM maps written from the project's scene model (see
// interaction_export.h). The projection is the reader's (interaction.cpp) run backwards.
#include "cogdrive/io/interaction_export.h"


#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <numeric>
#include <unordered_map>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "utm_projection.h"

namespace cogdrive::io {

namespace fs = std::filesystem;

namespace {

constexpr int64_t kFrameMs = 100;  // 10 Hz



struct LineType {
  std::string type, subtype, color;  // Lanelet2 tags; empty subtype/color are left out
};

// AV2 mark type (as seen along the way) -> Lanelet2 line type; the reader's MarkType inverted.
LineType LineTypeOf(const std::string& mark) {
  const auto underscore = mark.rfind('_');
  if (underscore == std::string::npos) return {"virtual", "", ""};
  const std::string pattern = mark.substr(0, underscore), colour = mark.substr(underscore + 1);
  if (colour != "WHITE" && colour != "YELLOW") return {"virtual", "", ""};
  static const std::pair<const char*, const char*> kSubtypes[] = {
      {"SOLID", "solid"},          {"DASHED", "dashed"},           {"DOUBLE_SOLID", "solid_solid"},
      {"DOUBLE_DASH", "dashed_dashed"}, {"SOLID_DASH", "solid_dashed"}, {"DASH_SOLID", "dashed_solid"}};
  for (const auto& [from, to] : kSubtypes)
    if (pattern == from) return {"line_thin", to, colour == "YELLOW" ? "yellow" : ""};
  return {"virtual", "", ""};
}

const char* LaneletSubtype(LaneType type) {
  switch (type) {
    case LaneType::kBike: return "bicycle_lane";
    case LaneType::kBus: return "bus_lane";
    default: return "road";
  }
}

struct Way {
  Polyline points;
  LineType line;
};
struct BoundRef {
  int way = 0;
  bool reversed = false;  // the lane runs against the way's point order
  int StartSlot() const { return 2 * way + (reversed ? 1 : 0); }
  int EndSlot() const { return 2 * way + (reversed ? 0 : 1); }
};

int Find(std::vector<int>& parent, int i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

std::string Fmt(const char* format, double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

// Track id and agent type of one track in a case ("" type: left out).
const char* AgentTypeOf(ObjectType type, bool keep_cyclists, bool* pedestrian_like) {
  *pedestrian_like = false;
  switch (type) {
    case ObjectType::kVehicle: return "car";
    case ObjectType::kBus: return "bus";
    case ObjectType::kMotorcyclist: return "motorcycle";
    case ObjectType::kCyclist:
      if (keep_cyclists) return "bicycle";
      *pedestrian_like = true;
      return "pedestrian/bicycle";
    case ObjectType::kPedestrian: *pedestrian_like = true; return "pedestrian/bicycle";
    default: return "";
  }
}

}  // namespace

bool InteractionExportOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& msg) {
    if (why) *why = msg;
    return false;
  };
  if (observed_steps < 1) return fail("observed_steps: expected >= 1");
  if (future_steps < 0) return fail("future_steps: expected >= 0");
  if (!(std::abs(origin_lat) <= 90 && std::abs(origin_lon) <= 180))
    return fail("origin_lat/origin_lon: expected degrees within [-90, 90] x [-180, 180]");
  if (!(snap_tolerance_m >= 0)) return fail("snap_tolerance_m: expected >= 0");
  if (!(shared_boundary_tolerance_m >= 0)) return fail("shared_boundary_tolerance_m: expected >= 0");
  return true;
}

std::string Lanelet2MapText(const Map& map, const InteractionExportOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw ConfigError("InteractionExportOptions", why);
  const UtmProjection projector(o.origin_lat, o.origin_lon, "InteractionExportOptions.origin_lat/origin_lon");

  // Ways: one per distinct boundary (coinciding boundaries, either direction, share one).
  std::vector<Way> ways;
  auto same = [&](const Polyline& a, const Polyline& b, bool reversed) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i)
      if (Distance(a[i], reversed ? b[b.size() - 1 - i] : b[i]) > o.shared_boundary_tolerance_m) return false;
    return true;
  };
  auto way_for = [&](const Polyline& line, const std::string& mark) {
    for (size_t w = 0; w < ways.size(); ++w)
      if (same(ways[w].points, line, false)) return BoundRef{static_cast<int>(w), false};
    ways.push_back({line, LineTypeOf(mark)});
    return BoundRef{static_cast<int>(ways.size()) - 1, false};
  };
  const size_t num_lanes = map.lane_segments.size();
  std::vector<BoundRef> left(num_lanes), right(num_lanes);
  std::unordered_map<int64_t, size_t> lane_index;
  int64_t max_id = 0;
  for (size_t i = 0; i < num_lanes; ++i) {
    const LaneSegment& lane = map.lane_segments[i];
    if (lane.left_boundary.size() < 2 || lane.right_boundary.size() < 2)
      throw ConfigError("map", "lane " + std::to_string(lane.id) + " has a boundary with fewer than 2 points");
    left[i] = way_for(lane.left_boundary, lane.left_mark_type);
    right[i] = way_for(lane.right_boundary, lane.right_mark_type);
    lane_index[lane.id] = i;
    max_id = std::max(max_id, lane.id);
  }
  std::vector<int> center(num_lanes, -1);
  if (o.write_centerlines)
    for (size_t i = 0; i < num_lanes; ++i)
      if (map.lane_segments[i].centerline.size() >= 2) {
        center[i] = static_cast<int>(ways.size());
        ways.push_back({map.lane_segments[i].centerline, {"centerline", "", ""}});
      }
  const size_t num_lane_ways = ways.size();
  for (const Crossing& c : map.crossings) {
    ways.push_back({{c.edge1[0], c.edge1[1]}, {"pedestrian_marking", "", ""}});
    ways.push_back({{c.edge2[0], c.edge2[1]}, {"pedestrian_marking", "", ""}});
  }

  // End points of a lane's bounds and of its successors' bounds become one node.
  std::vector<int> parent(2 * ways.size());
  std::iota(parent.begin(), parent.end(), 0);
  auto slot_point = [&](int slot) { return slot % 2 ? ways[slot / 2].points.back() : ways[slot / 2].points.front(); };
  auto join = [&](int a, int b) {
    if (Distance(slot_point(a), slot_point(b)) <= o.snap_tolerance_m) parent[Find(parent, a)] = Find(parent, b);
  };
  for (size_t i = 0; i < num_lanes; ++i)
    for (int64_t succ : map.lane_segments[i].successors) {
      const auto it = lane_index.find(succ);
      if (it == lane_index.end()) continue;
      join(left[i].EndSlot(), left[it->second].StartSlot());
      join(right[i].EndSlot(), right[it->second].StartSlot());
    }
  // Coinciding boundary ends of unconnected ways (a lane's start on another's) stay apart.
  std::vector<Vec2> sum(parent.size(), Vec2{0, 0});
  std::vector<int> count(parent.size(), 0);
  for (int s = 0; s < static_cast<int>(parent.size()); ++s) {
    const int r = Find(parent, s);
    sum[r] = sum[r] + slot_point(s);
    ++count[r];
  }

  std::string nodes, way_text, relations;
  int64_t next_node = 1;
  std::vector<int64_t> slot_node(parent.size(), 0);
  auto emit_node = [&](Vec2 p) {
    const auto [lat, lon] = projector.Inverse(p);
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "  <node id=\"%lld\" visible=\"true\" version=\"1\" lat=\"%.10f\" lon=\"%.10f\">\n"
                  "    <tag k=\"local_x\" v=\"%.4f\"/>\n    <tag k=\"local_y\" v=\"%.4f\"/>\n  </node>\n",
                  static_cast<long long>(next_node), lat, lon, p.x, p.y);
    nodes += buf;
    return next_node++;
  };
  auto end_node = [&](int slot) {
    const int r = Find(parent, slot);
    if (!slot_node[r]) slot_node[r] = emit_node((1.0 / count[r]) * sum[r]);
    return slot_node[r];
  };
  for (size_t w = 0; w < ways.size(); ++w) {
    const Polyline& pts = ways[w].points;
    std::vector<int64_t> refs{end_node(static_cast<int>(2 * w))};
    for (size_t k = 1; k + 1 < pts.size(); ++k) refs.push_back(emit_node(pts[k]));
    refs.push_back(end_node(static_cast<int>(2 * w + 1)));
    way_text += "  <way id=\"" + std::to_string(w + 1) + "\" visible=\"true\" version=\"1\">\n";
    for (int64_t ref : refs) way_text += "    <nd ref=\"" + std::to_string(ref) + "\"/>\n";
    const LineType& line = ways[w].line;
    way_text += "    <tag k=\"type\" v=\"" + line.type + "\"/>\n";
    if (!line.subtype.empty()) way_text += "    <tag k=\"subtype\" v=\"" + line.subtype + "\"/>\n";
    if (!line.color.empty()) way_text += "    <tag k=\"color\" v=\"" + line.color + "\"/>\n";
    way_text += "  </way>\n";
  }
  auto relation = [&](int64_t id, int left_way, int right_way, const char* subtype, int center_way = -1) {
    relations += "  <relation id=\"" + std::to_string(id) + "\" visible=\"true\" version=\"1\">\n";
    relations += "    <member type=\"way\" ref=\"" + std::to_string(left_way + 1) + "\" role=\"left\"/>\n";
    relations += "    <member type=\"way\" ref=\"" + std::to_string(right_way + 1) + "\" role=\"right\"/>\n";
    if (center_way >= 0)
      relations += "    <member type=\"way\" ref=\"" + std::to_string(center_way + 1) + "\" role=\"centerline\"/>\n";
    relations += std::string("    <tag k=\"location\" v=\"urban\"/>\n    <tag k=\"one_way\" v=\"yes\"/>\n") +
                 "    <tag k=\"region\" v=\"generated\"/>\n    <tag k=\"subtype\" v=\"" + subtype +
                 "\"/>\n    <tag k=\"type\" v=\"lanelet\"/>\n  </relation>\n";
  };
  for (size_t i = 0; i < num_lanes; ++i)
    relation(map.lane_segments[i].id, left[i].way, right[i].way, LaneletSubtype(map.lane_segments[i].lane_type),
             center[i]);
  for (size_t k = 0; k < map.crossings.size(); ++k)
    relation(max_id + 1 + static_cast<int64_t>(k), static_cast<int>(num_lane_ways + 2 * k),
             static_cast<int>(num_lane_ways + 2 * k + 1), "crosswalk");
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<osm version=\"0.6\" generator=\"cogdrive\">\n" + nodes +
         way_text + relations + "</osm>\n";
}

std::string InteractionTracksText(const std::vector<Scenario>& scenes, const InteractionExportOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw ConfigError("InteractionExportOptions", why);
  std::string text = "case_id,track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n";
  char row[320];
  for (size_t c = 0; c < scenes.size(); ++c) {
    const Scenario& s = scenes[c];
    const int start = s.num_observed - o.observed_steps, end = s.num_observed + o.future_steps;
    if (start < 0 || end > s.num_timesteps)
      throw ConfigError("InteractionExportOptions.observed_steps/future_steps",
                        "scene " + s.id + " has " + std::to_string(s.num_observed) + " observed of " +
                            std::to_string(s.num_timesteps) + " steps; a case needs " +
                            std::to_string(o.observed_steps) + " + " + std::to_string(o.future_steps));
    // The focal first, so it gets id 1.
    std::vector<const Track*> order;
    if (const Track* focal = s.Focal()) order.push_back(focal);
    for (const Track& t : s.tracks)
      if (t.id != s.focal_track_id) order.push_back(&t);
    int next_vehicle = 1, next_pedestrian = 1;
    for (const Track* t : order) {
      bool pedestrian_like = false;
      const char* type = AgentTypeOf(t->type, o.keep_cyclists, &pedestrian_like);
      if (!*type) continue;
      bool any = false;
      for (int k = start; k < end && !any; ++k) any = t->states[k].valid;
      if (!any) continue;
      const std::string id = pedestrian_like ? "P" + std::to_string(next_pedestrian++) : std::to_string(next_vehicle++);
      for (int k = start; k < end; ++k) {
        const AgentState& a = t->states[k];
        if (!a.valid) continue;
        const int frame = k - start + 1;
        std::string tail;
        if (!pedestrian_like) {
          tail = Fmt("%.3f", WrapAngle(a.heading)) + "," + (t->length_m ? Fmt("%.3f", *t->length_m) : "") + "," +
                 (t->width_m ? Fmt("%.3f", *t->width_m) : "");
        } else {
          tail = ",,";
        }
        std::snprintf(row, sizeof row, "%zu,%s,%d,%lld,%s,%.3f,%.3f,%.3f,%.3f,", c + 1, id.c_str(), frame,
                      static_cast<long long>(frame * kFrameMs), type, a.x, a.y, a.vx, a.vy);
        text += row + tail + "\n";
      }
    }
  }
  return text;
}

std::string WriteInteractionScenario(const std::string& dir, const std::string& name,
                                     const std::vector<Scenario>& scenes, const InteractionExportOptions& o) {
  if (scenes.empty()) throw ConfigError("WriteInteractionScenario", "no scenes for " + name);
  const std::shared_ptr<const Map>& map = scenes.front().map;
  if (!map) throw ConfigError("WriteInteractionScenario", "scene " + scenes.front().id + " has no map");
  for (const Scenario& s : scenes)
    if (s.map != map) throw ConfigError("WriteInteractionScenario", "scene " + s.id + ": expected the map of " +
                                                                       scenes.front().id + " (one map per name)");
  fs::create_directories(fs::path(dir) / "maps");
  fs::create_directories(fs::path(dir) / "train");
  const std::string csv = (fs::path(dir) / "train" / (name + "_train.csv")).string();
  WriteFileAtomic((fs::path(dir) / "maps" / (name + ".osm")).string(), Lanelet2MapText(*map, o));
  WriteFileAtomic(csv, InteractionTracksText(scenes, o));
  return csv;
}

}  // namespace cogdrive::io
