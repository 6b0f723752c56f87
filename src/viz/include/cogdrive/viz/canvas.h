// cogdrive/viz/canvas.h — a Cairo canvas in world coordinates (metres, map frame), with the
// primitives every picture of the project uses: maps, agents as oriented boxes, trails,
// trajectories, multimodal forecasts, trajectory trees, legend, scale bar. Written to PNG
// atomically.
//
// Frames: world points are in the scenario's map frame (x east, y north, metres); the image
// is drawn with +y world pointing up. Screen quantities (line widths, text sizes, offsets)
// are in pixels of the output image. Non-finite points are skipped, never passed to Cairo.
//
// Example:
//   cogdrive::viz::Canvas canvas({.width_px = 1200, .height_px = 1200});
//   canvas.SetView({cx, cy}, /*half_width_m=*/60.0);
//   canvas.DrawMap(*scenario.map);
//   canvas.DrawAgentBox(pose, 4.5, 2.0, cogdrive::viz::ColorForType(type));
//   canvas.WritePng("scene.png");
//
// Time-sequenced figures: draw each snapshot on its own Canvas (same view), then Blit the
// panels side by side onto a wider Canvas and write that.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "cogdrive/core/geometry.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/map/map.h"

namespace cogdrive::viz {

struct Color {
  double r = 0, g = 0, b = 0, a = 1;  // 0..1, straight (not premultiplied) alpha
  Color WithAlpha(double alpha) const { return {r, g, b, alpha}; }
  // Mixes towards black: factor 1 keeps the colour, 0 gives black (alpha kept).
  Color Darker(double factor) const { return {r * factor, g * factor, b * factor, a}; }
};

// Fill colour of an agent of this type (a muted categorical palette that reads on a light
// map); static / background / unknown objects are grey.
Color ColorForType(ObjectType type);
// The focal agent (orange) and the ego / AV (green): distinct from every type colour.
Color FocalColor();
Color EgoColor();

// Colours of the map layers, light-background figure style.
struct MapStyle {
  Color drivable_area{0.905, 0.905, 0.905, 1.0};
  Color lane{0.845, 0.845, 0.845, 1.0};
  Color intersection_lane{0.835, 0.850, 0.885, 1.0};  // a cool tint marks intersections
  Color bike_lane{0.830, 0.880, 0.830, 1.0};          // bike / bus tints: outside intersections
  Color bus_lane{0.900, 0.835, 0.835, 1.0};
  Color crossing_base{0.760, 0.760, 0.760, 1.0};
  Color crossing_stripe{0.985, 0.985, 0.985, 1.0};
  Color white_mark{0.30, 0.30, 0.30, 1.0};  // "white" paint, dark on a light background
  Color yellow_mark{0.93, 0.68, 0.05, 1.0};
  Color blue_mark{0.20, 0.40, 0.85, 1.0};
  Color unmarked_boundary{0.74, 0.74, 0.74, 1.0};  // NONE / UNKNOWN outside intersections
  Color centerline{0.60, 0.60, 0.60, 1.0};
};

struct CanvasOptions {
  int width_px = 1200;   // 1..16384
  int height_px = 1200;  // 1..16384
  Color background{1.0, 1.0, 1.0, 1.0};
  MapStyle map;
};

struct LegendEntry {
  std::string label;
  Color color;
  bool line = false;    // a line sample instead of a filled box
  bool dashed = false;  // with `line`: a dashed sample (e.g. ground-truth futures)
};

class Canvas {
 public:
  // Throws cogdrive::ConfigError on a size outside 1..16384 px.
  explicit Canvas(const CanvasOptions& options = {});
  ~Canvas();
  Canvas(const Canvas&) = delete;
  Canvas& operator=(const Canvas&) = delete;

  // World window: centre and half of the visible width in metres (height follows the aspect).
  // Throws cogdrive::ConfigError when the centre is not finite or half_width_m <= 0.
  // Default view: centre (0, 0), half-width 50 m.
  void SetView(Vec2 center_m, double half_width_m);
  // World (map frame, m) -> image pixel (x right, y down; (0, 0) is the top-left corner).
  Vec2 ToPixel(Vec2 world_m) const;
  Vec2 view_center_m() const;
  double half_width_m() const;
  double pixels_per_meter() const;
  int width_px() const;
  int height_px() const;
  const CanvasOptions& options() const;

  // Map layers, bottom to top: drivable areas, lane surfaces (intersection / bike / bus lanes
  // tinted), striped pedestrian crossings, lane boundaries (solid / dashed / double by mark
  // type, yellow for *_YELLOW), thin centrelines with direction chevrons.
  void DrawMap(const Map& map);

  // An oriented box (centre, heading), filled, with a heading notch at the front. Kept at
  // least 6 px long (highlighted: 16 px) so it stays visible when zoomed out. `highlight`
  // adds a heavy dark outline over a white halo. The outline follows fill.a, so a translucent fill
  // gives a "ghost" box.
  void DrawAgentBox(const Pose2& pose, double length_m, double width_m, Color fill,
                    bool highlight = false);
  // A disc (pedestrians) with a heading tick; radius at least 4 px (highlighted: 7 px).
  void DrawAgentDisc(const Pose2& pose, double diameter_m, Color fill, bool highlight = false);

  // Polyline in world coordinates; width in pixels; dashes are pixel-sized.
  void DrawPolyline(const Polyline& line, Color color, double width_px, bool dashed = false);
  // Closed polygon (implicitly closed ring). outline_px <= 0: no outline.
  void DrawPolygon(const Polyline& ring, Color fill, Color outline = {}, double outline_px = 0);
  void DrawPoints(const Polyline& points, Color color, double radius_px);
  // A history trail, oldest point first: opacity and width grow linearly from the oldest
  // point (15 % of color.a, 40 % width) to the newest (color.a, full width).
  void DrawTrail(const Polyline& points, Color color, double width_px);
  // A trajectory with an arrow head at its last point.
  void DrawTrajectory(const Polyline& line, Color color, double width_px, bool dashed = false);
  // Multimodal forecast of one agent: each mode's opacity and width scale with its
  // probability relative to the most likely mode, which is drawn last (on top), with a dot at
  // each endpoint. probabilities.size() must equal modes.size() (checked).
  void DrawForecast(const std::vector<Polyline>& modes, const std::vector<double>& probabilities,
                    Color color);
  // A trajectory tree (e.g. a contingency plan): edges[i] is one path segment, starting where
  // its parent ends; weights[i] in [0, 1] is the probability of reaching it (1 for the trunk).
  // Width and opacity scale with the weight; a dot marks each edge start (branch points).
  // weights.size() must equal edges.size() (checked).
  void DrawTrajectoryTree(const std::vector<Polyline>& edges, const std::vector<double>& weights,
                          Color color);

  // Text centred on a world point, shifted by offset_px (x right, y down), with a white halo.
  void DrawText(Vec2 world_m, const std::string& text, Color color, double size_px = 14,
                Vec2 offset_px = {});

  // Screen-space decorations (sizes scale with the image: reference 1200 px).
  void DrawTitle(const std::string& text);                   // top-left
  void DrawScaleBar();                                       // bottom-left, a round length in m
  void DrawLegend(const std::vector<LegendEntry>& entries);  // top-right, below the title

  // Copies another canvas's image with its top-left corner at (x_px, y_px) of this one.
  void Blit(const Canvas& panel, int x_px, int y_px);

  // The image as 8-bit RGB, row-major from the top-left pixel (width_px * height_px * 3
  // bytes), composited over the background colour: the frames of animations (gif.h).
  std::vector<uint8_t> Rgb() const;
  // Writes PNG through a temporary + rename; throws cogdrive::Error naming the path on
  // failure (missing folder, no permission, a Cairo error while drawing).
  void WritePng(const std::string& path) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cogdrive::viz
