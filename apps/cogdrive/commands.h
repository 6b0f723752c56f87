// apps/cogdrive/commands.h — the subcommands of `cogdrive`, callable as functions.
// Each returns the process exit status: 0 success, 1 error (message on stderr),
// 3 finished but some input was skipped (named on stderr).
#pragma once

#include <iosfwd>
#include <string>

#include "cogdrive/io/dataset.h"

namespace cogdrive::app {

constexpr int kExitOk = 0;
constexpr int kExitError = 1;
constexpr int kExitSkipped = 3;

struct InspectOptions {
  std::string path;
  bool json = false;
  io::LoadOptions load;
};
int Inspect(const InspectOptions& options, std::ostream& out, std::ostream& err);

struct RenderOptions {
  std::string path;
  std::string out_png;
  int step = -1;             // -1 = last observed
  int scene_index = 0;       // which scene of a multi-scene source (INTERACTION cases)
  std::string scenario_id;   // alternatively, pick the scene by id
  bool future = false;
  double half_width_m = 0.0;
  io::LoadOptions load;
};
int Render(const RenderOptions& options, std::ostream& out, std::ostream& err);

}  // namespace cogdrive::app
