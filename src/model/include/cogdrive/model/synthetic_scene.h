// cogdrive/model/synthetic_scene.h — a synthetic scene of a given size, for the model's
// warm-up at load (ModelPredictorOptions::warm_up) and the model benchmarks (no LibTorch in
// this header).
#pragma once

#include <cstdint>

#include "cogdrive/core/scenario.h"

namespace cogdrive::model {

// `agents` vehicles, the first ("a0", the focal) at the origin, the others within 50 m,
// each at 5-15 m/s along its own random heading; `lanes` straight 15 m lanes within 75 m of the
// origin (one segment each). Observed for history_steps steps at 0.1 s, then future_steps more.
// The same seed gives the same scene.
Scenario SyntheticScene(int agents, int lanes, uint32_t seed, int history_steps = 50, int future_steps = 60);

}  // namespace cogdrive::model
