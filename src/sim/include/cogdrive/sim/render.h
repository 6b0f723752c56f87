// cogdrive/sim/render.h — pictures of planning and closed-loop runs: the plan overlay (route
// corridor, every agent's K forecast modes with darker = more probable, the planned tree),
// time-sequenced snapshot figures like the paper's closed-loop figure, and GIF animations.
//
// Frames and units: map frame, metres; image sizes in pixels.
//
// Example:
//   sim::SimRun run = sim::RunClosedLoop(scene, *predictor, {});
//   sim::WriteSnapshotFigure(run, {}, "out/run/snapshots.png");   // 4 panels
//   sim::WriteAnimation(run, {}, "out/run/run.gif");               // one frame per cycle
#pragma once

#include <string>

#include "cogdrive/core/forecast.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/planner/planner.h"
#include "cogdrive/sim/closed_loop.h"
#include "cogdrive/viz/canvas.h"

namespace cogdrive::sim {

// Over a canvas that already shows the scene at `step` (viz::DrawScene): the corridor's
// boundaries and reference path, the forecast of every agent (each agent's modes drawn with
// DrawForecast: opacity and width by probability), then the tree: the root and one branch
// per kept mode, width and opacity by branch probability.
void DrawPlanOverlay(viz::Canvas& canvas, const Scenario& scene, int step,
                     const planner::Corridor& corridor, const JointForecast& forecast,
                     const planner::TrajectoryTree& tree);
// The legend entries DrawPlanOverlay's layers use.
std::vector<viz::LegendEntry> PlanLegend();

struct RunPictureOptions {
  int panels = 4;          // snapshots in the figure, evenly spaced from the start to the end
  int panel_px = 700;      // each panel is square
  int frame_px = 640;      // animation frames are square
  double half_width_m = 0; // view half-width; 0 = fit the ego's whole path (+ 20 m)
  int frame_delay_cs = 10; // 10 cs = real time at 10 Hz
  int frame_every = 1;     // animate every n-th cycle
};

// Needs a run made with keep_cycle_details. Throws cogdrive::Error naming the path when it
// cannot be written, ConfigError on bad options or a run without cycle details.
void WriteSnapshotFigure(const SimRun& run, const RunPictureOptions& options, const std::string& png_path);
void WriteAnimation(const SimRun& run, const RunPictureOptions& options, const std::string& gif_path);

}  // namespace cogdrive::sim
