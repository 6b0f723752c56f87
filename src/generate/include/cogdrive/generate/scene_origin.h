// cogdrive/generate/scene_origin.h — where a generated scene came from: the options of the
// run that made it, its task and its window, so that its SUMO simulation can be rebuilt
// (PrepareTask) and replayed, e.g. by `cogdrive sim --agents sumo` (cogdrive/sim/agents.h).
//
// A generated scene carries the tags seed, task, layout and timing (generator.h) and lies in
// a shard beside its run's generate_config.json (the scene's source_path is "<shard>#<n>").
// Fields that config files of older runs lack (e.g. population) take today's defaults; the
// co-simulation checks that the rebuilt simulation reproduces the scene's log at the start.
#pragma once

#include <string>

#include "cogdrive/core/scenario.h"
#include "cogdrive/generate/generator.h"

namespace cogdrive::generate {

struct SceneOrigin {
  GenerateOptions options;  // the generating run's options (those in generate_config.json)
  int task_index = 0;
  int first_step = 0;       // the SUMO step (0.1 s, from time 0) of the scene's step 0
  std::string config_path;  // the generate_config.json read
};

// The origin of `scene`. config_path: the run's generate_config.json ("" = beside the scene's
// shard). Throws InputError naming the scene and what is missing or inconsistent: not a
// generated scene (no seed/task/layout tags: e.g. real data), no generate_config.json, a bad
// field of it, a seed or layout tag that disagrees with it, timestamps off the 0.1 s grid.
SceneOrigin GeneratedSceneOrigin(const Scenario& scene, const std::string& config_path = "");

}  // namespace cogdrive::generate
