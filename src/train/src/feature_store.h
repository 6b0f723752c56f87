// feature_store.h (internal to cogdrive_train) — training features on disk, read back one
// scene at a time, so that training memory does not grow with the dataset.
//
// Build: every training scene's SceneFeatures, extracted once (the sources are read one at a
// time, as io::ForEachScene does), appended to one binary file (written through AtomicFile:
// never half-written), followed by an index (offset, size and rare flag per scene) and a key:
// a hash of the features config and the data list, so a resumed run reuses the file and a
// changed config rebuilds it. Get(i) reads scene i with pread: only the batches being trained
// on are in memory. A Prefetcher reads the next batch on a worker thread while the current one
// trains. Format (little-endian): "CDFEAT1\n", records, index, u64 index offset, "CDFEATIX".
#pragma once

#include <cstdint>
#include <functional>
#include <future>
#include <memory>
#include <string>
#include <vector>

#include "cogdrive/features/scene_features.h"

namespace cogdrive::train {

// One scene's features as bytes, and back (exposed for tests). Throws Error on bad bytes.
std::string EncodeFeatures(const features::SceneFeatures& f);
features::SceneFeatures DecodeFeatures(const std::string& bytes, const std::string& source);

class FeatureStore {
 public:
  // Opens `path` when it exists with this key; otherwise calls build(add) to write it, where
  // add(features, rare) appends one scene and build returns how many inputs it skipped (kept
  // in the index, so a reused file reports them too). Throws Error on I/O failure.
  FeatureStore(const std::string& path, uint64_t key,
               const std::function<int(const std::function<void(const features::SceneFeatures&, bool)>&)>& build);
  ~FeatureStore();
  size_t size() const { return offsets_.size(); }
  bool rare(size_t i) const { return rare_[i] != 0; }
  bool reused() const { return reused_; }
  int skipped() const { return skipped_; }  // inputs skipped when the file was built
  features::SceneFeatures Get(size_t i) const;  // thread-safe (pread)

 private:
  bool Open(uint64_t key);
  std::string path_;
  int fd_ = -1;
  std::vector<uint64_t> offsets_, sizes_;
  std::vector<uint8_t> rare_;
  bool reused_ = false;
  int skipped_ = 0;
};

// Reads batches ahead on one worker thread: Next() returns the batch requested by the previous
// Request() (or reads it now when none is pending).
class Prefetcher {
 public:
  explicit Prefetcher(const FeatureStore& store) : store_(store) {}
  void Request(std::vector<size_t> indices);
  std::vector<features::SceneFeatures> Next(const std::vector<size_t>& indices);

 private:
  const FeatureStore& store_;
  std::vector<size_t> pending_indices_;
  std::future<std::vector<features::SceneFeatures>> pending_;
};

}  // namespace cogdrive::train
