// The learned model's part of the command line (builds with LibTorch only): train and
// predict (the model itself is made through predict::MakePredictor: main registers it).
#include <iostream>

#include "cli.h"
#include "cogdrive/core/error.h"

namespace cogdrive::app {

CLI::App* AddTrainCommand(CLI::App& app, TrainFlags& flags) {
  train::TrainCommandOptions& train = flags.command;
  auto* train_cmd = app.add_subcommand("train", "train the CogDrive model from a JSON config");
  train_cmd->add_option("config", train.config_path, "training config (configs/*.json)")->required();
  train_cmd->add_flag("--resume", train.resume, "continue from the run folder's checkpoint.pt");
  train_cmd->add_option("--device", train.device, "cpu | cuda (overrides train.device)");
  train_cmd->add_option("--threads", train.threads, "CPU threads (overrides train.threads; 0 = all)")
      ->check(CLI::NonNegativeNumber);
  train_cmd->add_flag("!--no-progress", train.progress, "no progress lines on stderr");
  train_cmd->add_option("--until-step", train.until_step,
                        "stop after this step (checkpoint written; the schedule still spans train.steps)")
      ->check(CLI::NonNegativeNumber);
  train_cmd->add_option("--nproc", flags.nproc, "data-parallel: start N local worker processes (c10d / Gloo over 127.0.0.1)")
      ->check(CLI::PositiveNumber);
  train_cmd->add_option("--rank", flags.rank, "data-parallel across machines: this process's rank (with --world-size, --master; "
                                              "else RANK, WORLD_SIZE, MASTER_ADDR, MASTER_PORT from the environment)")
      ->check(CLI::NonNegativeNumber);
  train_cmd->add_option("--world-size", flags.world_size, "number of ranks")->check(CLI::PositiveNumber);
  train_cmd->add_option("--master", flags.master, "rank 0's HOST:PORT (TCPStore rendezvous)");
  train_cmd->add_option("--dist-timeout", flags.timeout_s, "seconds a rank waits for the others (join, every collective) before it stops with an error (default 60)")
      ->check(CLI::PositiveNumber);
  return train_cmd;
}

int RunTrain(TrainFlags& flags, int argc, char** argv) {
  if (flags.nproc > 1) {
    if (flags.rank >= 0 || flags.world_size > 0 || !flags.master.empty())
      throw ConfigError("--nproc", "starts its own ranks: not with --rank/--world-size/--master");
    return train::LaunchLocalWorkers(train::WorkerCommand(argc, argv), flags.nproc, std::cerr);
  }
  flags.command.distributed = train::ResolveDistributed(flags.rank, flags.world_size, flags.master, flags.timeout_s);
  const train::TrainSummary summary = train::RunTraining(flags.command, std::cerr);
  if (flags.command.distributed.rank == 0) std::cout << summary.BriefReport() << "\n";
  return summary.num_skipped > 0 ? kExitSkipped : kExitOk;
}

CLI::App* AddPredictCommand(CLI::App& app, PredictFlags& flags) {
  PredictCommandOptions& predict = flags.command;
  auto* predict_cmd = app.add_subcommand("predict", "draw the learned model's joint futures for one scene");
  predict_cmd->add_option("scene", predict.path, "scenario file or folder")->required();
  predict_cmd->add_option("--model", predict.model, "checkpoint written by `cogdrive train` (default: the shipped model whose timing fits the scene: models/cogdrive.pt for AV2's 5 s + 6 s, models/cogdrive_interaction.pt for INTERACTION's 1 s + 3 s)");
  predict_cmd->add_option("--out", predict.out_png, "output PNG")->required();
  predict_cmd->add_option("--index", predict.scene_index, "scene number within the source")->check(CLI::NonNegativeNumber);
  predict_cmd->add_option("--scenario", predict.scenario_id, "scene id to draw");
  predict_cmd->add_option("--half-width", predict.half_width_m, "view half-width in metres")->check(CLI::NonNegativeNumber);
  predict_cmd->add_option("--ego", predict.ego_id, "track the forecast is conditioned on (default: the scene's ego, AV2 AV; else the focal)");
  predict_cmd->add_option("--device", predict.device, "cpu | cuda");
  predict_cmd->add_option("--threads", predict.threads, "CPU threads of a forward pass (default 2; 0 = leave)")->check(CLI::NonNegativeNumber);
  AddLoadOptions(predict_cmd, &predict.load);
  return predict_cmd;
}

}  // namespace cogdrive::app
