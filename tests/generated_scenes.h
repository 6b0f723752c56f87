// tests/generated_scenes.h — two small generated multi_lane scenes (seed 11, 40 s of SUMO,
// no rare behaviour), written into `dir` and read back: the SUMO co-simulation tests' and
// the reactive-agents benchmark's scenes (one definition, so both measure the same ones).
#pragma once

#include <string>
#include <vector>

#include "cogdrive/core/scenario.h"
#include "cogdrive/generate/generator.h"
#include "cogdrive/io/dataset.h"

namespace cogdrive::testing {

inline std::vector<Scenario> GenerateSmallMultiLane(const std::string& dir) {
  generate::GenerateOptions o;
  o.out_dir = dir;
  o.num_scenes = 2;
  o.seed = 11;
  o.layouts = {generate::LayoutKind::kMultiLane};
  o.sim_duration_s = 40.0;
  o.warmup_s = 12.0;
  o.window_stride_s = 4.0;
  o.rare_share = 0.0;
  o.num_threads = 1;
  o.progress = false;
  generate::Generate(o);
  std::vector<Scenario> out;
  io::ForEachScene(o.out_dir, {}, [&](const Scenario& s) {
    out.push_back(s);
    return true;
  });
  return out;
}

}  // namespace cogdrive::testing
