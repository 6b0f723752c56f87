#include "cogdrive/viz/scene_render.h"

namespace cogdrive::viz {

void RenderForecastPng(const Scenario& scene, const JointForecast& forecast,
                       const std::vector<InteractionLabel>& predicted,
                       const std::vector<InteractionLabel>& truth, const SceneRenderOptions& options,
                       const std::string& png_path) {
  const int step = ResolveStep(scene, options.step);
  CanvasOptions canvas_options;
  canvas_options.width_px = options.width_px;
  canvas_options.height_px = options.height_px;
  Canvas canvas(canvas_options);
  DrawScene(canvas, scene, options);
  DrawJointForecast(canvas, scene, step, forecast);
  for (const auto& label : predicted) {
    const Track* track = scene.FindTrack(label.neighbor_id);
    if (!track || !track->states[step].valid) continue;
    std::string text = InteractionModeName(label.mode);
    for (const auto& t : truth)
      if (t.neighbor_id == label.neighbor_id) text += std::string(" (gt ") + InteractionModeName(t.mode) + ")";
    const Color c = label.mode > 0 ? Color{0.75, 0.1, 0.1, 1} : label.mode < 0 ? Color{0.1, 0.3, 0.8, 1}
                                                                                : Color{0.3, 0.3, 0.3, 1};
    canvas.DrawText(track->states[step].position(), text, c, 15, {0, -22});
  }
  DrawSceneAnnotations(canvas, scene, options, {{"forecast (darker = more probable)", {0.3, 0.3, 0.3, 1}, true, false}});
  canvas.WritePng(png_path);
}

}  // namespace cogdrive::viz
