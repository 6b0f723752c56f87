#include "cogdrive/sim/render.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "cogdrive/core/error.h"
#include "cogdrive/sim/metrics.h"
#include "cogdrive/viz/gif.h"
#include "cogdrive/viz/scene_render.h"

namespace cogdrive::sim {

namespace {

const viz::Color kCorridor{0.35, 0.45, 0.75, 0.55};
const viz::Color kForecastLegend{0.3, 0.3, 0.3, 0.8};
viz::Color TreeColor() { return viz::EgoColor().Darker(0.6); }

struct View {
  Vec2 center;
  double half_width_m;
};

View RunView(const SimRun& run, const RunPictureOptions& o) {
  Vec2 lo{run.ego.front().x, run.ego.front().y}, hi = lo;
  for (const EgoSample& e : run.ego) {
    lo = {std::min(lo.x, e.x), std::min(lo.y, e.y)};
    hi = {std::max(hi.x, e.x), std::max(hi.y, e.y)};
  }
  const double half = o.half_width_m > 0 ? o.half_width_m : std::max(30.0, 0.5 * std::max(hi.x - lo.x, hi.y - lo.y) + 20.0);
  return {0.5 * (lo + hi), half};
}

// Ids of the agents whose boxes overlap the ego's at sample `index` of the run.
std::vector<std::string> Contacts(const SimRun& run, size_t index) {
  std::vector<std::string> ids;
  const EgoSample& e = run.ego[index];
  const OrientedBox ego = EgoBox(e, run.geometry);
  for (const Track& t : run.scene.tracks) {
    if (t.id == run.ego_id || e.step >= static_cast<int>(t.states.size()) || !t.states[e.step].valid) continue;
    if (BoxesOverlap(ego, AgentBox(t, t.states[e.step]))) ids.push_back(t.id);
  }
  return ids;
}

void CheckDetails(const SimRun& run, const RunPictureOptions& o) {
  if (run.cycles.empty() || run.ego.empty()) throw ConfigError("run pictures", "the run of " + run.scenario_id + " has no cycles");
  if (run.cycles.front().execute.empty())
    throw ConfigError("run pictures", "the run of " + run.scenario_id + " was made without keep_cycle_details");
  if (o.panels < 1 || o.panels > 12) throw ConfigError("panels", "expected 1..12");
  if (o.panel_px < 100 || o.frame_px < 100) throw ConfigError("panel_px/frame_px", "expected >= 100 px");
  if (o.frame_every < 1) throw ConfigError("frame_every", "expected >= 1");
}

// One cycle of the run drawn on a canvas of side px.
void DrawCycle(viz::Canvas& canvas, const SimRun& run, size_t cycle_index, const View& view, bool legend) {
  const CycleRecord& c = run.cycles[cycle_index];
  viz::SceneRenderOptions render;
  render.step = c.step;
  render.center_m = view.center;
  render.half_width_m = view.half_width_m;
  render.width_px = canvas.width_px();
  render.height_px = canvas.height_px();
  char title[200];
  std::snprintf(title, sizeof(title), "t = %.1f s   %s + %s, %d branch%s%s", c.step * run.dt_s, run.predictor.c_str(),
                run.variant.c_str(), c.branches, c.branches == 1 ? "" : "es",
                c.fallback != planner::FallbackKind::kNone ? " (fallback)" : "");
  render.title = title;
  viz::DrawScene(canvas, run.scene, render);
  DrawPlanOverlay(canvas, run.scene, c.step, run.corridor, c.forecast, c.tree);
  if (c.tree.root.empty()) {  // a fallback: the braking trajectory actually executed
    Polyline line;
    for (const planner::TrajectoryPoint& p : c.execute) line.push_back({p.x, p.y});
    canvas.DrawTrajectory(line, {0.85, 0.4, 0.0, 0.9}, 3.0);
  }
  // The ego's path so far, and a collision marker at the step of a contact.
  Polyline driven;
  for (const EgoSample& e : run.ego)
    if (e.step <= c.step) driven.push_back({e.x, e.y});
  canvas.DrawPolyline(driven, viz::EgoColor().Darker(0.45).WithAlpha(0.7), 2.0, /*dashed=*/true);
  const EgoSample& now = run.ego[std::min(cycle_index, run.ego.size() - 1)];
  if (c.fallback != planner::FallbackKind::kNone)
    canvas.DrawText({now.x, now.y}, std::string("fallback: ") + planner::ToString(c.fallback),
                    {0.8, 0.35, 0.0, 1.0}, 15, {0, 28});
  const std::vector<std::string> contacts = Contacts(run, std::min(cycle_index, run.ego.size() - 1));
  if (!contacts.empty()) {
    const auto corners = EgoBox(now, run.geometry).Corners();
    canvas.DrawPolygon(Polyline(corners.begin(), corners.end()), {0.9, 0.1, 0.1, 0.35}, {0.8, 0.0, 0.0, 1.0}, 3.0);
    canvas.DrawText({now.x, now.y}, "COLLISION with " + contacts.front(), {0.8, 0.0, 0.0, 1.0}, 17, {0, -30});
  }
  if (legend) {
    auto entries = PlanLegend();
    entries.push_back({"ego path driven", viz::EgoColor().Darker(0.45), true, true});
    viz::DrawSceneAnnotations(canvas, run.scene, render, entries);
  } else {
    canvas.DrawTitle(render.title);
    canvas.DrawScaleBar();
  }
}

}  // namespace

std::vector<viz::LegendEntry> PlanLegend() {
  return {{"forecast (darker = more probable)", kForecastLegend, true},
          {"planned tree", TreeColor(), true},
          {"lane route", kCorridor, true, true}};
}

void DrawPlanOverlay(viz::Canvas& canvas, const Scenario& scene, int step, const planner::Corridor& corridor,
                     const JointForecast& forecast, const planner::TrajectoryTree& tree) {
  canvas.DrawPolyline(corridor.left_boundary, kCorridor, 1.5);
  canvas.DrawPolyline(corridor.right_boundary, kCorridor, 1.5);
  canvas.DrawPolyline(corridor.centerline, kCorridor, 1.5, /*dashed=*/true);
  for (const AgentForecastTrack& a : forecast.agents) {
    const Track* track = scene.FindTrack(a.id);
    const viz::Color color =
        (track ? viz::ColorForType(track->type) : viz::Color{0.5, 0.5, 0.5, 1.0}).Darker(0.75);
    std::vector<Polyline> modes;
    for (const auto& states : a.modes) {
      Polyline line;
      if (track && step < static_cast<int>(track->states.size()) && track->states[step].valid)
        line.push_back(track->states[step].position());
      for (const ForecastState& st : states) line.push_back({st.x, st.y});
      modes.push_back(line);
    }
    canvas.DrawForecast(modes, forecast.mode_probabilities, color.WithAlpha(0.8));
  }
  std::vector<Polyline> edges;
  std::vector<double> weights;
  Polyline root;
  for (const planner::TrajectoryPoint& p : tree.root) root.push_back({p.x, p.y});
  edges.push_back(root);
  weights.push_back(1.0);
  for (const auto& b : tree.branches) {
    Polyline line;
    if (!root.empty()) line.push_back(root.back());
    for (const planner::TrajectoryPoint& p : b.states) line.push_back({p.x, p.y});
    edges.push_back(line);
    weights.push_back(std::clamp(b.probability, 0.0, 1.0));
  }
  canvas.DrawTrajectoryTree(edges, weights, TreeColor());
}

void WriteSnapshotFigure(const SimRun& run, const RunPictureOptions& o, const std::string& png_path) {
  CheckDetails(run, o);
  const View view = RunView(run, o);
  const int n = std::min<int>(o.panels, run.cycles.size());
  const int cols = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
  const int rows = (n + cols - 1) / cols;
  viz::CanvasOptions figure_options;
  figure_options.width_px = cols * o.panel_px;
  figure_options.height_px = rows * o.panel_px;
  viz::Canvas figure(figure_options);
  // Evenly spaced snapshots; the first new contact (if any) replaces the nearest of them.
  std::vector<size_t> indices;
  for (int p = 0; p < n; ++p)
    indices.push_back(n == 1 ? 0 : static_cast<size_t>(std::lround(p * (run.cycles.size() - 1.0) / (n - 1))));
  const std::vector<std::string> initial = Contacts(run, 0);
  for (size_t i = 1; i < run.cycles.size(); ++i) {
    bool fresh = false;
    for (const auto& id : Contacts(run, i)) fresh = fresh || std::find(initial.begin(), initial.end(), id) == initial.end();
    if (!fresh) continue;
    size_t nearest = 0;
    for (size_t p = 1; p < indices.size(); ++p)
      if (std::abs(static_cast<double>(indices[p]) - i) < std::abs(static_cast<double>(indices[nearest]) - i)) nearest = p;
    indices[nearest] = i;
    break;
  }
  for (int p = 0; p < n; ++p) {
    const size_t index = indices[p];
    viz::CanvasOptions panel_options;
    panel_options.width_px = panel_options.height_px = o.panel_px;
    viz::Canvas panel(panel_options);
    DrawCycle(panel, run, index, view, /*legend=*/p == 0);
    figure.Blit(panel, (p % cols) * o.panel_px, (p / cols) * o.panel_px);
  }
  figure.WritePng(png_path);
}

void WriteAnimation(const SimRun& run, const RunPictureOptions& o, const std::string& gif_path) {
  CheckDetails(run, o);
  const View view = RunView(run, o);
  viz::GifAnimation gif(o.frame_px, o.frame_px);
  for (size_t i = 0; i < run.cycles.size(); i += o.frame_every) {
    viz::CanvasOptions frame_options;
    frame_options.width_px = frame_options.height_px = o.frame_px;
    viz::Canvas frame(frame_options);
    DrawCycle(frame, run, i, view, /*legend=*/true);
    gif.AddFrame(frame.Rgb(), o.frame_delay_cs * o.frame_every);
  }
  gif.Write(gif_path);
}

}  // namespace cogdrive::sim
