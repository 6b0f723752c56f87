// cogdrive/io/shard.h — compact binary shards of many scenes (generated or converted), with
// random access by index.
//
// File layout (all integers little-endian):
//   header  48 bytes: magic "CDSHARD\0", u32 version (kShardVersion; 1 is still read), u32 header size (48),
//           u64 scene count, u64 map count, u64 index offset, u32 CRC-32 of the preceding
//           40 bytes, u32 reserved (0)
//   records map and scene records in the order they were added, each one zstd frame of the
//           binary encoding of a Map or a Scenario. A map is stored once per shard however
//           many scenes share it (deduplicated by content); a scene names its map by index.
//   index   one 24-byte entry per map, then per scene: u64 offset, u32 compressed size,
//           u32 raw size, u32 CRC-32 of the compressed bytes, u32 map index (scenes;
//           0xFFFFFFFF = no map) or 0 (maps)
//   footer  u32 CRC-32 of the index, magic "CDSHEND\0"
// Writers produce byte-identical files for identical scenes added in the same order.
// Files are written to a temporary and renamed into place on Finish() (cogdrive::AtomicFile).
//
// Example:
//   io::ShardWriter w("out/scenes-000.cdshard");
//   for (const auto& s : scenes) w.Add(s);
//   w.Finish();
//   io::ShardReader r("out/scenes-000.cdshard");
//   Scenario s = r.ReadScene(17);   // source_path reads "out/scenes-000.cdshard#17"
//
// Errors: every problem of a shard file (magic, version, truncation, bounds, checksum,
// decompression, malformed record) throws cogdrive::InputError naming the file, the record
// ("scene 17", "map 0", "header", "index") and the problem.
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "cogdrive/core/file_util.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/map/map.h"

namespace cogdrive::io {

// Version 2 adds each lane's speed limit (an optional f64 after its right neighbour);
// readers still read version 1 (no speed limits).
inline constexpr uint32_t kShardVersion = 2;
inline constexpr uint32_t kOldestShardVersion = 1;
inline constexpr const char* kShardExtension = ".cdshard";

// A shard's scenes carry source_path "FILE#INDEX" (ShardReader::ReadScene). The file a
// scene's source_path names: FILE for such a path, the path itself for any other.
std::string ShardScenePath(const std::string& shard_path, int index);
std::string SourceFileOf(const std::string& source_path);

// Binary encodings of one record (uncompressed), exposed for tests and tools.
// `version` 1 leaves out the lanes' speed limits (for readers of older builds).
std::string EncodeMap(const Map& map, uint32_t version = kShardVersion);
std::string EncodeScenario(const Scenario& scenario, uint32_t map_index);

class ShardWriter {
 public:
  // zstd_level: 1 (fast) .. 19 (small); 3 is zstd's default trade-off. version:
  // kOldestShardVersion .. kShardVersion (an older one for readers of older builds; what
  // it cannot hold, such as speed limits in version 1, is left out). Throws ConfigError.
  explicit ShardWriter(std::string path, int zstd_level = 3, uint32_t version = kShardVersion);
  ~ShardWriter();  // without Finish(): the temporary is removed, nothing appears at path
  ShardWriter(const ShardWriter&) = delete;
  ShardWriter& operator=(const ShardWriter&) = delete;

  void Add(const Scenario& scenario);
  void Finish();  // index + footer + header, then rename into place; throws Error
  int num_scenes() const { return static_cast<int>(scene_entries_.size()); }

 private:
  struct Entry {
    uint64_t offset;
    uint32_t size, raw_size, crc, map_index;
  };
  Entry WriteRecord(const std::string& raw);
  void WriteBytes(const void* data, size_t n);

  AtomicFile file_;
  std::FILE* out_ = nullptr;
  int zstd_level_;
  uint32_t version_;
  uint64_t offset_ = 0;
  std::vector<Entry> map_entries_, scene_entries_;
  std::unordered_map<const Map*, uint32_t> map_by_pointer_;
  std::unordered_map<std::string, uint32_t> map_by_content_;  // raw encoding -> index
  std::vector<std::shared_ptr<const Map>> keep_alive_;  // pointers stay unique while mapped
  bool finished_ = false;
};

class ShardReader {
 public:
  // Reads and checks header and index; throws InputError.
  explicit ShardReader(std::string path);
  ~ShardReader();
  ShardReader(const ShardReader&) = delete;
  ShardReader& operator=(const ShardReader&) = delete;

  const std::string& path() const { return path_; }
  int num_scenes() const { return static_cast<int>(scenes_.size()); }
  int num_maps() const { return static_cast<int>(maps_.size()); }
  // Scene `index` (0-based), with its map shared among scenes read through this reader.
  // Thread-safe. Throws InputError on a bad record, std::out_of_range on a bad index.
  Scenario ReadScene(int index) const;
  std::vector<Scenario> ReadAll() const;

 private:
  struct Entry {
    uint64_t offset;
    uint32_t size, raw_size, crc, map_index;
  };
  std::string ReadRecord(const Entry& e, const std::string& what) const;
  std::shared_ptr<const Map> MapAt(uint32_t index, const std::string& what) const;

  std::string path_;
  int fd_ = -1;
  uint32_t version_ = kShardVersion;
  std::vector<Entry> maps_, scenes_;
  mutable std::mutex mutex_;
  mutable std::vector<std::shared_ptr<const Map>> map_cache_;
};

// Every scene of a shard file (maps shared).
std::vector<Scenario> ReadShard(const std::string& path);

}  // namespace cogdrive::io
