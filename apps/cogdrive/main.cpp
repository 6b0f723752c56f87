// cogdrive — command-line front end. A thin layer over the libraries: every subcommand is a
// function in commands.h.
#include <iostream>

#include <CLI/CLI.hpp>

#include "commands.h"
#include "cogdrive/core/error.h"

namespace {

void AddLoadOptions(CLI::App* cmd, cogdrive::io::LoadOptions* load) {
  cmd->add_flag("--strict", load->strict, "stop at the first bad scenario instead of skipping it");
  cmd->add_option("--map", load->interaction.map_path,
                  "INTERACTION: explicit Lanelet2 map (default: found from the dataset layout)");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"CogDrive: cognition-driven multimodal prediction-planning fusion"};
  app.require_subcommand(1);

  cogdrive::app::InspectOptions inspect;
  auto* inspect_cmd = app.add_subcommand("inspect", "summarise scenario files or folders");
  inspect_cmd->add_option("path", inspect.path, "scenario file or folder")->required();
  inspect_cmd->add_flag("--json", inspect.json, "one JSON object per scene, one per line");
  AddLoadOptions(inspect_cmd, &inspect.load);

  cogdrive::app::RenderOptions render;
  auto* render_cmd = app.add_subcommand("render", "draw a scene to PNG");
  render_cmd->add_option("path", render.path, "scenario file or folder")->required();
  render_cmd->add_option("--out", render.out_png, "output PNG")->required();
  render_cmd->add_option("--t", render.step, "time step to draw (default: last observed)");
  render_cmd->add_option("--index", render.scene_index, "scene number within the source")
      ->check(CLI::NonNegativeNumber);
  render_cmd->add_option("--scenario", render.scenario_id, "scene id to draw");
  render_cmd->add_flag("--future", render.future, "draw the ground-truth future dashed");
  render_cmd->add_option("--half-width", render.half_width_m, "view half-width in metres")
      ->check(CLI::NonNegativeNumber);
  AddLoadOptions(render_cmd, &render.load);

  CLI11_PARSE(app, argc, argv);
  try {
    if (*inspect_cmd) return cogdrive::app::Inspect(inspect, std::cout, std::cerr);
    if (*render_cmd) return cogdrive::app::Render(render, std::cout, std::cerr);
  } catch (const cogdrive::Error& e) {
    std::cerr << "error: " << e.what() << "\n";
    return cogdrive::app::kExitError;
  } catch (const std::exception& e) {
    std::cerr << "error: unexpected: " << e.what() << "\n";
    return cogdrive::app::kExitError;
  }
  return cogdrive::app::kExitError;
}
