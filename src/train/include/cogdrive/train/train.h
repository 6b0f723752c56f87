// cogdrive/train/train.h — `cogdrive train CONFIG`: the training loop of the CogDrive model
// as a function (this header includes no LibTorch).
//
// The config (JSON, see configs/*.json) holds every hyper-parameter:
//   features / model / loss   cogdrive/model/config.h
//   data   train: a path or a list of paths (generated shard folders, AV2 folders,
//                 INTERACTION files; anything io::ForEachScene reads), relative to the
//                 working directory; max_scenes (0 = all); strict (stop at a bad source)
//   optim  AdamW: lr, weight_decay, beta1, beta2, eps; schedule: linear warm-up over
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
// minADE/minFDE of the winner, lr, scenes/s) and loss_curves.png, and features.bin: every
// training scene's features, extracted once and read back a batch at a time (reused by a
// later run with the same features config and unchanged sources; rebuilt otherwise).
// Seeds: torch's generator and the shuffling engine are seeded from train.seed; with
// --resume both continue from the checkpoint's saved states.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

namespace cogdrive::train {

// Data-parallel training on PyTorch's c10d (Gloo backend, CPU tensors; CUDA tensors are
// staged through the host): world_size processes, on one machine or several, each rank
// training on its own part of every global batch. Semantics of one large batch: every rank
// draws the same seeded shuffle; rank r takes the scenes r, r + N, r + 2N, ... of each global
// batch of train.batch_size (which must divide by N); the loss's denominators are summed over
// the ranks (model::LossNormalizers), and so are the gradients, so N ranks train the model one
// process trains on the whole batch (float summation order aside). Rank 0 broadcasts the
// initial weights, writes checkpoint.pt (the one-process format), log.jsonl and the plot;
// --resume resumes every rank from it. A config that differs between ranks is refused at
// start-up. A rank that dies, never joins or stops answering makes the others stop with an
// Error within timeout_s.
struct DistributedOptions {
  int rank = 0;
  int world_size = 1;                   // 1: one process, no process group
  std::string master_addr = "127.0.0.1";  // rank 0's host (TCPStore rendezvous)
  int master_port = 29500;
  double timeout_s = 60.0;              // rendezvous and every collective
  bool IsValid(std::string* why) const;
};

// The distributed settings from the command line, else from the environment as torchrun and
// Slurm-style launchers set it (RANK, WORLD_SIZE, MASTER_ADDR, MASTER_PORT); "HOST:PORT" for
// master. Throws ConfigError naming the flag or variable on bad values.
DistributedOptions ResolveDistributed(int rank, int world_size, const std::string& master,
                                      double timeout_s);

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
  DistributedOptions distributed;  // world_size 1: one process
};

struct TrainSummary {
  std::string run_dir, checkpoint_path;
  long long first_step = 0, last_step = 0;  // steps run in this invocation: (first, last]
  int num_scenes = 0;        // training scenes (in the run folder's feature file)
  int num_skipped = 0;       // scenes or sources left out (reasons on the log stream)
  double seconds = 0.0;
  double scenes_per_second = 0.0;
  double first_loss = 0.0, last_loss = 0.0;  // mean total loss of the first / last log window
  std::string BriefReport() const;
};

// Runs training; progress and skipped inputs go to `log`. Throws ConfigError for config
// problems and cogdrive::Error for unreadable data or run folders.
TrainSummary RunTraining(const TrainCommandOptions& options, std::ostream& log);

// `cogdrive train CONFIG --nproc N`: N worker processes of `worker_command` (the command line
// with "--rank R --world-size N --master 127.0.0.1:PORT" appended, PORT a free local port),
// waited for. When one fails, the others are stopped; the returned message names the rank
// and how it ended. Returns the exit status (0 when every rank succeeded).
int LaunchLocalWorkers(const std::vector<std::string>& worker_command, int nproc, std::ostream& log);
// The worker command of `cogdrive ... --nproc N ...`: this executable (/proc/self/exe) and
// argv[1..] without --nproc and its value.
std::vector<std::string> WorkerCommand(int argc, const char* const* argv);

}  // namespace cogdrive::train
