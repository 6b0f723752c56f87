// INTERACTION track CSVs and Lanelet2 OSM maps (see interaction.h). The projection follows
// the dataset's python tools (LL2XYProjector with pyproj); the boundary alignment follows
// Lanelet2 (geometry::align, called by its OSM loader).
//
// Choices the formats leave open:
// - Lanes: a lanelet's id, its aligned bounds, a MidpointLine centreline (or its `centerline`
//   member); successors share both bound end points (node id or within 0.1 m); a neighbour
//   shares a boundary way, the same-direction one preferred, else the opposing one (AV2 also
//   names opposing lanes as neighbours). Crosswalk lanelets become crossings, walkway and
//   stairs lanelets are dropped. Each lane is also one drivable-area polygon (Lanelet2 has no
//   separate drivable area; their union is the road). Mark types: see MarkType.
// - Speed limits: a lanelet's speed_limit regulatory elements (their sign_type, the lowest
//   when several), else its speed_limit tag; see OsmReader::SpeedLimit. Lanelet2's defaults by
//   subtype and location are not inferred: no tag, no limit.
// - Scenes: one per case (case_id files) from the case's first frame; otherwise windows of
//   observed+future frames every window_stride frames from the recording's first frame, wholly
//   inside the recording. A scene needs a track valid at every step: the focal track is the
//   lowest-id such vehicle-like track, else the lowest-id such track (pedestrian files);
//   cases/windows without one are skipped and counted in one warning. Other tracks: scored
//   when valid at every step, fragment when valid at fewer than 2, else unscored.
// - Scene ids: "<file stem>_<case>" when the stem starts with the scenario name
//   (DR_X_train_12), else "<scenario>_<file stem>_<window>" — unique across files and splits.
// - Track ids as written, integral numbers normalized ("3.0" -> "3"); tracks in natural order.
#include "cogdrive/io/interaction.h"


#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <pugixml.hpp>
#include <set>
#include <string_view>
#include <tuple>
#include <unordered_map>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/map/polyline.h"
#include "utm_projection.h"

namespace cogdrive::io {

namespace fs = std::filesystem;

namespace {

constexpr double kDtS = 0.1;               // INTERACTION is recorded at 10 Hz
constexpr int64_t kFrameNs = 100'000'000;  // one frame, ns
constexpr double kJoinToleranceM = 0.1;    // bound ends this close connect two lanelets
// Headings without psi_rad (FillHeadings): from the velocity at or above this speed (m/s), else
// from the displacement over this many rows either side (0.5 s) when longer than this (m).
constexpr double kMinSpeedForHeadingMps = 0.5;
constexpr size_t kHeadingSpanRows = 5;
constexpr double kMinDisplacementM = 0.1;
// Frame numbers and timestamps beyond these are rejected (keeps the ns arithmetic exact).
constexpr double kMaxAbsFrame = 1e9;
constexpr double kMaxAbsTimestampMs = 1e12;

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

// The whole of `s` as a number (NaN and inf parse; callers reject them).
bool ParseDouble(std::string_view s, double* out) {
  s = Trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
  return !s.empty() && ec == std::errc() && end == s.data() + s.size();
}

bool ParseInt64(std::string_view s, int64_t* out) {
  s = Trim(s);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
  return !s.empty() && ec == std::errc() && end == s.data() + s.size();
}

// 'value' for messages; control and non-ASCII bytes as \xNN.
std::string Quoted(std::string_view v) {
  std::string out = "'";
  for (const unsigned char c : v) {
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
      continue;
    }
    char hex[5];
    std::snprintf(hex, sizeof hex, "\\x%02X", c);
    out += hex;
  }
  return out + "'";
}

std::string Format1(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

// ---------------------------------------------------------------------------------------
// Lanelet2 map



struct OsmWay {
  std::vector<int64_t> nodes;
  std::string type, subtype, color;
};

// A lanelet boundary after alignment: node ids and points in the direction of travel.
struct Bound {
  int64_t way = 0;
  bool reversed = false;  // against the way's node order
  std::vector<int64_t> nodes;
  Polyline points;
};

struct Lanelet {
  int64_t id = 0;
  std::string subtype;
  Bound left, right;
  Polyline centerline;  // from a `centerline` member, else derived
  std::optional<double> speed_limit_mps;  // its speed_limit regulatory elements, else its tag
};

// Lanelet2 line types -> Argoverse 2 mark types. line_thin / line_thick with subtype
// solid, dashed, solid_solid, dashed_dashed, solid_dashed, dashed_solid -> SOLID_, DASHED_,
// DOUBLE_SOLID_, DOUBLE_DASH_, SOLID_DASH_, DASH_SOLID_ + WHITE (YELLOW with color=yellow);
// the two-line subtypes name the lines left to right along the way, so a reversed bound swaps
// them. Unpainted borders (road_border, curbstone, guard_rail, wall, fence, jersey_barrier,
// virtual, keepout) -> NONE; anything else -> UNKNOWN.
std::string MarkType(const OsmWay& way, bool reversed) {
  static const std::set<std::string> kUnpainted = {"road_border", "curbstone", "guard_rail",
                                                   "wall",        "fence",     "jersey_barrier",
                                                   "virtual",     "keepout"};
  if (kUnpainted.count(way.type)) return "NONE";
  if (way.type != "line_thin" && way.type != "line_thick") return "UNKNOWN";
  const std::string color = way.color == "yellow" ? "YELLOW" : "WHITE";
  std::string subtype = way.subtype;
  if (reversed && subtype == "solid_dashed")
    subtype = "dashed_solid";
  else if (reversed && subtype == "dashed_solid")
    subtype = "solid_dashed";
  static const std::map<std::string, std::string> kPrefix = {{"solid", "SOLID_"},
                                                             {"dashed", "DASHED_"},
                                                             {"solid_solid", "DOUBLE_SOLID_"},
                                                             {"dashed_dashed", "DOUBLE_DASH_"},
                                                             {"solid_dashed", "SOLID_DASH_"},
                                                             {"dashed_solid", "DASH_SOLID_"}};
  const auto it = kPrefix.find(subtype);
  return it == kPrefix.end() ? "UNKNOWN" : it->second + color;
}

// Lanelet2's subtype -> lane type (crosswalk, walkway and stairs lanelets never become lanes).
// Lanelet2 assumes a road when the subtype is missing.
LaneType LaneTypeOf(const std::string& subtype) {
  if (subtype.empty() || subtype == "road" || subtype == "highway" || subtype == "play_street" ||
      subtype == "emergency_lane")
    return LaneType::kVehicle;
  if (subtype == "bicycle_lane") return LaneType::kBike;
  if (subtype == "bus_lane") return LaneType::kBus;
  return LaneType::kUnknown;
}

// Lanelet2's geometry::align: the left bound is inverted when the right bound's middle point
// is not on its right, then the right bound when the (new) left's middle point is not on its
// left.
void Align(Bound* left, Bound* right) {
  auto middle = [](const Polyline& l) {
    return l.size() > 2 ? l[l.size() / 2] : 0.5 * (l.front() + l.back());
  };
  auto invert = [](Bound* b) {
    std::reverse(b->nodes.begin(), b->nodes.end());
    std::reverse(b->points.begin(), b->points.end());
    b->reversed = !b->reversed;
  };
  if (!(Project(left->points, middle(right->points)).lateral < 0)) invert(left);
  if (!(Project(right->points, middle(left->points)).lateral > 0)) invert(right);
}

class OsmReader {
 public:
  OsmReader(const std::string& path, const InteractionReadOptions& options)
      : path_(path), options_(options) {}

  std::shared_ptr<Map> Read() {
    const std::string text = ReadFileText(path_);
    pugi::xml_document doc;
    const pugi::xml_parse_result parsed = doc.load_buffer(text.data(), text.size());
    if (!parsed)
      Fail("xml",
           std::string(parsed.description()) + " at byte offset " + std::to_string(parsed.offset));
    const pugi::xml_node osm = doc.child("osm");
    if (!osm) Fail("xml", "no <osm> root element");
    ReadNodes(osm);
    ReadWays(osm);
    ReadSpeedLimits(osm);
    ReadLanelets(osm);
    if (lanelets_.empty()) Fail("relation", "no lanelets (relations tagged type=lanelet)");
    return BuildMap();
  }

 private:
  [[noreturn]] void Fail(const std::string& field, const std::string& detail) const {
    throw InputError(path_, field, detail);
  }
  int64_t Id(const pugi::xml_node& e, const char* attribute, const std::string& where) const {
    int64_t id = 0;
    if (!ParseInt64(e.attribute(attribute).value(), &id))
      Fail(where, std::string(attribute) + ": expected an integer id, got " +
                      Quoted(e.attribute(attribute).value()));
    return id;
  }
  double Number(const char* text, const std::string& where) const {
    double v = 0;
    if (!ParseDouble(text, &v)) Fail(where, "expected a number, got " + Quoted(text));
    if (!std::isfinite(v)) Fail(where, "expected a finite number, got " + Quoted(text));
    return v;
  }
  // Elements a JOSM edit marked deleted are skipped, as Lanelet2 does.
  static bool Deleted(const pugi::xml_node& e) {
    return std::string_view(e.attribute("action").value()) == "delete";
  }
  static std::map<std::string, std::string> Tags(const pugi::xml_node& e) {
    std::map<std::string, std::string> tags;
    for (const pugi::xml_node& tag : e.children("tag"))
      tags[tag.attribute("k").value()] = tag.attribute("v").value();
    return tags;
  }

  // Metric coordinates from local_x/local_y when every node has them, else projected lat/lon.
  void ReadNodes(const pugi::xml_node& osm) {
    struct RawNode {
      int64_t id;
      pugi::xml_node e;
      std::map<std::string, std::string> tags;
    };
    std::vector<RawNode> raw;
    bool all_local = true;
    for (const pugi::xml_node& e : osm.children("node")) {
      if (Deleted(e)) continue;
      raw.push_back({Id(e, "id", "node"), e, Tags(e)});
      all_local = all_local && raw.back().tags.count("local_x") && raw.back().tags.count("local_y");
    }
    std::optional<UtmProjection> projector;
    if (!all_local)
      projector.emplace(options_.origin_lat, options_.origin_lon,
                        "InteractionReadOptions.origin_lat/origin_lon");
    for (const RawNode& n : raw) {
      const std::string where = "node " + std::to_string(n.id);
      Vec2 p;
      if (all_local) {
        p = {Number(n.tags.at("local_x").c_str(), where + ": local_x"),
             Number(n.tags.at("local_y").c_str(), where + ": local_y")};
      } else {
        for (const char* a : {"lat", "lon"})
          if (!n.e.attribute(a)) Fail(where, std::string("missing ") + a);
        const double lat = Number(n.e.attribute("lat").value(), where + ": lat");
        const double lon = Number(n.e.attribute("lon").value(), where + ": lon");
        p = projector->Forward(lat, lon);
        if (!IsFinite(p) || std::abs(lat) > 90 || std::abs(lon) > 180)
          Fail(where, "lat/lon " + std::string(n.e.attribute("lat").value()) + ", " +
                          n.e.attribute("lon").value() + " cannot be projected");
      }
      if (!nodes_.emplace(n.id, p).second) Fail(where, "duplicate node id");
    }
  }

  void ReadWays(const pugi::xml_node& osm) {
    for (const pugi::xml_node& e : osm.children("way")) {
      if (Deleted(e)) continue;
      const int64_t id = Id(e, "id", "way");
      const std::string where = "way " + std::to_string(id);
      OsmWay way;
      for (const pugi::xml_node& nd : e.children("nd")) {
        const int64_t ref = Id(nd, "ref", where + ": nd");
        if (!nodes_.count(ref)) Fail(where, "references unknown node " + std::to_string(ref));
        way.nodes.push_back(ref);
      }
      const auto tags = Tags(e);
      for (auto [key, value] :
           {std::pair{"type", &way.type}, {"subtype", &way.subtype}, {"color", &way.color}}) {
        const auto it = tags.find(key);
        if (it != tags.end()) *value = it->second;
      }
      if (!ways_.emplace(id, std::move(way)).second) Fail(where, "duplicate way id");
    }
  }

  // The bound of the one member with `role` (way order); nullopt when optional and absent.
  std::optional<Bound> Member(const pugi::xml_node& relation, const std::string& where,
                              const char* role, bool required) const {
    std::optional<Bound> bound;
    for (const pugi::xml_node& m : relation.children("member")) {
      if (std::string_view(m.attribute("role").value()) != role) continue;
      const std::string field = where + ": member " + role;
      if (bound) Fail(field, "more than one member with this role");
      if (std::string_view(m.attribute("type").value()) != "way")
        Fail(field, "expected type=way, got " + Quoted(m.attribute("type").value()));
      const int64_t way_id = Id(m, "ref", field);
      const auto it = ways_.find(way_id);
      if (it == ways_.end()) Fail(field, "references unknown way " + std::to_string(way_id));
      if (it->second.nodes.size() < 2)
        Fail(field, "way " + std::to_string(way_id) + " has " +
                        std::to_string(it->second.nodes.size()) + " node(s), need at least 2");
      bound = Bound{way_id, false, it->second.nodes, {}};
      for (int64_t n : it->second.nodes) bound->points.push_back(nodes_.at(n));
    }
    if (!bound && required) Fail(where, std::string("missing member with role ") + role);
    return bound;
  }

  // A Lanelet2 speed limit, in m/s: a number with an optional unit ("50 km/h", "30 mph",
  // "13.9 mps", "13.9 m/s"; no unit: km/h, as Lanelet2 reads it). nullopt for a traffic-sign
  // code that does not start with a digit ("de274-50": country-specific, Lanelet2's traffic
  // rules decode it; here the limit stays unknown). Anything else that starts with a digit
  // but is not one of these fails, naming `where`.
  std::optional<double> SpeedLimit(std::string_view text, const std::string& where) const {
    text = Trim(text);
    auto digit = [](char c) { return std::isdigit(static_cast<unsigned char>(c)) || c == '.'; };
    if (text.empty() || !digit(text.front())) return std::nullopt;
    size_t n = 0;
    while (n < text.size() && digit(text[n])) ++n;
    double value = 0;
    if (!ParseDouble(text.substr(0, n), &value) || !(value > 0) || !std::isfinite(value))
      Fail(where, "expected a positive speed, got " + Quoted(text));
    const std::string_view unit = Trim(text.substr(n));
    if (unit.empty() || unit == "km/h" || unit == "kmh" || unit == "kph") return value / 3.6;
    if (unit == "mph") return value * 0.44704;
    if (unit == "mps" || unit == "m/s") return value;
    Fail(where, "unknown speed unit " + Quoted(unit) + " (km/h, kmh, kph, mph, mps, m/s)");
  }

  // Regulatory elements of subtype speed_limit with a sign_type tag (Lanelet2's
  // RegulatoryElementTagging); a sign_type that is a sign code leaves the limit unknown.
  void ReadSpeedLimits(const pugi::xml_node& osm) {
    for (const pugi::xml_node& e : osm.children("relation")) {
      if (Deleted(e)) continue;
      const auto tags = Tags(e);
      const auto type = tags.find("type"), subtype = tags.find("subtype"), sign = tags.find("sign_type");
      if (type == tags.end() || type->second != "regulatory_element" || subtype == tags.end() ||
          subtype->second != "speed_limit" || sign == tags.end())
        continue;
      const int64_t id = Id(e, "id", "relation");
      if (const auto limit = SpeedLimit(sign->second, "relation " + std::to_string(id) + " sign_type"))
        speed_limits_[id] = *limit;
    }
  }

  // The lowest speed limit among a lanelet's regulatory elements, else its `speed_limit`
  // tag (as Autoware's Lanelet2 maps carry it; km/h without a unit).
  std::optional<double> LaneletSpeedLimit(const pugi::xml_node& e, const std::map<std::string, std::string>& tags,
                                          const std::string& where) const {
    std::optional<double> limit;
    for (const pugi::xml_node& m : e.children("member")) {
      if (std::string_view(m.attribute("role").value()) != "regulatory_element") continue;
      int64_t ref = 0;
      if (!ParseInt64(m.attribute("ref").value(), &ref)) continue;
      const auto it = speed_limits_.find(ref);
      if (it != speed_limits_.end()) limit = limit ? std::min(*limit, it->second) : it->second;
    }
    if (limit) return limit;
    const auto tag = tags.find("speed_limit");
    if (tag == tags.end()) return std::nullopt;
    return SpeedLimit(tag->second, where + " speed_limit");
  }

  void ReadLanelets(const pugi::xml_node& osm) {
    for (const pugi::xml_node& e : osm.children("relation")) {
      if (Deleted(e)) continue;
      const auto tags = Tags(e);
      const auto type = tags.find("type");
      if (type == tags.end() || type->second != "lanelet") continue;
      Lanelet ll;
      ll.id = Id(e, "id", "relation");
      const std::string where = "relation " + std::to_string(ll.id);
      if (tags.count("subtype")) ll.subtype = tags.at("subtype");
      ll.speed_limit_mps = LaneletSpeedLimit(e, tags, where);
      ll.left = *Member(e, where, "left", true);
      ll.right = *Member(e, where, "right", true);
      Align(&ll.left, &ll.right);
      if (const auto center = Member(e, where, "centerline", false)) {
        ll.centerline = center->points;
        const Vec2 start = 0.5 * (ll.left.points.front() + ll.right.points.front());
        if (Distance(ll.centerline.back(), start) < Distance(ll.centerline.front(), start))
          ll.centerline = Reversed(ll.centerline);
      } else {
        const int n =
            options_.centerline_points > 0
                ? options_.centerline_points
                : static_cast<int>(std::max(ll.left.points.size(), ll.right.points.size()));
        ll.centerline = MidpointLine(ll.left.points, ll.right.points, std::max(n, 2));
      }
      lanelets_.push_back(std::move(ll));
    }
    std::sort(lanelets_.begin(), lanelets_.end(),
              [](const Lanelet& a, const Lanelet& b) { return a.id < b.id; });
    const auto dup =
        std::adjacent_find(lanelets_.begin(), lanelets_.end(),
                           [](const Lanelet& a, const Lanelet& b) { return a.id == b.id; });
    if (dup != lanelets_.end()) Fail("relation " + std::to_string(dup->id), "duplicate lanelet id");
  }

  static bool Joins(const Bound& a, const Bound& b) {  // a ends where b starts
    return a.nodes.back() == b.nodes.front() ||
           Distance(a.points.back(), b.points.front()) < kJoinToleranceM;
  }

  // Crosswalk lanelets become crossings; walkway and stairs lanelets are dropped (no lane);
  // the rest are lanes, each also one drivable-area polygon (left bound + reversed right).
  std::shared_ptr<Map> BuildMap() const {
    auto map = std::make_shared<Map>();
    std::vector<const Lanelet*> lanes;
    for (const Lanelet& ll : lanelets_) {
      if (ll.subtype == "crosswalk") {
        Crossing c;
        c.id = ll.id;
        c.edge1[0] = ll.left.points.front(), c.edge1[1] = ll.left.points.back();
        c.edge2[0] = ll.right.points.front(), c.edge2[1] = ll.right.points.back();
        map->crossings.push_back(c);
        continue;
      }
      if (ll.subtype == "walkway" || ll.subtype == "stairs") continue;
      lanes.push_back(&ll);
      LaneSegment seg;
      seg.id = ll.id;
      seg.lane_type = LaneTypeOf(ll.subtype);
      seg.centerline = ll.centerline;
      seg.left_boundary = ll.left.points;
      seg.right_boundary = ll.right.points;
      seg.left_mark_type = MarkType(ways_.at(ll.left.way), ll.left.reversed);
      seg.right_mark_type = MarkType(ways_.at(ll.right.way), ll.right.reversed);
      seg.speed_limit_mps = ll.speed_limit_mps;
      map->lane_segments.push_back(std::move(seg));
      DrivableArea area{ll.id, ll.left.points};
      area.boundary.insert(area.boundary.end(), ll.right.points.rbegin(), ll.right.points.rend());
      map->drivable_areas.push_back(std::move(area));
    }
    // Successors: both bounds of B start where A's end. Neighbours: lanelets sharing a
    // boundary way; one driving the same way (our left bound is its right bound) is preferred
    // over one driving the other way (both have the way on their left, as two opposing lanes
    // do); either is recorded, as Argoverse 2 does.
    for (size_t i = 0; i < lanes.size(); ++i) {
      LaneSegment& seg = map->lane_segments[i];
      const Lanelet& a = *lanes[i];
      std::optional<int64_t> left_same, left_opposite, right_same, right_opposite;
      for (size_t j = 0; j < lanes.size(); ++j) {
        const Lanelet& b = *lanes[j];
        if (i == j) continue;
        if (Joins(a.left, b.left) && Joins(a.right, b.right)) seg.successors.push_back(b.id);
        if (Joins(b.left, a.left) && Joins(b.right, a.right)) seg.predecessors.push_back(b.id);
        auto first = [&](std::optional<int64_t>& slot, bool shares) {
          if (shares && !slot) slot = b.id;
        };
        first(left_same, b.right.way == a.left.way);
        first(left_opposite, b.left.way == a.left.way);
        first(right_same, b.left.way == a.right.way);
        first(right_opposite, b.right.way == a.right.way);
      }
      seg.left_neighbor = left_same ? left_same : left_opposite;
      seg.right_neighbor = right_same ? right_same : right_opposite;
    }
    if (map->Empty()) Fail("relation", "no lanelets usable as lanes");
    return map;
  }

  const std::string& path_;
  const InteractionReadOptions& options_;
  std::unordered_map<int64_t, Vec2> nodes_;  // metres, map frame
  std::unordered_map<int64_t, OsmWay> ways_;
  std::vector<Lanelet> lanelets_;  // by id
  std::unordered_map<int64_t, double> speed_limits_;  // speed_limit regulatory elements, m/s
};

// ---------------------------------------------------------------------------------------
// Track CSV

// Numeric ids written as floats ("3.0") become "3"; other ids stay as written ("P1").
std::string NormalizeId(std::string_view s) {
  double v = 0;
  if (ParseDouble(s, &v) && std::isfinite(v) && v == std::floor(v) && std::abs(v) < 1e15)
    return std::to_string(static_cast<int64_t>(v));
  return std::string(s);
}

// Natural order: "P2" < "P10", "2" < "10"; ties broken by the text.
bool IdLess(const std::string& a, const std::string& b) {
  auto split = [](const std::string& s) {
    const size_t i = s.find_last_not_of("0123456789") + 1;  // npos + 1 == 0
    std::string digits = s.substr(i);
    digits.erase(0, std::min(digits.find_first_not_of('0'), digits.size()));
    return std::make_tuple(s.substr(0, i), digits.size(), digits);
  };
  const auto sa = split(a), sb = split(b);
  return sa != sb ? sa < sb : a < b;
}

// INTERACTION agent types -> Argoverse 2 types. Pedestrian files write "pedestrian/bicycle"
// without telling the two apart; they become pedestrians.
std::optional<ObjectType> AgentType(std::string_view raw) {
  std::string s(Trim(raw));
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  static const std::map<std::string, ObjectType> kTypes = {
      {"car", ObjectType::kVehicle},
      {"truck", ObjectType::kVehicle},
      {"bus", ObjectType::kBus},
      {"truck_bus", ObjectType::kBus},
      {"motorcycle", ObjectType::kMotorcyclist},
      {"bicycle", ObjectType::kCyclist},
      {"pedestrian", ObjectType::kPedestrian},
      {"pedestrian/bicycle", ObjectType::kPedestrian}};
  const auto it = kTypes.find(s);
  if (it == kTypes.end()) return std::nullopt;
  return it->second;
}

struct Row {
  int line = 0;
  double case_value = 0;  // 0 without case_id
  std::string case_id;    // normalized; empty without case_id
  std::string track_id;   // normalized
  int64_t frame = 0;
  int64_t timestamp_ns = 0;
  ObjectType type = ObjectType::kUnknown;
  double x = 0, y = 0, vx = 0, vy = 0;       // m, m/s
  std::optional<double> psi, length, width;  // rad, m; absent column or empty field
};

class CsvReader {
 public:
  explicit CsvReader(const std::string& path) : path_(path) {}

  std::vector<Row> Read(bool* has_case_id) {
    const std::string text = ReadFileText(path_);
    std::string_view rest(text);
    if (rest.substr(0, 3) == "\xEF\xBB\xBF") rest.remove_prefix(3);  // UTF-8 BOM
    std::vector<Row> rows;
    int line_no = 0;
    bool have_header = false;
    std::vector<std::string_view> fields;
    while (!rest.empty()) {
      const size_t nl = rest.find('\n');
      const std::string_view line = Trim(rest.substr(0, nl));
      rest.remove_prefix(nl == std::string_view::npos ? rest.size() : nl + 1);
      ++line_no;
      if (line.empty()) continue;
      Split(line, &fields);
      if (!have_header) {
        ReadHeader(fields, line_no);
        have_header = true;
      } else {
        rows.push_back(ReadRow(fields, line_no));
      }
    }
    if (!have_header) throw InputError(path_, "", "empty file (expected a header row)");
    if (rows.empty()) throw InputError(path_, "", "no data rows after the header");
    *has_case_id = col_case_ >= 0;
    return rows;
  }

 private:
  static void Split(std::string_view line, std::vector<std::string_view>* fields) {
    fields->clear();
    for (size_t start = 0;;) {
      const size_t comma = line.find(',', start);
      fields->push_back(Trim(line.substr(start, comma - start)));
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
  }

  void ReadHeader(const std::vector<std::string_view>& names, int line_no) {
    std::map<std::string, int, std::less<>> index;
    for (size_t i = 0; i < names.size(); ++i)
      if (!index.emplace(std::string(names[i]), static_cast<int>(i)).second)
        throw InputError(path_, "line " + std::to_string(line_no),
                         "duplicate column " + Quoted(names[i]));
    auto column = [&](const char* name, bool required) {
      const auto it = index.find(name);
      if (it != index.end()) return it->second;
      if (required)
        throw InputError(path_, "line " + std::to_string(line_no),
                         std::string("missing required column '") + name + "'");
      return -1;
    };
    num_columns_ = static_cast<int>(names.size());
    col_case_ = column("case_id", false);
    col_track_ = column("track_id", true);
    col_frame_ = column("frame_id", true);
    col_time_ = column("timestamp_ms", true);
    col_type_ = column("agent_type", true);
    col_x_ = column("x", true);
    col_y_ = column("y", true);
    col_vx_ = column("vx", true);
    col_vy_ = column("vy", true);
    col_psi_ = column("psi_rad", false);
    col_length_ = column("length", false);
    col_width_ = column("width", false);
    for (auto& [name, i] : index) names_[i] = name;
  }

  [[noreturn]] void Fail(int line_no, int col, const std::string& detail) const {
    throw InputError(path_, "line " + std::to_string(line_no) + ", column " + names_.at(col),
                     detail);
  }
  double Number(const std::vector<std::string_view>& f, int col, int line_no) const {
    double v = 0;
    if (!ParseDouble(f[col], &v)) Fail(line_no, col, Quoted(f[col]) + " is not a number");
    if (!std::isfinite(v)) Fail(line_no, col, Quoted(f[col]) + " is not finite");
    return v;
  }
  // Empty fields of optional columns (pedestrians in the combined split files) are absent.
  std::optional<double> Optional(const std::vector<std::string_view>& f, int col,
                                 int line_no) const {
    if (col < 0 || f[col].empty()) return std::nullopt;
    return Number(f, col, line_no);
  }

  Row ReadRow(const std::vector<std::string_view>& f, int line_no) const {
    if (static_cast<int>(f.size()) != num_columns_)
      throw InputError(
          path_, "line " + std::to_string(line_no),
          "expected " + std::to_string(num_columns_) + " columns, got " + std::to_string(f.size()));
    Row r;
    r.line = line_no;
    if (col_case_ >= 0) {
      r.case_value = Number(f, col_case_, line_no);
      r.case_id = NormalizeId(f[col_case_]);
    }
    if (f[col_track_].empty()) Fail(line_no, col_track_, "empty track id");
    r.track_id = NormalizeId(f[col_track_]);
    const double frame = Number(f, col_frame_, line_no);
    if (frame != std::floor(frame) || std::abs(frame) > kMaxAbsFrame)
      Fail(line_no, col_frame_, Quoted(f[col_frame_]) + " is not a frame number");
    r.frame = static_cast<int64_t>(frame);
    const double ms = Number(f, col_time_, line_no);
    if (std::abs(ms) > kMaxAbsTimestampMs) Fail(line_no, col_time_, "timestamp out of range");
    r.timestamp_ns = std::llround(ms * 1e6);
    const auto type = AgentType(f[col_type_]);
    if (!type) Fail(line_no, col_type_, "unknown agent type " + Quoted(f[col_type_]));
    r.type = *type;
    r.x = Number(f, col_x_, line_no);
    r.y = Number(f, col_y_, line_no);
    r.vx = Number(f, col_vx_, line_no);
    r.vy = Number(f, col_vy_, line_no);
    r.psi = Optional(f, col_psi_, line_no);
    r.length = Optional(f, col_length_, line_no);
    r.width = Optional(f, col_width_, line_no);
    for (auto [value, col] : {std::pair{r.length, col_length_}, {r.width, col_width_}})
      if (value && !(*value > 0)) Fail(line_no, col, "must be positive");
    return r;
  }

  const std::string& path_;
  int num_columns_ = 0;
  int col_case_ = -1, col_track_ = -1, col_frame_ = -1, col_time_ = -1, col_type_ = -1;
  int col_x_ = -1, col_y_ = -1, col_vx_ = -1, col_vy_ = -1;
  int col_psi_ = -1, col_length_ = -1, col_width_ = -1;
  std::map<int, std::string> names_;  // column index -> header name
};

// One agent over one case (or the whole recording), rows in frame order.
struct TrackRows {
  std::string id;
  ObjectType type = ObjectType::kUnknown;
  std::optional<double> length, width;
  std::vector<int64_t> frames;
  std::vector<AgentState> states;  // all valid
  std::vector<bool> has_psi;       // heading from psi_rad (else derived)
};

struct Group {
  std::string case_id;                  // empty without case_id
  std::vector<TrackRows> tracks;        // in IdLess order
  std::map<int64_t, int64_t> frame_ns;  // timestamps the file gives, by frame
};

// Replaces the file velocity by central differences of the positions (one-sided at the ends,
// dt from the frame numbers) when they disagree by more than the tolerance anywhere; returns
// the largest disagreement (m/s) when replaced.
std::optional<double> CheckVelocity(TrackRows* t, double tolerance_mps) {
  const size_t n = t->states.size();
  if (n < 2) return std::nullopt;
  std::vector<Vec2> fd(n);
  double worst = 0;
  for (size_t i = 0; i < n; ++i) {
    const size_t a = i == 0 ? 0 : i - 1, b = i + 1 == n ? i : i + 1;
    const double dt = static_cast<double>(t->frames[b] - t->frames[a]) * kDtS;
    fd[i] = (1.0 / dt) * (t->states[b].position() - t->states[a].position());
    worst = std::max(worst, Distance(fd[i], {t->states[i].vx, t->states[i].vy}));
  }
  if (!(worst > tolerance_mps)) return std::nullopt;
  for (size_t i = 0; i < n; ++i) t->states[i].vx = fd[i].x, t->states[i].vy = fd[i].y;
  return worst;
}

// Headings for rows without psi_rad: the velocity direction at or above
// kMinSpeedForHeadingMps, else the direction of the displacement over +-kHeadingSpanRows rows
// when it exceeds kMinDisplacementM, else held from the row before (back-filled before the
// first motion; 0 for an agent that never moves).
void FillHeadings(TrackRows* t) {
  const size_t n = t->states.size();
  std::vector<std::optional<double>> heading(n);
  for (size_t i = 0; i < n; ++i) {
    const AgentState& s = t->states[i];
    const Vec2 d = t->states[std::min(i + kHeadingSpanRows, n - 1)].position() -
                   t->states[i - std::min(i, kHeadingSpanRows)].position();
    if (t->has_psi[i])
      heading[i] = s.heading;
    else if (std::hypot(s.vx, s.vy) >= kMinSpeedForHeadingMps)
      heading[i] = std::atan2(s.vy, s.vx);
    else if (Norm(d) > kMinDisplacementM)
      heading[i] = std::atan2(d.y, d.x);
  }
  std::optional<double> held;
  for (size_t i = 0; i < n; ++i) held = heading[i] = heading[i] ? heading[i] : held;
  held.reset();
  for (size_t i = n; i-- > 0;) held = heading[i] = heading[i] ? heading[i] : held;
  for (size_t i = 0; i < n; ++i) t->states[i].heading = heading[i].value_or(0.0);
}

std::vector<Group> GroupRows(const std::string& path, std::vector<Row> rows,
                             const InteractionReadOptions& options,
                             std::vector<std::string>* warnings) {
  std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) {
    if (a.case_value != b.case_value) return a.case_value < b.case_value;
    if (a.case_id != b.case_id) return a.case_id < b.case_id;
    if (a.track_id != b.track_id) return IdLess(a.track_id, b.track_id);
    return a.frame != b.frame ? a.frame < b.frame : a.line < b.line;
  });
  std::vector<Group> groups;
  for (size_t i = 0; i < rows.size(); ++i) {
    const Row& r = rows[i];
    const bool new_case = i == 0 || r.case_id != rows[i - 1].case_id;
    if (new_case) groups.push_back({r.case_id, {}, {}});
    Group& g = groups.back();
    if (new_case || r.track_id != rows[i - 1].track_id)
      g.tracks.push_back({r.track_id, r.type, r.length, r.width, {}, {}, {}});
    else if (r.frame == rows[i - 1].frame)
      throw InputError(path, "line " + std::to_string(r.line),
                       "track " + r.track_id + " frame " + std::to_string(r.frame) +
                           " repeats line " + std::to_string(rows[i - 1].line));
    TrackRows& t = g.tracks.back();
    if (!t.length) t.length = r.length;
    if (!t.width) t.width = r.width;
    t.frames.push_back(r.frame);
    t.states.push_back({true, r.x, r.y, r.psi.value_or(0.0), r.vx, r.vy});
    t.has_psi.push_back(r.psi.has_value());
    g.frame_ns.emplace(r.frame, r.timestamp_ns);
  }
  for (Group& g : groups) {
    for (TrackRows& t : g.tracks) {
      if (const auto worst = CheckVelocity(&t, options.velocity_tolerance_mps); worst && warnings)
        warnings->push_back(path + ": " + (g.case_id.empty() ? "" : "case " + g.case_id + ": ") +
                            "track " + t.id + ": vx/vy disagree with positions (max " +
                            Format1(*worst) + " m/s); using position differences");
      FillHeadings(&t);
    }
  }
  return groups;
}

struct SceneContext {
  std::string path, id_prefix, city;
  std::shared_ptr<const Map> map;
  int observed = 0, steps = 0;
};

// The scene of frames [start, start + steps), or nullopt when no track is valid at every step
// (no focal candidate).
std::optional<Scenario> CutScene(const SceneContext& ctx, const Group& g, int64_t start,
                                 const std::string& label) {
  Scenario s;
  s.id = ctx.id_prefix + "_" + label;
  s.source = "interaction";
  s.city = ctx.city;
  s.source_path = ctx.path;
  s.dt_s = kDtS;
  s.num_timesteps = ctx.steps;
  s.num_observed = ctx.observed;
  s.map = ctx.map;
  const auto anchor = *g.frame_ns.begin();  // frames the file lacks: 10 Hz from here
  for (int64_t f = start; f < start + ctx.steps; ++f) {
    const auto it = g.frame_ns.find(f);
    s.timestamps_ns.push_back(
        it != g.frame_ns.end() ? it->second : anchor.second + (f - anchor.first) * kFrameNs);
  }
  for (const TrackRows& t : g.tracks) {
    const auto begin = std::lower_bound(t.frames.begin(), t.frames.end(), start);
    const auto end = std::lower_bound(begin, t.frames.end(), start + ctx.steps);
    if (begin == end) continue;
    Track track;
    track.id = t.id;
    track.type = t.type;
    track.length_m = t.length;
    track.width_m = t.width;
    track.states.resize(ctx.steps);
    for (auto it = begin; it != end; ++it)
      track.states[*it - start] = t.states[it - t.frames.begin()];
    const int valid = static_cast<int>(end - begin);
    track.category = valid == ctx.steps ? TrackCategory::kScored
                     : valid < 2        ? TrackCategory::kFragment
                                        : TrackCategory::kUnscored;
    s.tracks.push_back(std::move(track));
  }
  // Focal: the scored vehicle-like track with the lowest id, else the lowest scored track.
  auto pick = [&s](bool vehicles_only) {
    for (Track& t : s.tracks)
      if (t.category == TrackCategory::kScored && (!vehicles_only || IsVehicleLike(t.type))) {
        t.category = TrackCategory::kFocal;
        s.focal_track_id = t.id;
        return true;
      }
    return false;
  };
  if (!pick(true) && !pick(false)) return std::nullopt;
  ValidateScenario(s);
  return s;
}

// Scenario name of a track file: the folder of recorded_trackfiles/<scenario>/*_tracks_*.csv,
// else the file stem less a split suffix (DR_USA_Roundabout_FT_train -> DR_USA_Roundabout_FT).
std::string ScenarioNameOf(const fs::path& csv) {
  const std::string file = csv.filename().string();
  if (file.rfind("vehicle_tracks_", 0) == 0 || file.rfind("pedestrian_tracks_", 0) == 0)
    return csv.parent_path().filename().string();
  std::string stem = csv.stem().string();
  for (const char* suffix : {"_train", "_val", "_validation", "_test", "_obs", "_gt"}) {
    const std::string s = suffix;
    if (stem.size() > s.size() && stem.compare(stem.size() - s.size(), s.size(), s) == 0)
      return stem.substr(0, stem.size() - s.size());
  }
  return stem;
}

void CheckOptions(const InteractionReadOptions& o) {
  auto require = [](bool ok, const char* field, const std::string& rule) {
    if (!ok) throw ConfigError(std::string("InteractionReadOptions.") + field, rule);
  };
  require(o.observed_steps >= 1, "observed_steps", "expected >= 1");
  require(o.future_steps >= 0, "future_steps", "expected >= 0");
  require(o.window_stride >= 1, "window_stride", "expected >= 1");
  require(o.centerline_points == 0 || o.centerline_points >= 2, "centerline_points",
          "expected 0 (automatic) or >= 2");
  require(o.velocity_tolerance_mps >= 0, "velocity_tolerance_mps", "expected >= 0 m/s");
  require(std::abs(o.origin_lat) <= 90 && std::abs(o.origin_lon) <= 180, "origin_lat/origin_lon",
          "expected degrees within [-90, 90] x [-180, 180]");
}

}  // namespace

std::shared_ptr<Map> ReadLanelet2Map(const std::string& osm_path,
                                     const InteractionReadOptions& options) {
  CheckOptions(options);
  return OsmReader(osm_path, options).Read();
}

std::string FindInteractionMapFor(const std::string& csv_path) {
  std::error_code ec;
  const fs::path csv = fs::absolute(csv_path, ec).lexically_normal();
  const std::string name = ScenarioNameOf(csv);
  std::string looked;
  fs::path dir = csv.parent_path();
  for (int level = 0; level < 3; ++level, dir = dir.parent_path()) {
    const fs::path candidate = dir / "maps" / (name + ".osm");
    if (fs::is_regular_file(candidate, ec)) return candidate.string();
    looked += (looked.empty() ? "" : ", ") + candidate.string();
    if (dir == dir.parent_path()) break;
  }
  throw InputError(csv_path, "map",
                   "no Lanelet2 map for scenario '" + name + "'; looked at " + looked +
                       " (set InteractionReadOptions::map_path)");
}

std::vector<Scenario> ReadInteractionTracks(const std::string& csv_path,
                                            const InteractionReadOptions& options,
                                            std::vector<std::string>* warnings) {
  CheckOptions(options);
  bool has_case_id = false;
  std::vector<Row> rows = CsvReader(csv_path).Read(&has_case_id);
  const std::string map_path =
      options.map_path.empty() ? FindInteractionMapFor(csv_path) : options.map_path;

  SceneContext ctx;
  ctx.path = csv_path;
  ctx.map = ReadLanelet2Map(map_path, options);
  ctx.city = fs::path(map_path).stem().string();
  // Ids unique across files: "<scenario>_<file stem>" unless the stem already starts with the
  // scenario name (DR_X_train -> "DR_X_train_<case>"; .../DR_X/vehicle_tracks_000.csv ->
  // "DR_X_vehicle_tracks_000_<window>").
  const fs::path csv(csv_path);
  std::error_code ec;
  const std::string scenario = ScenarioNameOf(fs::absolute(csv, ec)), stem = csv.stem().string();
  ctx.id_prefix = stem.rfind(scenario, 0) == 0 ? stem : scenario + "_" + stem;
  ctx.observed = options.observed_steps;
  ctx.steps = options.observed_steps + options.future_steps;

  std::vector<Scenario> scenes;
  int64_t cut = 0;  // candidate windows (cases), kept or not
  for (const Group& g : GroupRows(csv_path, std::move(rows), options, warnings)) {
    if (has_case_id) {
      ++cut;  // one scene per case from its first frame; later frames are ignored
      if (auto s = CutScene(ctx, g, g.frame_ns.begin()->first, g.case_id))
        scenes.push_back(std::move(*s));
      continue;
    }
    // Windows of `steps` frames every `window_stride` frames from the first frame, inside the
    // recording; only those where some track is valid at every step (a run of consecutive
    // frames covering the window) are kept, found from the runs rather than by scanning.
    const int64_t first = g.frame_ns.begin()->first, last = g.frame_ns.rbegin()->first;
    const int64_t stride = options.window_stride;
    if (last - first + 1 >= ctx.steps) cut = (last - first + 1 - ctx.steps) / stride + 1;
    std::set<int64_t> windows;
    for (const TrackRows& t : g.tracks) {
      for (size_t a = 0, b = 0; a < t.frames.size(); a = ++b) {
        while (b + 1 < t.frames.size() && t.frames[b + 1] == t.frames[b] + 1) ++b;
        const int64_t lo = t.frames[a] - first, hi = t.frames[b] - ctx.steps + 1 - first;
        for (int64_t k = (lo + stride - 1) / stride; k * stride <= hi; ++k) windows.insert(k);
      }
    }
    for (int64_t k : windows)
      if (auto s = CutScene(ctx, g, first + k * stride, std::to_string(k)))
        scenes.push_back(std::move(*s));
  }
  if (warnings && static_cast<int64_t>(scenes.size()) < cut)
    warnings->push_back(csv_path + ": " + std::to_string(cut - scenes.size()) + " of " +
                        std::to_string(cut) + (has_case_id ? " cases" : " windows") +
                        " skipped: no track is valid at all " + std::to_string(ctx.steps) +
                        " steps");
  return scenes;
}

}  // namespace cogdrive::io
