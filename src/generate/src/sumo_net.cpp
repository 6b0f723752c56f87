#include "cogdrive/generate/sumo_net.h"

#include <pugixml.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "cogdrive/core/error.h"
#include "cogdrive/map/polyline.h"

namespace cogdrive::generate {

namespace {

Polyline ParseShape(const std::string& shape, const std::string& file, const std::string& what) {
  Polyline line;
  std::istringstream in(shape);
  std::string pair;
  while (in >> pair) {
    const auto comma = pair.find(',');
    if (comma == std::string::npos) throw InputError(file, what, "bad shape point '" + pair + "'");
    try {
      line.push_back({std::stod(pair.substr(0, comma)), std::stod(pair.substr(comma + 1))});
    } catch (const std::exception&) {
      throw InputError(file, what, "bad shape point '" + pair + "'");
    }
  }
  return line;
}

bool Contains(const std::string& list, const std::string& word) {
  std::istringstream in(list);
  std::string w;
  while (in >> w)
    if (w == word) return true;
  return false;
}

// Offsets of sharp, short centreline kinks can step backwards (a boundary vertex behind its
// neighbour along the lane); such interior vertices are dropped.
Polyline DropBackwardSteps(Polyline boundary, const Polyline& centerline) {
  for (bool changed = true; changed && boundary.size() > 2;) {
    changed = false;
    for (size_t k = 1; k + 1 < boundary.size(); ++k) {
      const double h = HeadingAt(centerline, Project(centerline, boundary[k]).s);
      const Vec2 t{std::cos(h), std::sin(h)};
      if (Dot(boundary[k] - boundary[k - 1], t) <= 0 || Dot(boundary[k + 1] - boundary[k], t) <= 0) {
        boundary.erase(boundary.begin() + static_cast<std::ptrdiff_t>(k));
        changed = true;
        break;
      }
    }
  }
  return boundary;
}

}  // namespace

Polyline OffsetPolyline(const Polyline& line, double offset) {
  const size_t n = line.size();
  if (n < 2) return line;
  std::vector<Vec2> normals(n - 1);
  for (size_t i = 0; i + 1 < n; ++i) {
    const Vec2 d = line[i + 1] - line[i];
    const double len = Norm(d);
    normals[i] = len > 1e-9 ? Vec2{-d.y / len, d.x / len} : Vec2{0, 0};
  }
  Polyline out(n);
  for (size_t i = 0; i < n; ++i) {
    Vec2 normal;
    if (i == 0) {
      normal = normals[0];
    } else if (i == n - 1) {
      normal = normals[n - 2];
    } else {
      const Vec2 sum = normals[i - 1] + normals[i];
      const double len = Norm(sum);
      normal = len > 1e-9 ? (1.0 / len) * sum : normals[i];
      // Mitre: keep the offset distance from both adjacent segments (capped at sharp kinks).
      const double c = std::max(0.5, Dot(normal, normals[i]));
      normal = (1.0 / c) * normal;
    }
    out[i] = line[i] + offset * normal;
  }
  return out;
}

SumoNet ReadSumoNet(const std::string& path) {
  pugi::xml_document doc;
  const pugi::xml_parse_result parsed = doc.load_file(path.c_str());
  if (!parsed) throw InputError(path, "", std::string("XML: ") + parsed.description());
  const pugi::xml_node net = doc.child("net");
  if (!net) throw InputError(path, "net", "missing <net> root element");

  SumoNet result;
  result.map = std::make_shared<Map>();
  Map& map = *result.map;
  std::unordered_map<std::string, int> index_of;  // SUMO lane id -> index in lane_segments
  int64_t next_crossing = 1, next_area = 1;

  for (pugi::xml_node edge : net.children("edge")) {
    const std::string edge_id = edge.attribute("id").as_string();
    const std::string function = edge.attribute("function").as_string();
    if (function == "walkingarea") continue;
    if (function == "crossing") {
      for (pugi::xml_node lane : edge.children("lane")) {
        const Polyline shape = ParseShape(lane.attribute("shape").as_string(), path, "lane " + edge_id);
        if (shape.size() < 2) continue;
        const double w = lane.attribute("width").as_double(4.0);
        const Polyline a = OffsetPolyline({shape.front(), shape.back()}, w / 2);
        const Polyline b = OffsetPolyline({shape.front(), shape.back()}, -w / 2);
        Crossing c;
        c.id = next_crossing++;
        c.edge1[0] = a[0];
        c.edge1[1] = a[1];
        c.edge2[0] = b[0];
        c.edge2[1] = b[1];
        map.crossings.push_back(c);
      }
      continue;
    }
    const bool internal = function == "internal";
    std::vector<int> lanes_of_edge;  // by SUMO index; -1 for left-out lanes
    for (pugi::xml_node lane : edge.children("lane")) {
      const std::string lane_id = lane.attribute("id").as_string();
      const std::string allow = lane.attribute("allow").as_string();
      const std::string disallow = lane.attribute("disallow").as_string();
      const int idx = lane.attribute("index").as_int(-1);
      if (idx < 0) throw InputError(path, "lane " + lane_id, "missing index");
      if (static_cast<int>(lanes_of_edge.size()) <= idx) lanes_of_edge.resize(idx + 1, -1);
      if (allow == "pedestrian") continue;  // sidewalk
      LaneSegment seg;
      seg.id = static_cast<int64_t>(map.lane_segments.size()) + 1;
      seg.is_intersection = internal;
      seg.lane_type = allow == "bicycle" ? LaneType::kBike
                      : (allow == "bus") ? LaneType::kBus
                                         : LaneType::kVehicle;
      if (Contains(disallow, "passenger") && Contains(allow, "bicycle")) seg.lane_type = LaneType::kBike;
      seg.centerline = ParseShape(lane.attribute("shape").as_string(), path, "lane " + lane_id);
      if (seg.centerline.size() < 2) throw InputError(path, "lane " + lane_id, "shape has fewer than 2 points");
      const double width = lane.attribute("width").as_double(3.2);  // SUMO's default width
      if (const pugi::xml_attribute speed = lane.attribute("speed")) {  // m/s, SUMO's lane limit
        const double v = speed.as_double(-1.0);
        if (!(v > 0) || !std::isfinite(v))
          throw InputError(path, "lane " + lane_id + " speed",
                           "expected a positive speed in m/s, got \"" + std::string(speed.value()) + "\"");
        seg.speed_limit_mps = v;
      }
      seg.left_boundary = DropBackwardSteps(OffsetPolyline(seg.centerline, width / 2), seg.centerline);
      seg.right_boundary = DropBackwardSteps(OffsetPolyline(seg.centerline, -width / 2), seg.centerline);
      lanes_of_edge[idx] = static_cast<int>(map.lane_segments.size());
      index_of[lane_id] = static_cast<int>(map.lane_segments.size());
      result.lane_ids[lane_id] = seg.id;
      map.lane_segments.push_back(std::move(seg));
    }
    // Neighbours and marks within the edge (SUMO index 0 is the rightmost lane).
    const int n = static_cast<int>(lanes_of_edge.size());
    for (int k = 0; k < n; ++k) {
      if (lanes_of_edge[k] < 0) continue;
      LaneSegment& seg = map.lane_segments[lanes_of_edge[k]];
      const bool has_left = k + 1 < n && lanes_of_edge[k + 1] >= 0;
      const bool has_right = k > 0 && lanes_of_edge[k - 1] >= 0;
      if (has_left) seg.left_neighbor = map.lane_segments[lanes_of_edge[k + 1]].id;
      if (has_right) seg.right_neighbor = map.lane_segments[lanes_of_edge[k - 1]].id;
      if (!internal) {
        seg.left_mark_type = has_left ? "DASHED_WHITE" : "SOLID_YELLOW";
        seg.right_mark_type = has_right ? "DASHED_WHITE" : "SOLID_WHITE";
      }
    }
  }

  auto index_for = [&](const std::string& edge, const std::string& lane) -> int {
    auto it = index_of.find(edge + "_" + lane);
    return it == index_of.end() ? -1 : it->second;
  };
  for (pugi::xml_node c : net.children("connection")) {
    const std::string from = c.attribute("from").as_string(), to = c.attribute("to").as_string();
    const int a = index_for(from, c.attribute("fromLane").as_string());
    int b = -1;
    if (const auto via = c.attribute("via")) {
      auto it = index_of.find(via.as_string());
      b = it == index_of.end() ? -1 : it->second;
    } else {
      b = index_for(to, c.attribute("toLane").as_string());
    }
    if (a < 0 || b < 0) continue;  // sidewalks, walking areas
    LaneSegment& sa = map.lane_segments[a];
    LaneSegment& sb = map.lane_segments[b];
    if (std::find(sa.successors.begin(), sa.successors.end(), sb.id) == sa.successors.end())
      sa.successors.push_back(sb.id);
    if (std::find(sb.predecessors.begin(), sb.predecessors.end(), sa.id) == sb.predecessors.end())
      sb.predecessors.push_back(sa.id);
  }

  for (pugi::xml_node j : net.children("junction")) {
    const std::string type = j.attribute("type").as_string();
    if (type == "internal" || type == "dead_end") continue;
    Polyline shape = ParseShape(j.attribute("shape").as_string(), path,
                                std::string("junction ") + j.attribute("id").as_string());
    if (shape.size() >= 3) map.drivable_areas.push_back({next_area++, std::move(shape)});
  }
  if (map.lane_segments.empty()) throw InputError(path, "edge", "no drivable lanes");
  return result;
}

}  // namespace cogdrive::generate
