// distributed.h (internal to cogdrive_train) — the process group of a data-parallel run:
// PyTorch's c10d with the Gloo backend (TCPStore rendezvous at master_addr:master_port,
// hosted by rank 0). No transport of our own: every collective is c10d's.
// Every failure (a rank that never joins, dies or stops answering within timeout_s) is a
// cogdrive::Error naming this rank, the operation and the step; nothing waits forever.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <string>
#include <vector>

#include "cogdrive/train/train.h"

namespace cogdrive::train {

class ProcessGroup {
 public:
  // Joins (or, as rank 0, hosts) the rendezvous; throws Error when the other ranks do not
  // join within options.timeout_s.
  explicit ProcessGroup(const DistributedOptions& options);
  ~ProcessGroup();
  int rank() const { return options_.rank; }
  int world_size() const { return options_.world_size; }

  // In place, summed over the ranks (one flat buffer per call: bucketed by the caller).
  void AllReduceSum(torch::Tensor& tensor, const std::string& what);
  // In place, rank 0's values everywhere.
  void Broadcast(torch::Tensor& tensor, const std::string& what);
  // Refuses to go on unless every rank passes the same text (the resolved config): each rank
  // publishes a hash, every rank compares all of them; the error names the ranks that differ.
  void CheckSame(const std::string& text, const std::string& what);
  void Barrier(const std::string& what);

 private:
  DistributedOptions options_;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cogdrive::train
