// A scenario drawn as a figure (see scene_render.h).
#include "cogdrive/viz/scene_render.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "cogdrive/core/error.h"
#include "cogdrive/map/map.h"

namespace cogdrive::viz {

namespace {

constexpr double kFitRadiusM = 60.0;  // agents this close to the view centre are fitted
constexpr double kFitMarginM = 5.0;   // room around the outermost fitted agent
constexpr double kMinHalfWidthM = 40.0;
constexpr double kMinTrailLengthM = 0.5;  // shorter histories (parked agents) get no trail

// The state of `track` at `step` when it is valid and finite, else nullptr.
const AgentState* UsableState(const Track& track, int step) {
  if (step < 0 || step >= static_cast<int>(track.states.size())) return nullptr;
  const AgentState& s = track.states[step];
  if (!s.valid || !std::isfinite(s.x) || !std::isfinite(s.y) || !std::isfinite(s.heading))
    return nullptr;
  return &s;
}

bool IsStaticLike(ObjectType type) {
  return type == ObjectType::kStatic || type == ObjectType::kBackground ||
         type == ObjectType::kUnknown || type == ObjectType::kConstruction;
}

// Which highlight an agent gets; the focal wins when the focal is also the ego.
enum class Role { kOther, kEgo, kFocal };

Role RoleOf(const Scenario& scenario, const Track& track) {
  if (!scenario.focal_track_id.empty() && track.id == scenario.focal_track_id) return Role::kFocal;
  if (!scenario.ego_track_id.empty() && track.id == scenario.ego_track_id) return Role::kEgo;
  return Role::kOther;
}

Color RoleColor(Role role, ObjectType type) {
  switch (role) {
    case Role::kFocal:
      return FocalColor();
    case Role::kEgo:
      return EgoColor();
    case Role::kOther:
      break;
  }
  return ColorForType(type);
}

// Centre of the finite points of the map (lanes and drivable areas), if any.
bool MapCenter(const Map& map, Vec2* center) {
  double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
  auto add = [&](const Polyline& line) {
    for (const Vec2& p : line) {
      if (!IsFinite(p)) continue;
      x0 = std::min(x0, p.x), x1 = std::max(x1, p.x);
      y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
    }
  };
  for (const LaneSegment& lane : map.lane_segments) add(lane.centerline);
  for (const DrivableArea& area : map.drivable_areas) add(area.boundary);
  if (!(x0 <= x1)) return false;
  *center = {0.5 * (x0 + x1), 0.5 * (y0 + y1)};
  return true;
}

// Finite valid positions of `track` over steps [first, last].
Polyline Positions(const Track& track, int first, int last) {
  Polyline out;
  for (int t = std::max(first, 0); t <= last; ++t)
    if (const AgentState* s = UsableState(track, t)) out.push_back(s->position());
  return out;
}

double PathLength(const Polyline& line) {
  double length = 0.0;
  for (size_t i = 1; i < line.size(); ++i) length += Distance(line[i - 1], line[i]);
  return length;
}

// Legend label of a type; the grey "other" types share one entry.
std::string TypeLabel(ObjectType type) {
  switch (type) {
    case ObjectType::kRiderlessBicycle:
      return "riderless bicycle";
    case ObjectType::kStatic:
    case ObjectType::kBackground:
    case ObjectType::kUnknown:
      return "static / other";
    default:
      return ToString(type);
  }
}

void CheckImageSize(const SceneRenderOptions& options) {
  if (options.width_px < 1 || options.height_px < 1)
    throw ConfigError("width_px/height_px", "must be >= 1, got " +
                                                std::to_string(options.width_px) + "x" +
                                                std::to_string(options.height_px));
}

}  // namespace


int ResolveStep(const Scenario& scenario, int step) {
  const std::string scene = "scenario '" + scenario.id + "'";
  if (scenario.num_timesteps <= 0)
    throw Error(scene + ": cannot render step " + std::to_string(step) + ": it has no time steps");
  const int resolved = step == -1 ? std::max(scenario.num_observed, 1) - 1 : step;
  if (resolved < 0 || resolved >= scenario.num_timesteps)
    throw Error(scene + ": step " + std::to_string(step) + " is out of range: valid steps are 0.." +
                std::to_string(scenario.num_timesteps - 1) + " (or -1 for the last observed)");
  return resolved;
}

SceneView ComputeSceneView(const Scenario& scenario, const SceneRenderOptions& options) {
  if (!std::isfinite(options.half_width_m) || options.half_width_m < 0)
    throw ConfigError("half_width_m", "must be >= 0 (0 = fit the agents), got " +
                                          std::to_string(options.half_width_m));
  if (options.center_m && !IsFinite(*options.center_m))
    throw ConfigError("center_m", "must be finite");
  CheckImageSize(options);
  const int step = ResolveStep(scenario, options.step);

  SceneView view;
  const AgentState* anchor = nullptr;
  if (const Track* focal = scenario.Focal()) anchor = UsableState(*focal, step);
  if (!anchor)
    if (const Track* ego = scenario.Ego()) anchor = UsableState(*ego, step);
  if (options.center_m) {
    view.center_m = *options.center_m;
  } else if (anchor) {
    view.center_m = anchor->position();
  } else if (!scenario.map || !MapCenter(*scenario.map, &view.center_m)) {
    Vec2 sum{0.0, 0.0};
    int n = 0;
    for (const Track& track : scenario.tracks) {
      if (const AgentState* s = UsableState(track, step)) {
        sum = sum + s->position();
        ++n;
      }
    }
    if (n > 0) view.center_m = (1.0 / n) * sum;
  }

  if (options.half_width_m > 0) {
    view.half_width_m = options.half_width_m;
    return view;
  }
  // The visible half-height is half_width * height / width: fit both axes.
  const double aspect = static_cast<double>(options.height_px) / options.width_px;
  double extent = 0.0;
  for (const Track& track : scenario.tracks) {
    const AgentState* s = UsableState(track, step);
    if (!s) continue;
    const Vec2 d = s->position() - view.center_m;
    if (Norm(d) > kFitRadiusM) continue;
    extent = std::max({extent, std::abs(d.x), std::abs(d.y) / aspect});
  }
  view.half_width_m = std::max(kMinHalfWidthM, extent + kFitMarginM);
  return view;
}

void DrawScene(Canvas& canvas, const Scenario& scenario, const SceneRenderOptions& options) {
  const SceneView view = ComputeSceneView(scenario, options);
  const int step = ResolveStep(scenario, options.step);
  canvas.SetView(view.center_m, view.half_width_m);
  if (scenario.map) canvas.DrawMap(*scenario.map);

  const double ppm = canvas.pixels_per_meter();
  const double ui = std::min(canvas.width_px(), canvas.height_px()) / 1200.0;
  const double trail_px = std::clamp(0.5 * ppm, 1.5, 5.0);

  // Agents drawn at this step, bottom to top: static objects, movers, the ego, the focal.
  struct Drawn {
    const Track* track;
    const AgentState* state;
    Role role;
  };
  std::vector<Drawn> drawn;
  for (const Track& track : scenario.tracks)
    if (const AgentState* s = UsableState(track, step))
      drawn.push_back({&track, s, RoleOf(scenario, track)});
  auto layer = [](const Drawn& d) {
    if (d.role == Role::kFocal) return 3;
    if (d.role == Role::kEgo) return 2;
    return IsStaticLike(d.track->type) ? 0 : 1;
  };
  std::stable_sort(drawn.begin(), drawn.end(),
                   [&](const Drawn& a, const Drawn& b) { return layer(a) < layer(b); });

  if (options.draw_future) {
    for (const Drawn& d : drawn) {
      const bool scored = d.track->category == TrackCategory::kScored ||
                          d.track->category == TrackCategory::kFocal || d.role == Role::kFocal;
      if (!scored) continue;
      const Polyline future = Positions(*d.track, step, d.track->LastValid());
      const double width = d.role == Role::kFocal ? 2.6 * std::max(ui, 0.5) : 1.8;
      canvas.DrawTrajectory(future, RoleColor(d.role, d.track->type).Darker(0.85), width,
                            /*dashed=*/true);
    }
  }

  for (const Drawn& d : drawn) {
    if (IsStaticLike(d.track->type)) continue;
    const Polyline history = Positions(*d.track, 0, step);
    if (PathLength(history) < kMinTrailLengthM) continue;
    const double width = d.track->type == ObjectType::kPedestrian ? 0.6 * trail_px : trail_px;
    canvas.DrawTrail(history, RoleColor(d.role, d.track->type).WithAlpha(0.9), width);
  }

  for (const Drawn& d : drawn) {
    const Pose2 pose{d.state->position(), d.state->heading};
    const Color fill = RoleColor(d.role, d.track->type);
    const bool highlight = d.role != Role::kOther;
    const BoxSize size = AgentBoxSize(*d.track);
    if (d.track->type == ObjectType::kPedestrian)
      canvas.DrawAgentDisc(pose, std::max(size.length_m, size.width_m), fill, highlight);
    else
      canvas.DrawAgentBox(pose, size.length_m, size.width_m, fill, highlight);
  }

  // "focal" / "AV" labels: above the agent in the image, or below / right / left when that
  // would overlap a label already placed or the other highlighted agent.
  struct Disc {
    Vec2 center_px;
    double radius_px;
  };
  struct Rect {
    double x0, y0, x1, y1;  // pixels
  };
  std::vector<Disc> discs;
  std::vector<const Drawn*> labelled;
  for (const Drawn& d : drawn) {
    if (d.role == Role::kOther) continue;
    const BoxSize size = AgentBoxSize(*d.track);
    // Half-diagonal of the box as drawn (at least the highlight minimum), plus the outline.
    const double radius_px =
        std::max(0.5 * std::hypot(size.length_m, size.width_m) * ppm, 8.0) + 3.0;
    discs.push_back({canvas.ToPixel(d.state->position()), radius_px});
    labelled.push_back(&d);
  }
  const double text_px = std::max(10.0, 17.0 * ui);
  std::vector<Rect> placed;
  auto overlaps = [&](const Rect& r, size_t self) {
    for (const Rect& p : placed)
      if (r.x0 < p.x1 && p.x0 < r.x1 && r.y0 < p.y1 && p.y0 < r.y1) return true;
    for (size_t i = 0; i < discs.size(); ++i) {
      if (i == self) continue;
      const Vec2 c = discs[i].center_px;
      const double dx = std::max({r.x0 - c.x, 0.0, c.x - r.x1});
      const double dy = std::max({r.y0 - c.y, 0.0, c.y - r.y1});
      if (std::hypot(dx, dy) < discs[i].radius_px) return true;
    }
    return false;
  };
  for (size_t i = 0; i < labelled.size(); ++i) {
    const Drawn& d = *labelled[i];
    const std::string text = d.role == Role::kFocal ? "focal" : "AV";
    const double half_w = 0.33 * text_px * text.size() + 2.0;  // estimate of the text extent
    const double half_h = 0.6 * text_px;
    const double r = discs[i].radius_px;
    const Vec2 offsets[4] = {
        {0.0, -(r + half_h)}, {0.0, r + half_h}, {r + half_w, 0.0}, {-(r + half_w), 0.0}};
    Vec2 chosen = offsets[0];
    for (const Vec2& o : offsets) {
      const Vec2 c = discs[i].center_px + o;
      if (!overlaps({c.x - half_w, c.y - half_h, c.x + half_w, c.y + half_h}, i)) {
        chosen = o;
        break;
      }
    }
    const Vec2 c = discs[i].center_px + chosen;
    placed.push_back({c.x - half_w, c.y - half_h, c.x + half_w, c.y + half_h});
    canvas.DrawText(d.state->position(), text, RoleColor(d.role, d.track->type).Darker(0.7),
                    text_px, chosen);
  }
}

void DrawSceneAnnotations(Canvas& canvas, const Scenario& scenario,
                          const SceneRenderOptions& options,
                          const std::vector<LegendEntry>& extra) {
  const int step = ResolveStep(scenario, options.step);
  std::string title = options.title;
  if (title.empty()) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "  t=%d (%.1f s)", step, step * scenario.dt_s);
    title = scenario.id + buf;
  }
  canvas.DrawTitle(title);
  canvas.DrawScaleBar();

  bool type_present[kNumObjectTypes] = {};
  bool focal_present = false, ego_present = false, any_trail = false;
  for (const Track& track : scenario.tracks) {
    if (!UsableState(track, step)) continue;
    const Role role = RoleOf(scenario, track);
    focal_present |= role == Role::kFocal;
    ego_present |= role == Role::kEgo;
    if (role == Role::kOther) type_present[static_cast<int>(track.type)] = true;
    any_trail |=
        !IsStaticLike(track.type) && PathLength(Positions(track, 0, step)) >= kMinTrailLengthM;
  }
  std::vector<LegendEntry> entries;
  if (focal_present) entries.push_back({"focal", FocalColor(), false});
  if (ego_present) entries.push_back({"AV", EgoColor(), false});
  std::vector<std::string> labels;
  for (int i = 0; i < kNumObjectTypes; ++i) {
    if (!type_present[i]) continue;
    const auto type = static_cast<ObjectType>(i);
    const std::string label = TypeLabel(type);
    if (std::find(labels.begin(), labels.end(), label) != labels.end()) continue;
    labels.push_back(label);
    entries.push_back({label, ColorForType(type), false});
  }
  if (any_trail) entries.push_back({"history", {0.35, 0.35, 0.35, 0.8}, true});
  if (options.draw_future)
    entries.push_back({"future (ground truth)", {0.2, 0.2, 0.2, 1.0}, true, true});
  entries.insert(entries.end(), extra.begin(), extra.end());
  canvas.DrawLegend(entries);
}

void DrawJointForecast(Canvas& canvas, const Scenario& scene, int step, const JointForecast& forecast) {
  for (const auto& agent : forecast.agents) {
    const Track* track = scene.FindTrack(agent.id);
    if (!track) continue;
    std::vector<Polyline> modes;
    for (const auto& mode : agent.modes) {
      Polyline line;
      if (track->ValidAt(step)) line.push_back(track->states[step].position());
      for (const auto& st : mode) line.push_back({st.x, st.y});
      modes.push_back(std::move(line));
    }
    const Color color = agent.id == scene.focal_track_id ? FocalColor()
                        : agent.id == scene.ego_track_id ? EgoColor()
                                                         : ColorForType(track->type);
    canvas.DrawForecast(modes, forecast.mode_probabilities, color.Darker(0.8));
  }
}

void RenderScenePng(const Scenario& scenario, const SceneRenderOptions& options,
                    const std::string& png_path) {
  CheckImageSize(options);
  CanvasOptions canvas_options;
  canvas_options.width_px = options.width_px;
  canvas_options.height_px = options.height_px;
  Canvas canvas(canvas_options);
  DrawScene(canvas, scenario, options);
  DrawSceneAnnotations(canvas, scenario, options);
  canvas.WritePng(png_path);
}

}  // namespace cogdrive::viz
