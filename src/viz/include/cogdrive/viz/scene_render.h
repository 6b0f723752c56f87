// cogdrive/viz/scene_render.h — a scenario as a figure: map, agents at one step coloured by
// type, history trails, focal and ego highlighted, legend and scale bar.
//
// Example (a scene with a forecast overlay):
//   cogdrive::viz::SceneRenderOptions opt;              // last observed step, auto view
//   cogdrive::viz::Canvas canvas({opt.width_px, opt.height_px});
//   cogdrive::viz::DrawScene(canvas, scenario, opt);
//   canvas.DrawForecast(modes, probabilities, cogdrive::viz::FocalColor());
//   cogdrive::viz::DrawSceneAnnotations(canvas, scenario, opt, {{"forecast", focal, true}});
//   canvas.WritePng("scene.png");
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "cogdrive/core/forecast.h"
#include "cogdrive/core/interaction_mode.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/viz/canvas.h"

namespace cogdrive::viz {

struct SceneRenderOptions {
  int step = -1;              // time step drawn; -1 = last observed step
  double half_width_m = 0.0;  // view half-width; 0 = fit agents near the focal (min 40 m)
  // View centre (map frame, m); empty = the focal agent at `step` (fallback: ego, then the
  // map's centre, then the agents' centroid). Fix it to keep one view across snapshots.
  std::optional<Vec2> center_m;
  bool draw_future = false;  // dashed ground-truth future of the focal / scored tracks
  int width_px = 1200, height_px = 1200;
  std::string title;  // empty = "<scenario id>  t=<step> (<seconds> s)"
};

// Box sizes of agents: cogdrive::AgentBoxSize (core/scenario.h), the one table every
// picture, metric and check uses.
using cogdrive::AgentBoxSize;
using cogdrive::BoxSize;

// The step actually drawn (options.step, or the last observed step for -1). Throws
// cogdrive::Error naming the step, the valid range and the scenario when out of range.
int ResolveStep(const Scenario& scenario, int step);

// The view DrawScene uses: centre (see SceneRenderOptions::center_m) and half-width in m,
// fitting the agents valid at `step` within 60 m of the centre plus a 5 m margin, at least
// 40 m; options.half_width_m > 0 overrides the fit.
struct SceneView {
  Vec2 center_m;
  double half_width_m = 40.0;
};
SceneView ComputeSceneView(const Scenario& scenario, const SceneRenderOptions& options);

// World layers: sets the view, then draws the map (when the scene has one), ground-truth
// futures (draw_future), history trails fading with age, the agents valid at the step
// and "focal" / "AV" labels. Agents with invalid or non-finite states are skipped. The caller
// may add overlays, then DrawSceneAnnotations and WritePng. Throws as ResolveStep, and
// cogdrive::ConfigError for a negative or non-finite half_width_m.
void DrawScene(Canvas& canvas, const Scenario& scenario, const SceneRenderOptions& options);

// Every agent's forecast modes from its position at `step` (when valid there), opacity and
// width by probability (Canvas::DrawForecast); focal orange, ego green, others by type.
// Agents absent from the scene are skipped.
void DrawJointForecast(Canvas& canvas, const Scenario& scenario, int step, const JointForecast& forecast);

// Screen layers: title, scale bar, and a legend of the types present at the step, focal,
// AV, history (and ground-truth future), followed by `extra` entries.
void DrawSceneAnnotations(Canvas& canvas, const Scenario& scenario,
                          const SceneRenderOptions& options,
                          const std::vector<LegendEntry>& extra = {});

// DrawScene + DrawSceneAnnotations + WritePng. Throws cogdrive::Error on a bad step or
// write failure.
void RenderScenePng(const Scenario& scenario, const SceneRenderOptions& options,
                    const std::string& png_path);

// A forecast picture (what `cogdrive predict` writes): the scene at options.step with every
// agent's joint forecast modes (DrawJointForecast; darker = more probable) and, next to each
// neighbour of `predicted` valid at the step, its predicted interaction mode's name (red for
// a positive mode, blue a negative, grey none) followed by " (gt MODE)" when `truth` labels
// it too. Throws as RenderScenePng.
void RenderForecastPng(const Scenario& scenario, const JointForecast& forecast,
                       const std::vector<InteractionLabel>& predicted,
                       const std::vector<InteractionLabel>& truth, const SceneRenderOptions& options,
                       const std::string& png_path);

}  // namespace cogdrive::viz
