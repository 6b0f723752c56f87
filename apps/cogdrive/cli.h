// apps/cogdrive/cli.h — the command line of `cogdrive` (cli.cpp; the model's commands in
// cli_model.cpp): one function per subcommand that adds it to the app and binds its flags to
// that command's options (commands.h). The options must outlive parsing and the run. Flags
// that need converting after parsing (names to enums, combinations to check) live in a
// *Flags struct with a Resolve* step that throws ConfigError naming the flag.
#pragma once

#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "commands.h"
#ifdef COGDRIVE_HAVE_TORCH
#include "cogdrive/model/model_predictor.h"
#include "cogdrive/train/train.h"
#endif

namespace cogdrive::app {

// --strict and --map: how scenes are loaded (io::LoadOptions).
void AddLoadOptions(CLI::App* cmd, io::LoadOptions* load);

CLI::App* AddInspectCommand(CLI::App& app, InspectOptions& options);
CLI::App* AddRenderCommand(CLI::App& app, RenderOptions& options);
CLI::App* AddDemoCommand(CLI::App& app, DemoOptions& options);

struct GenerateFlags {
  GenerateCommandOptions command;
  std::vector<std::string> layouts;  // --layouts names (generate::ParseLayoutKind)
  std::string timing = "av2";        // av2 | interaction
  std::string export_format;         // "" | interaction
  std::string realism = "none";      // none | av2 (generate::RealismOptions::Av2)
  double lateral_offset_m = 0.0;     // --lateral-offset (RealismOptions::lateral_offset_m)
  CLI::App* cmd = nullptr;           // set by AddGenerateCommand (which flags were given)
};
CLI::App* AddGenerateCommand(CLI::App& app, GenerateFlags& flags);
// Applies the layouts, timing and export and checks that --merge comes without the run's
// options and a split run has --parts >= 2. Returns flags.command.
const GenerateCommandOptions& ResolveGenerateFlags(GenerateFlags& flags);

struct EvalFlags {
  EvalCommandOptions command;
  std::string targets = "focal";  // focal | scored | all (eval::ParseEvalTargets)
};
CLI::App* AddEvalCommand(CLI::App& app, EvalFlags& flags);
const EvalCommandOptions& ResolveEvalFlags(EvalFlags& flags);

CLI::App* AddPlanCommand(CLI::App& app, PlanCommandOptions& options);
CLI::App* AddSimCommand(CLI::App& app, SimCommandOptions& options);

#ifdef COGDRIVE_HAVE_TORCH
struct TrainFlags {
  train::TrainCommandOptions command;
  int nproc = 1, rank = -1, world_size = 0;  // data-parallel: local workers, or this rank of world_size
  std::string master;                        // rank 0's HOST:PORT
  double timeout_s = 60.0;                   // a rank's wait for the others
};
CLI::App* AddTrainCommand(CLI::App& app, TrainFlags& flags);
// Trains (or, with --nproc > 1, starts the local workers, each running this command line);
// returns the exit status.
int RunTrain(TrainFlags& flags, int argc, char** argv);

struct PredictFlags {
  PredictCommandOptions command;
};
CLI::App* AddPredictCommand(CLI::App& app, PredictFlags& flags);

#endif

}  // namespace cogdrive::app
