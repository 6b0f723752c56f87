// Cairo implementation of the world-coordinate canvas (see canvas.h).
//
// All drawing happens in image pixels: world points go through ToPixel (y flipped so +y world
// is up) and are clamped far outside the image, so Cairo never sees NaN or coordinates that
// overflow its 24.8 fixed-point format.
#include "cogdrive/viz/canvas.h"

#include <cairo.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <set>
#include <string>
#include <tuple>
#include <utility>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/map/polyline.h"

namespace cogdrive::viz {

namespace {

constexpr int kMaxSidePx = 16384;
constexpr double kReferenceSidePx = 1200.0;  // decorations are sized for a 1200 px image
constexpr double kMaxPixelCoord = 1e6;       // |pixel| clamp, well inside Cairo's range
constexpr const char* kFontFamily = "DejaVu Sans";

void SetSource(cairo_t* cr, Color c) { cairo_set_source_rgba(cr, c.r, c.g, c.b, c.a); }

double Clamp(double v, double lo, double hi) { return std::min(std::max(v, lo), hi); }

Vec2 Lerp(Vec2 a, Vec2 b, double t) { return a + t * (b - a); }

// How a lane boundary is painted, parsed from the Argoverse 2 mark-type spelling.
struct MarkStyle {
  bool marked = false;  // false: NONE / UNKNOWN / unrecognised
  bool is_double = false;
  bool left_dashed = false;  // left / right relative to the boundary's own direction
  bool right_dashed = false;
  Color color;
};

bool StartsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

MarkStyle ParseMark(const std::string& mark, const MapStyle& style) {
  MarkStyle m;
  if (mark.find("YELLOW") != std::string::npos) {
    m.color = style.yellow_mark;
  } else if (mark.find("WHITE") != std::string::npos) {
    m.color = style.white_mark;
  } else if (mark.find("BLUE") != std::string::npos) {
    m.color = style.blue_mark;
  } else {
    return m;
  }
  m.marked = true;
  if (StartsWith(mark, "DOUBLE_SOLID")) {
    m.is_double = true;
  } else if (StartsWith(mark, "DOUBLE_DASH")) {
    m.is_double = m.left_dashed = m.right_dashed = true;
  } else if (StartsWith(mark, "SOLID_DASH")) {
    m.is_double = m.right_dashed = true;
  } else if (StartsWith(mark, "DASH_SOLID")) {
    m.is_double = m.left_dashed = true;
  } else if (StartsWith(mark, "DASH")) {  // DASHED_WHITE, DASHED_YELLOW
    m.left_dashed = m.right_dashed = true;
  }
  return m;
}

// Offsets a pixel-space polyline sideways by offset_px towards the world-left of its
// direction. The image is the world mirrored in y, so for an image direction d that side is
// (d.y, -d.x) / |d| in image coordinates.
Polyline OffsetPixelLine(const Polyline& px, double offset_px) {
  Polyline out;
  out.reserve(px.size());
  for (size_t i = 0; i < px.size(); ++i) {
    const Vec2 a = px[i == 0 ? 0 : i - 1];
    const Vec2 b = px[i + 1 < px.size() ? i + 1 : i];
    const Vec2 d = b - a;
    const double n = Norm(d);
    if (n <= 0) {
      out.push_back(px[i]);
      continue;
    }
    out.push_back(px[i] + (offset_px / n) * Vec2{d.y, -d.x});
  }
  return out;
}

}  // namespace

Color ColorForType(ObjectType type) {
  switch (type) {
    case ObjectType::kVehicle:
      return {0.306, 0.475, 0.655, 1.0};  // blue
    case ObjectType::kBus:
      return {0.557, 0.420, 0.722, 1.0};  // purple
    case ObjectType::kPedestrian:
      return {0.882, 0.341, 0.349, 1.0};  // red
    case ObjectType::kCyclist:
      return {0.827, 0.447, 0.584, 1.0};  // pink
    case ObjectType::kMotorcyclist:
      return {0.612, 0.459, 0.373, 1.0};  // brown
    case ObjectType::kRiderlessBicycle:
      return {0.850, 0.690, 0.750, 1.0};
    case ObjectType::kConstruction:
      return {0.780, 0.640, 0.380, 1.0};  // muted amber
    case ObjectType::kStatic:
    case ObjectType::kBackground:
    case ObjectType::kUnknown:
      return {0.620, 0.620, 0.620, 1.0};  // grey
  }
  return {0.620, 0.620, 0.620, 1.0};
}

Color FocalColor() { return {0.949, 0.557, 0.169, 1.0}; }  // orange
Color EgoColor() { return {0.349, 0.631, 0.310, 1.0}; }    // green

struct Canvas::Impl {
  CanvasOptions options;
  cairo_surface_t* surface = nullptr;
  cairo_t* cr = nullptr;
  Vec2 center{0.0, 0.0};     // view centre, map frame, m
  double half_width = 50.0;  // m
  double scale = 1.0;        // px per m
  double ui = 1.0;           // decoration scale: image side / 1200 px

  ~Impl() {
    if (cr) cairo_destroy(cr);
    if (surface) cairo_surface_destroy(surface);
  }

  Vec2 ToPixel(Vec2 w) const {
    return {0.5 * options.width_px + (w.x - center.x) * scale,
            0.5 * options.height_px - (w.y - center.y) * scale};
  }
  // ToPixel clamped for Cairo (callers have already rejected non-finite points).
  Vec2 Px(Vec2 w) const {
    const Vec2 p = ToPixel(w);
    return {Clamp(p.x, -kMaxPixelCoord, kMaxPixelCoord),
            Clamp(p.y, -kMaxPixelCoord, kMaxPixelCoord)};
  }

  // True when the polyline's bounding box comes within margin_m of the visible window.
  bool InView(const Polyline& line, double margin_m) const {
    double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
    for (const Vec2& p : line) {
      if (!IsFinite(p)) continue;
      x0 = std::min(x0, p.x), x1 = std::max(x1, p.x);
      y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
    }
    if (!(x0 <= x1)) return false;
    const double hw = half_width + margin_m;
    const double hh = half_width * options.height_px / options.width_px + margin_m;
    return x1 >= center.x - hw && x0 <= center.x + hw && y1 >= center.y - hh && y0 <= center.y + hh;
  }

  // Finite points of `line` in pixels (non-finite ones dropped).
  Polyline PixelPoints(const Polyline& line) const {
    Polyline out;
    out.reserve(line.size());
    for (const Vec2& p : line)
      if (IsFinite(p)) out.push_back(Px(p));
    return out;
  }

  // Open path through the finite points; a non-finite point breaks the line. Returns false
  // when nothing was added.
  bool AppendOpenPath(const Polyline& line) const {
    bool any = false, pen_down = false;
    for (const Vec2& w : line) {
      if (!IsFinite(w)) {
        pen_down = false;
        continue;
      }
      const Vec2 p = Px(w);
      if (pen_down) {
        cairo_line_to(cr, p.x, p.y);
        any = true;
      } else {
        cairo_move_to(cr, p.x, p.y);
        pen_down = true;
      }
    }
    return any;
  }
  void AppendPixelPath(const Polyline& px, bool close) const {
    if (px.empty()) return;
    cairo_move_to(cr, px[0].x, px[0].y);
    for (size_t i = 1; i < px.size(); ++i) cairo_line_to(cr, px[i].x, px[i].y);
    if (close) cairo_close_path(cr);
  }
  // Closed ring through the finite points; false (nothing added) with fewer than 3.
  bool AppendRing(const Polyline& ring) const {
    const Polyline px = PixelPoints(ring);
    if (px.size() < 3) return false;
    AppendPixelPath(px, /*close=*/true);
    return true;
  }

  void StrokeLine(const Polyline& world, Color color, double width_px, bool dashed) const {
    if (!(width_px > 0) || !AppendOpenPath(world)) {
      cairo_new_path(cr);
      return;
    }
    cairo_save(cr);
    SetSource(cr, color);
    cairo_set_line_width(cr, width_px);
    cairo_set_line_cap(cr, dashed ? CAIRO_LINE_CAP_BUTT : CAIRO_LINE_CAP_ROUND);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    if (dashed) {
      const double pattern[2] = {std::max(6.0, 3.0 * width_px + 3.0),
                                 std::max(4.0, 2.0 * width_px + 3.0)};
      cairo_set_dash(cr, pattern, 2, 0.0);
    }
    cairo_stroke(cr);
    cairo_restore(cr);
  }

  void FillDisc(Vec2 px, double radius_px, Color color) const {
    cairo_new_path(cr);
    cairo_arc(cr, px.x, px.y, radius_px, 0.0, 2.0 * kPi);
    SetSource(cr, color);
    cairo_fill(cr);
  }

  void SelectFont(double size_px, bool bold) const {
    cairo_select_font_face(cr, kFontFamily, CAIRO_FONT_SLANT_NORMAL,
                           bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, size_px);
  }
  // Text with its baseline origin at (x, y) pixels, drawn over a white halo.
  void HaloText(double x, double y, const std::string& text, Color color, double size_px) const {
    cairo_new_path(cr);
    cairo_move_to(cr, x, y);
    cairo_text_path(cr, text.c_str());
    cairo_save(cr);
    cairo_set_source_rgba(cr, 1.0, 1.0, 1.0, 0.9 * color.a);
    cairo_set_line_width(cr, std::max(2.0, 0.22 * size_px));
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    cairo_stroke_preserve(cr);
    cairo_restore(cr);
    SetSource(cr, color);
    cairo_fill(cr);
  }

  // One lane boundary with its paint: single or double, solid or dashed (world-sized dashes).
  void DrawBoundary(const Polyline& world, const MarkStyle& mark) const {
    const Polyline px = PixelPoints(world);
    if (px.size() < 2) return;
    const double width = Clamp(0.13 * scale, 1.0, 2.6);
    const double dash_px = std::max(4.0, 3.0 * scale);  // 3 m paint, 3 m gap (m * px/m)
    auto stroke = [&](const Polyline& line, bool dashed) {
      AppendPixelPath(line, false);
      cairo_save(cr);
      SetSource(cr, mark.color);
      cairo_set_line_width(cr, width);
      cairo_set_line_cap(cr, CAIRO_LINE_CAP_BUTT);
      cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
      if (dashed) {
        const double pattern[2] = {dash_px, dash_px};
        cairo_set_dash(cr, pattern, 2, 0.0);
      }
      cairo_stroke(cr);
      cairo_restore(cr);
    };
    if (!mark.is_double) {
      stroke(px, mark.left_dashed);
      return;
    }
    const double d = std::max(1.25 * width, 0.15 * scale);
    stroke(OffsetPixelLine(px, +d), mark.left_dashed);
    stroke(OffsetPixelLine(px, -d), mark.right_dashed);
  }

  // Zebra stripes across a crossing: bars spanning between its two long sides, repeated
  // along them every 1.2 m (0.6 m paint).
  void DrawCrossing(const Crossing& crossing, const MapStyle& style) const {
    const Polyline ring = crossing.Polygon();
    if (ring.size() < 4 || !InView(ring, 5.0)) return;
    for (const Vec2& p : ring)
      if (!IsFinite(p)) return;
    if (AppendRing(ring)) {
      SetSource(cr, style.crossing_base);
      cairo_fill(cr);
    }
    // Corners in ring order a0 a1 b1 b0. Sides a0->a1 / b0->b1 (edge1 / edge2) or
    // a0->b0 / a1->b1: stripes are repeated along the longer pair.
    Vec2 s0 = ring[0], s1 = ring[1], t0 = ring[3], t1 = ring[2];
    if (Distance(s0, s1) + Distance(t0, t1) < Distance(s0, t0) + Distance(s1, t1)) {
      s1 = ring[3];
      t0 = ring[1];
    }
    const double period_m = 1.2, paint_m = 0.6;
    const double length = 0.5 * (Distance(s0, s1) + Distance(t0, t1));
    if (length <= 0 || paint_m * scale < 1.5) return;  // stripes would blur into the base
    const int n = static_cast<int>(std::floor(length / period_m));
    const double lead = 0.5 * (length - n * period_m + (period_m - paint_m));
    SetSource(cr, style.crossing_stripe);
    for (int k = 0; k < n; ++k) {
      const double u0 = (lead + k * period_m) / length, u1 = u0 + paint_m / length;
      const Polyline bar = {Lerp(s0, s1, u0), Lerp(s0, s1, u1), Lerp(t0, t1, u1), Lerp(t0, t1, u0)};
      if (AppendRing(bar)) cairo_fill(cr);
    }
  }

  // Thin centreline with ">" chevrons pointing in the direction of travel.
  void DrawCenterline(const Polyline& line, const MapStyle& style) const {
    if (line.size() < 2) return;
    StrokeLine(line, style.centerline, 0.8, false);
    const double length = Length(line);
    if (!(length > 0)) return;
    const double spacing_m = std::max(10.0, 70.0 / scale);  // >= 70 px between chevrons
    const double arm_m = Clamp(0.55 * scale, 3.0, 6.0) / scale;
    const int n = std::max(1, static_cast<int>(std::floor(length / spacing_m)));
    const double step = length / n;
    cairo_save(cr);
    SetSource(cr, style.centerline);
    cairo_set_line_width(cr, 1.0);
    cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_MITER);
    for (int k = 0; k < n; ++k) {
      const double s = (k + 0.5) * step;
      const Vec2 tip = Interpolate(line, s);
      const double h = HeadingAt(line, s);
      if (!IsFinite(tip) || !std::isfinite(h)) continue;
      const Pose2 pose{tip, h};
      const Vec2 a = Px(pose.ToParent({-arm_m, 0.8 * arm_m}));
      const Vec2 b = Px(pose.ToParent({0.0, 0.0}));
      const Vec2 c = Px(pose.ToParent({-arm_m, -0.8 * arm_m}));
      cairo_move_to(cr, a.x, a.y);
      cairo_line_to(cr, b.x, b.y);
      cairo_line_to(cr, c.x, c.y);
    }
    cairo_stroke(cr);
    cairo_restore(cr);
  }

  // Outline of an agent shape already on the path (preserved for the caller's fill).
  void StrokeAgentOutline(Color fill, bool highlight, bool halo_pass) const {
    cairo_save(cr);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    if (halo_pass) {
      cairo_set_source_rgba(cr, 1.0, 1.0, 1.0, 0.95 * fill.a);
      cairo_set_line_width(cr, 6.0);
    } else if (highlight) {
      cairo_set_source_rgba(cr, 0.08, 0.08, 0.08, fill.a);
      cairo_set_line_width(cr, 2.2);
    } else {
      SetSource(cr, fill.Darker(0.62));
      cairo_set_line_width(cr, 1.0);
    }
    cairo_stroke_preserve(cr);
    cairo_restore(cr);
  }
};

Canvas::Canvas(const CanvasOptions& options) : impl_(std::make_unique<Impl>()) {
  if (options.width_px < 1 || options.width_px > kMaxSidePx)
    throw ConfigError("width_px", "must be in [1, 16384], got " + std::to_string(options.width_px));
  if (options.height_px < 1 || options.height_px > kMaxSidePx)
    throw ConfigError("height_px",
                      "must be in [1, 16384], got " + std::to_string(options.height_px));
  Impl& im = *impl_;
  im.options = options;
  im.surface = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, options.width_px, options.height_px);
  if (cairo_surface_status(im.surface) != CAIRO_STATUS_SUCCESS)
    throw Error(std::string("viz: cannot create a ") + std::to_string(options.width_px) + "x" +
                std::to_string(options.height_px) +
                " image: " + cairo_status_to_string(cairo_surface_status(im.surface)));
  im.cr = cairo_create(im.surface);
  im.ui = std::min(options.width_px, options.height_px) / kReferenceSidePx;
  SetSource(im.cr, options.background);
  cairo_set_operator(im.cr, CAIRO_OPERATOR_SOURCE);
  cairo_paint(im.cr);
  cairo_set_operator(im.cr, CAIRO_OPERATOR_OVER);
  SetView({0.0, 0.0}, 50.0);
}

Canvas::~Canvas() = default;

void Canvas::SetView(Vec2 center_m, double half_width_m) {
  if (!IsFinite(center_m)) throw ConfigError("view center", "must be finite");
  if (!std::isfinite(half_width_m) || half_width_m <= 0)
    throw ConfigError("half_width_m",
                      "must be finite and > 0, got " + std::to_string(half_width_m));
  impl_->center = center_m;
  impl_->half_width = half_width_m;
  impl_->scale = 0.5 * impl_->options.width_px / half_width_m;
}

Vec2 Canvas::ToPixel(Vec2 world_m) const { return impl_->ToPixel(world_m); }
Vec2 Canvas::view_center_m() const { return impl_->center; }
double Canvas::half_width_m() const { return impl_->half_width; }
double Canvas::pixels_per_meter() const { return impl_->scale; }
int Canvas::width_px() const { return impl_->options.width_px; }
int Canvas::height_px() const { return impl_->options.height_px; }
const CanvasOptions& Canvas::options() const { return impl_->options; }

void Canvas::DrawMap(const Map& map) {
  const Impl& im = *impl_;
  cairo_t* cr = im.cr;
  const MapStyle& style = im.options.map;
  constexpr double kMarginM = 5.0;

  for (const DrivableArea& area : map.drivable_areas) {
    if (!im.InView(area.boundary, kMarginM) || !im.AppendRing(area.boundary)) continue;
    SetSource(cr, style.drivable_area);
    cairo_fill(cr);
  }

  // Lane surfaces: plain lanes first, intersection lanes (tinted) over them.
  for (int pass = 0; pass < 2; ++pass) {
    for (const LaneSegment& lane : map.lane_segments) {
      if (lane.is_intersection != (pass == 1)) continue;
      Polyline ring = lane.left_boundary;
      ring.insert(ring.end(), lane.right_boundary.rbegin(), lane.right_boundary.rend());
      if (!im.InView(ring, kMarginM) || !im.AppendRing(ring)) continue;
      // Inside intersections the intersection tint wins: bike / bus tints there would
      // only streak across the junction.
      Color fill = style.lane;
      if (lane.is_intersection)
        fill = style.intersection_lane;
      else if (lane.lane_type == LaneType::kBike)
        fill = style.bike_lane;
      else if (lane.lane_type == LaneType::kBus)
        fill = style.bus_lane;
      SetSource(cr, fill);
      cairo_fill_preserve(cr);
      // A hairline of the same colour closes the antialiasing seams between adjacent lanes.
      cairo_set_line_width(cr, 1.0);
      cairo_stroke(cr);
    }
  }

  for (const Crossing& crossing : map.crossings) im.DrawCrossing(crossing, style);

  // Boundaries: shared boundaries appear in both neighbours; draw each painted line once
  // (keyed by mark type and its unordered end points, 0.1 m resolution). Unmarked ones
  // (not drawn inside intersections, where they would only add clutter) go first, painted
  // marks over them.
  std::set<std::tuple<std::string, long, long, long, long>> seen;
  auto fresh = [&seen](const Polyline& line, const std::string& mark) {
    auto q = [](double v) { return std::lround(v * 10.0); };
    std::pair<long, long> a{q(line.front().x), q(line.front().y)};
    std::pair<long, long> b{q(line.back().x), q(line.back().y)};
    if (b < a) std::swap(a, b);
    return seen.emplace(mark, a.first, a.second, b.first, b.second).second;
  };
  std::vector<std::pair<const Polyline*, MarkStyle>> marked;
  for (const LaneSegment& lane : map.lane_segments) {
    const std::pair<const Polyline*, const std::string*> sides[2] = {
        {&lane.left_boundary, &lane.left_mark_type}, {&lane.right_boundary, &lane.right_mark_type}};
    for (const auto& [line, mark_type] : sides) {
      if (line->size() < 2 || !im.InView(*line, kMarginM)) continue;
      const MarkStyle mark = ParseMark(*mark_type, style);
      if (!IsFinite(line->front()) || !IsFinite(line->back())) continue;
      if (!fresh(*line, mark.marked ? *mark_type : std::string("NONE"))) continue;
      if (mark.marked) {
        marked.emplace_back(line, mark);
      } else if (!lane.is_intersection) {
        im.StrokeLine(*line, style.unmarked_boundary, 0.9, false);
      }
    }
  }
  for (const auto& [line, mark] : marked) im.DrawBoundary(*line, mark);

  for (const LaneSegment& lane : map.lane_segments)
    if (im.InView(lane.centerline, kMarginM)) im.DrawCenterline(lane.centerline, style);
}

void Canvas::DrawAgentBox(const Pose2& pose, double length_m, double width_m, Color fill,
                          bool highlight) {
  const Impl& im = *impl_;
  if (!IsFinite(pose.position) || !std::isfinite(pose.heading) || !std::isfinite(length_m) ||
      !std::isfinite(width_m) || length_m <= 0 || width_m <= 0)
    return;
  const double min_length_px = highlight ? 16.0 : 6.0;
  if (length_m * im.scale < min_length_px) {
    const double grow = min_length_px / (length_m * im.scale);
    length_m *= grow;
    width_m *= grow;
  }
  const double hl = 0.5 * length_m, hw = 0.5 * width_m;
  const Polyline corners = {pose.ToParent({hl, hw}), pose.ToParent({-hl, hw}),
                            pose.ToParent({-hl, -hw}), pose.ToParent({hl, -hw})};
  cairo_t* cr = im.cr;
  cairo_new_path(cr);
  if (!im.AppendRing(corners)) return;
  if (highlight) im.StrokeAgentOutline(fill, true, /*halo_pass=*/true);
  SetSource(cr, fill);
  cairo_fill_preserve(cr);
  im.StrokeAgentOutline(fill, highlight, /*halo_pass=*/false);
  cairo_new_path(cr);
  // Heading notch: a light triangle in the front part of the box (the centre stays clear).
  if (length_m * im.scale >= 12.0) {
    const double depth = std::min(0.35 * length_m, 0.9 * width_m);
    const Polyline notch = {pose.ToParent({hl - 0.08 * depth, 0.0}),
                            pose.ToParent({hl - depth, 0.55 * hw}),
                            pose.ToParent({hl - depth, -0.55 * hw})};
    if (im.AppendRing(notch)) {
      cairo_set_source_rgba(cr, 1.0, 1.0, 1.0, 0.85 * fill.a);
      cairo_fill(cr);
    }
  }
}

void Canvas::DrawAgentDisc(const Pose2& pose, double diameter_m, Color fill, bool highlight) {
  const Impl& im = *impl_;
  if (!IsFinite(pose.position) || !std::isfinite(pose.heading) || !std::isfinite(diameter_m) ||
      diameter_m <= 0)
    return;
  const double r_px = std::max(highlight ? 7.0 : 4.0, 0.5 * diameter_m * im.scale);
  const Vec2 c = im.Px(pose.position);
  cairo_t* cr = im.cr;
  cairo_new_path(cr);
  cairo_arc(cr, c.x, c.y, r_px, 0.0, 2.0 * kPi);
  if (highlight) im.StrokeAgentOutline(fill, true, /*halo_pass=*/true);
  SetSource(cr, fill);
  cairo_fill_preserve(cr);
  im.StrokeAgentOutline(fill, highlight, /*halo_pass=*/false);
  cairo_new_path(cr);
  // Heading tick: a small wedge at the front rim.
  if (r_px >= 4.5) {
    const double dx = std::cos(pose.heading), dy = -std::sin(pose.heading);  // image frame
    const Vec2 tip{c.x + 1.55 * r_px * dx, c.y + 1.55 * r_px * dy};
    const Vec2 l{c.x + 0.75 * r_px * dx - 0.5 * r_px * dy,
                 c.y + 0.75 * r_px * dy + 0.5 * r_px * dx};
    const Vec2 r{c.x + 0.75 * r_px * dx + 0.5 * r_px * dy,
                 c.y + 0.75 * r_px * dy - 0.5 * r_px * dx};
    cairo_move_to(cr, tip.x, tip.y);
    cairo_line_to(cr, l.x, l.y);
    cairo_line_to(cr, r.x, r.y);
    cairo_close_path(cr);
    SetSource(cr, highlight ? Color{0.08, 0.08, 0.08, fill.a} : fill.Darker(0.62));
    cairo_fill(cr);
  }
}

void Canvas::DrawPolyline(const Polyline& line, Color color, double width_px, bool dashed) {
  impl_->StrokeLine(line, color, width_px, dashed);
}

void Canvas::DrawPolygon(const Polyline& ring, Color fill, Color outline, double outline_px) {
  cairo_t* cr = impl_->cr;
  cairo_new_path(cr);
  if (!impl_->AppendRing(ring)) return;
  SetSource(cr, fill);
  if (outline_px > 0) {
    cairo_fill_preserve(cr);
    SetSource(cr, outline);
    cairo_set_line_width(cr, outline_px);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    cairo_stroke(cr);
  } else {
    cairo_fill(cr);
  }
}

void Canvas::DrawPoints(const Polyline& points, Color color, double radius_px) {
  if (!(radius_px > 0)) return;
  for (const Vec2& p : points)
    if (IsFinite(p)) impl_->FillDisc(impl_->Px(p), radius_px, color);
}

void Canvas::DrawTrail(const Polyline& points, Color color, double width_px) {
  const Polyline px = impl_->PixelPoints(points);
  if (px.size() < 2 || !(width_px > 0)) return;
  cairo_t* cr = impl_->cr;
  cairo_save(cr);
  // Butt caps: consecutive translucent segments do not overlap (no beads at the joints).
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_BUTT);
  const double last = static_cast<double>(px.size() - 1);
  for (size_t i = 1; i < px.size(); ++i) {
    if (Distance(px[i - 1], px[i]) < 1e-3) continue;
    const double recency = i / last;  // (0, 1], 1 = newest segment
    SetSource(cr, color.WithAlpha(color.a * (0.15 + 0.85 * recency)));
    cairo_set_line_width(cr, width_px * (0.4 + 0.6 * recency));
    cairo_move_to(cr, px[i - 1].x, px[i - 1].y);
    cairo_line_to(cr, px[i].x, px[i].y);
    cairo_stroke(cr);
  }
  cairo_restore(cr);
}

void Canvas::DrawTrajectory(const Polyline& line, Color color, double width_px, bool dashed) {
  const Polyline px = impl_->PixelPoints(line);
  if (px.size() < 2 || !(width_px > 0)) return;
  impl_->StrokeLine(line, color, width_px, dashed);
  // Arrow head along the last segment longer than half a pixel.
  const Vec2 tip = px.back();
  size_t k = px.size() - 1;
  while (k > 0 && Distance(px[k - 1], tip) < 0.5) --k;
  if (k == 0) return;
  const Vec2 d = (1.0 / Distance(px[k - 1], tip)) * (tip - px[k - 1]);
  const Vec2 n{-d.y, d.x};
  const double size = std::max(7.0, 3.2 * width_px);
  const Vec2 base = tip - size * d;
  cairo_t* cr = impl_->cr;
  cairo_new_path(cr);
  cairo_move_to(cr, tip.x + 0.3 * size * d.x, tip.y + 0.3 * size * d.y);
  cairo_line_to(cr, base.x + 0.5 * size * n.x, base.y + 0.5 * size * n.y);
  cairo_line_to(cr, base.x - 0.5 * size * n.x, base.y - 0.5 * size * n.y);
  cairo_close_path(cr);
  SetSource(cr, color);
  cairo_fill(cr);
}

void Canvas::DrawForecast(const std::vector<Polyline>& modes,
                          const std::vector<double>& probabilities, Color color) {
  COGDRIVE_CHECK(modes.size() == probabilities.size(), "DrawForecast: one probability per mode");
  double p_max = 0.0;
  for (double p : probabilities)
    if (std::isfinite(p)) p_max = std::max(p_max, p);
  auto relative = [&](size_t i) {
    const double p = probabilities[i];
    if (!(p_max > 0)) return 1.0;  // no usable probabilities: draw the modes alike
    return std::isfinite(p) ? Clamp(p / p_max, 0.0, 1.0) : 0.0;
  };
  std::vector<size_t> order(modes.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return relative(a) < relative(b); });
  for (size_t i : order) {
    const double rel = relative(i);
    const Color c = color.WithAlpha(color.a * (0.18 + 0.82 * rel));
    const double width = 1.2 + 2.6 * rel;
    impl_->StrokeLine(modes[i], c, width, false);
    for (auto it = modes[i].rbegin(); it != modes[i].rend(); ++it) {
      if (!IsFinite(*it)) continue;
      impl_->FillDisc(impl_->Px(*it), 1.0 + 0.9 * width, c);
      break;
    }
  }
}

void Canvas::DrawTrajectoryTree(const std::vector<Polyline>& edges,
                                const std::vector<double>& weights, Color color) {
  COGDRIVE_CHECK(edges.size() == weights.size(), "DrawTrajectoryTree: one weight per edge");
  for (size_t i = 0; i < edges.size(); ++i) {
    const double w = std::isfinite(weights[i]) ? Clamp(weights[i], 0.0, 1.0) : 0.0;
    const Color c = color.WithAlpha(color.a * (0.3 + 0.7 * w));
    const double width = 1.0 + 3.0 * w;
    impl_->StrokeLine(edges[i], c, width, false);
    for (const Vec2& p : edges[i]) {
      if (!IsFinite(p)) continue;
      impl_->FillDisc(impl_->Px(p), 1.5 + 0.6 * width, color.WithAlpha(color.a));
      break;
    }
  }
}

void Canvas::DrawText(Vec2 world_m, const std::string& text, Color color, double size_px,
                      Vec2 offset_px) {
  const Impl& im = *impl_;
  if (text.empty() || !IsFinite(world_m) || !IsFinite(offset_px) || !(size_px > 0)) return;
  const Vec2 p = im.Px(world_m) + offset_px;
  im.SelectFont(size_px, /*bold=*/true);
  cairo_text_extents_t ext;
  cairo_text_extents(im.cr, text.c_str(), &ext);
  im.HaloText(p.x - (0.5 * ext.width + ext.x_bearing), p.y - (0.5 * ext.height + ext.y_bearing),
              text, color, size_px);
}

void Canvas::DrawTitle(const std::string& text) {
  const Impl& im = *impl_;
  if (text.empty()) return;
  const double size = 24.0 * im.ui;
  im.SelectFont(size, /*bold=*/true);
  cairo_font_extents_t fe;
  cairo_font_extents(im.cr, &fe);
  im.HaloText(18.0 * im.ui, 14.0 * im.ui + fe.ascent, text, {0.10, 0.10, 0.10, 1.0}, size);
}

void Canvas::DrawScaleBar() {
  const Impl& im = *impl_;
  cairo_t* cr = im.cr;
  // Nice round length (1, 2 or 5 x 10^k m) of at most a fifth of the visible width.
  const double target = 0.4 * im.half_width;
  const double base = std::pow(10.0, std::floor(std::log10(target)));
  double length_m = base;
  for (double m : {5.0, 2.0, 1.0}) {
    if (m * base <= target) {
      length_m = m * base;
      break;
    }
  }
  const double bar_px = length_m * im.scale;
  const double thick = 6.0 * im.ui, margin = 22.0 * im.ui, pad = 8.0 * im.ui;
  const double x0 = margin + pad, y0 = im.options.height_px - margin - pad - thick;

  char label[32];
  std::snprintf(label, sizeof label, "%g m", length_m);
  const double text_size = 16.0 * im.ui;
  im.SelectFont(text_size, /*bold=*/false);
  cairo_text_extents_t ext;
  cairo_text_extents(cr, label, &ext);

  // Backing panel, then a two-tone bar (black / white halves, black frame) and its label.
  const double panel_h = thick + ext.height + 3.0 * pad;
  cairo_rectangle(cr, x0 - pad, y0 + thick + pad - panel_h, bar_px + 2.0 * pad, panel_h);
  cairo_set_source_rgba(cr, 1.0, 1.0, 1.0, 0.85);
  cairo_fill(cr);
  cairo_rectangle(cr, x0, y0, 0.5 * bar_px, thick);
  cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
  cairo_fill(cr);
  cairo_rectangle(cr, x0 + 0.5 * bar_px, y0, 0.5 * bar_px, thick);
  cairo_set_source_rgb(cr, 1.0, 1.0, 1.0);
  cairo_fill_preserve(cr);
  cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
  cairo_set_line_width(cr, 1.0);
  cairo_stroke(cr);
  cairo_rectangle(cr, x0, y0, bar_px, thick);
  cairo_stroke(cr);
  cairo_move_to(cr, x0 + 0.5 * bar_px - (0.5 * ext.width + ext.x_bearing), y0 - pad);
  cairo_show_text(cr, label);
}

void Canvas::DrawLegend(const std::vector<LegendEntry>& entries) {
  const Impl& im = *impl_;
  if (entries.empty()) return;
  cairo_t* cr = im.cr;
  const double size = 16.0 * im.ui, row = 25.0 * im.ui, pad = 12.0 * im.ui;
  const double sample_w = 24.0 * im.ui, sample_h = 12.0 * im.ui, gap = 10.0 * im.ui;
  im.SelectFont(size, /*bold=*/false);
  double text_w = 0.0;
  for (const LegendEntry& e : entries) {
    cairo_text_extents_t ext;
    cairo_text_extents(cr, e.label.c_str(), &ext);
    text_w = std::max(text_w, ext.x_advance);
  }
  const double box_w = 2.0 * pad + sample_w + gap + text_w;
  const double box_h = 2.0 * pad + row * entries.size() - (row - size);
  // below the title line (DrawTitle: 14 px + a 24 px font), which it would otherwise cover
  const double x0 = im.options.width_px - 18.0 * im.ui - box_w, y0 = 56.0 * im.ui;
  cairo_rectangle(cr, x0, y0, box_w, box_h);
  cairo_set_source_rgba(cr, 1.0, 1.0, 1.0, 0.92);
  cairo_fill_preserve(cr);
  cairo_set_source_rgba(cr, 0.55, 0.55, 0.55, 1.0);
  cairo_set_line_width(cr, 1.0);
  cairo_stroke(cr);
  cairo_font_extents_t fe;
  cairo_font_extents(cr, &fe);
  for (size_t i = 0; i < entries.size(); ++i) {
    const LegendEntry& e = entries[i];
    const double mid_y = y0 + pad + row * i + 0.5 * size;  // vertical centre of the row
    const double sx = x0 + pad;
    if (e.line) {
      cairo_save(cr);
      cairo_move_to(cr, sx, mid_y);
      cairo_line_to(cr, sx + sample_w, mid_y);
      SetSource(cr, e.color);
      cairo_set_line_width(cr, 3.0 * im.ui);
      cairo_set_line_cap(cr, e.dashed ? CAIRO_LINE_CAP_BUTT : CAIRO_LINE_CAP_ROUND);
      if (e.dashed) {
        const double pattern[2] = {0.3 * sample_w, 0.2 * sample_w};  // 2.5 dashes per sample
        cairo_set_dash(cr, pattern, 2, 0.0);
      }
      cairo_stroke(cr);
      cairo_restore(cr);
    } else {
      cairo_rectangle(cr, sx, mid_y - 0.5 * sample_h, sample_w, sample_h);
      SetSource(cr, e.color);
      cairo_fill_preserve(cr);
      SetSource(cr, e.color.Darker(0.62));
      cairo_set_line_width(cr, 1.0);
      cairo_stroke(cr);
    }
    cairo_set_source_rgb(cr, 0.12, 0.12, 0.12);
    cairo_move_to(cr, sx + sample_w + gap, mid_y + 0.5 * (fe.ascent - fe.descent));
    cairo_show_text(cr, e.label.c_str());
  }
}

void Canvas::Blit(const Canvas& panel, int x_px, int y_px) {
  cairo_surface_flush(panel.impl_->surface);
  cairo_t* cr = impl_->cr;
  cairo_save(cr);
  cairo_set_source_surface(cr, panel.impl_->surface, x_px, y_px);
  cairo_paint(cr);
  cairo_restore(cr);
}

std::vector<uint8_t> Canvas::Rgb() const {
  cairo_surface_flush(impl_->surface);
  const int w = cairo_image_surface_get_width(impl_->surface);
  const int h = cairo_image_surface_get_height(impl_->surface);
  const int stride = cairo_image_surface_get_stride(impl_->surface);
  const unsigned char* data = cairo_image_surface_get_data(impl_->surface);
  const cairo_format_t format = cairo_image_surface_get_format(impl_->surface);
  std::vector<uint8_t> rgb(static_cast<size_t>(w) * h * 3);
  const Color bg = impl_->options.background;
  for (int y = 0; y < h; ++y) {
    const uint32_t* row = reinterpret_cast<const uint32_t*>(data + static_cast<size_t>(y) * stride);
    for (int x = 0; x < w; ++x) {
      const uint32_t p = row[x];  // premultiplied ARGB in native byte order
      const double a = format == CAIRO_FORMAT_ARGB32 ? ((p >> 24) & 0xff) / 255.0 : 1.0;
      const double c[3] = {((p >> 16) & 0xff) / 255.0, ((p >> 8) & 0xff) / 255.0, (p & 0xff) / 255.0};
      const double b[3] = {bg.r, bg.g, bg.b};
      uint8_t* out = &rgb[(static_cast<size_t>(y) * w + x) * 3];
      for (int k = 0; k < 3; ++k)
        out[k] = static_cast<uint8_t>(std::lround(255.0 * Clamp(c[k] + (1.0 - a) * b[k], 0.0, 1.0)));
    }
  }
  return rgb;
}

void Canvas::WritePng(const std::string& path) const {
  const cairo_status_t draw_status = cairo_status(impl_->cr);
  if (draw_status != CAIRO_STATUS_SUCCESS)
    throw Error(path +
                ": cannot write PNG: drawing failed: " + cairo_status_to_string(draw_status));
  cairo_surface_flush(impl_->surface);
  AtomicFile file(path);
  errno = 0;
  const cairo_status_t status =
      cairo_surface_write_to_png(impl_->surface, file.temp_path().c_str());
  if (status != CAIRO_STATUS_SUCCESS) {
    // Cairo reports only "error while writing"; errno from its fopen/fwrite says why.
    const std::string reason = errno != 0 ? std::string(" (") + std::strerror(errno) + ")" : "";
    throw Error(path + ": cannot write PNG: " + cairo_status_to_string(status) + reason);
  }
  file.Commit();
}

}  // namespace cogdrive::viz
