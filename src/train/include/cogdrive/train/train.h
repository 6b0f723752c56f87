// cogdrive/train/train.h — `cogdrive train CONFIG`: the training loop of the CogDrive model
// as a function (this header includes no LibTorch).
//
// The config (JSON, see configs/*.json) holds every hyper-parameter:
//   features / model / loss   cogdrive/model/config.h
//   data   train: a path or a list of paths (generated shard folders, AV2 folders,
//                 INTERACTION files; anything io::ForEachScene reads), relative to the
//                 working directory; max_scenes (0 = all); strict (stop at a bad source)
//   optim  AdamW: lr, weight_decay, beta1, beta2; schedule: linear warm-up over
//          warmup_steps then cosine decay to lr * min_lr_ratio at the last step;
//          grad_clip_norm (global L2 norm; 0 = off)
//   train  out_dir (the run folder), steps, batch_size (scenes per step), checkpoint_every,
//          log_every, seed, threads (0 = all cores), device ("cpu" | "cuda"),
//          init_checkpoint (fine-tuning: start from a checkpoint's weights, e.g. the shipped
//          models/cogdrive.pt; same model section required; "" = random initialisation)
// Unknown keys, wrong types and out-of-range values throw ConfigError naming the dotted key.
//
// The run folder receives: config.resolved.json (every key, resolved), checkpoint.pt
// (model + optimizer + step + RNG states + resolved config; written atomically every
// checkpoint_every steps and at the end), log.jsonl (one line per log_every steps: losses,
// minADE/minFDE of the winner, lr, scenes/s) and loss_curves.png.
// Seeds: torch's generator and the shuffling engine are seeded from train.seed; with
// --resume both continue from the checkpoint's saved states.
#pragma once

#include <iosfwd>
#include <string>

namespace cogdrive::train {

struct TrainCommandOptions {
  std::string config_path;
  bool resume = false;   // continue from OUT_DIR/checkpoint.pt (error when there is none)
  std::string device;    // overrides train.device when not empty
  int threads = -1;      // overrides train.threads when >= 0
  bool progress = true;  // progress lines on the log stream
  // Stop once this step is done (0 = run to train.steps): the checkpoint is written there and
  // the schedule still spans train.steps, so a later --resume continues the same run. How a
  // model started from an intermediate checkpoint of another run is reproduced.
  long long until_step = 0;
};

struct TrainSummary {
  std::string run_dir, checkpoint_path;
  long long first_step = 0, last_step = 0;  // steps run in this invocation: (first, last]
  int num_scenes = 0;        // training scenes in memory
  int num_skipped = 0;       // scenes or sources left out (reasons on the log stream)
  double seconds = 0.0;
  double scenes_per_second = 0.0;
  double first_loss = 0.0, last_loss = 0.0;  // mean total loss of the first / last log window
  std::string BriefReport() const;
};

// Runs training; progress and skipped inputs go to `log`. Throws ConfigError for config
// problems and cogdrive::Error for unreadable data or run folders.
TrainSummary RunTraining(const TrainCommandOptions& options, std::ostream& log);

}  // namespace cogdrive::train
