#include "cogdrive/io/shard.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>
#include <zstd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "cogdrive/core/error.h"

namespace cogdrive::io {

std::string ShardScenePath(const std::string& shard_path, int index) {
  return shard_path + "#" + std::to_string(index);
}

std::string SourceFileOf(const std::string& source_path) {
  const size_t hash = source_path.rfind('#');
  const bool indexed = hash != std::string::npos && hash + 1 < source_path.size() &&
                       source_path.find_first_not_of("0123456789", hash + 1) == std::string::npos;
  return indexed ? source_path.substr(0, hash) : source_path;
}


namespace {

constexpr char kMagic[8] = {'C', 'D', 'S', 'H', 'A', 'R', 'D', '\0'};
constexpr char kEndMagic[8] = {'C', 'D', 'S', 'H', 'E', 'N', 'D', '\0'};
constexpr uint32_t kHeaderSize = 48;
constexpr uint32_t kEntrySize = 24;
constexpr uint32_t kFooterSize = 12;
constexpr uint32_t kNoMap = 0xFFFFFFFFu;

uint32_t Crc32(const void* data, size_t n) {
  return static_cast<uint32_t>(
      crc32(crc32(0L, Z_NULL, 0), static_cast<const Bytef*>(data), static_cast<uInt>(n)));
}

// ---- encoding ----------------------------------------------------------------------------

class Encoder {
 public:
  void U8(uint8_t v) { out_.push_back(static_cast<char>(v)); }
  void U32(uint32_t v) {
    for (int i = 0; i < 4; ++i) U8(static_cast<uint8_t>(v >> (8 * i)));
  }
  void U64(uint64_t v) {
    for (int i = 0; i < 8; ++i) U8(static_cast<uint8_t>(v >> (8 * i)));
  }
  void I32(int32_t v) { U32(static_cast<uint32_t>(v)); }
  void I64(int64_t v) { U64(static_cast<uint64_t>(v)); }
  void F64(double v) {
    uint64_t bits;
    std::memcpy(&bits, &v, 8);
    U64(bits);
  }
  void Str(const std::string& s) {
    U32(static_cast<uint32_t>(s.size()));
    out_.append(s);
  }
  void Point(Vec2 p) {
    F64(p.x);
    F64(p.y);
  }
  void Line(const Polyline& line) {
    U32(static_cast<uint32_t>(line.size()));
    for (Vec2 p : line) Point(p);
  }
  void Ids(const std::vector<int64_t>& ids) {
    U32(static_cast<uint32_t>(ids.size()));
    for (int64_t id : ids) I64(id);
  }
  void OptI64(const std::optional<int64_t>& v) {
    U8(v ? 1 : 0);
    if (v) I64(*v);
  }
  void OptF64(const std::optional<double>& v) {
    U8(v ? 1 : 0);
    if (v) F64(*v);
  }
  std::string& bytes() { return out_; }

 private:
  std::string out_;
};

// Bounds-checked reads; a short or malformed record throws InputError(file, what, ...).
class Decoder {
 public:
  Decoder(const std::string& data, const std::string& file, const std::string& what)
      : data_(data), file_(file), what_(what) {}
  uint8_t U8() {
    Need(1);
    return static_cast<uint8_t>(data_[pos_++]);
  }
  uint32_t U32() {
    Need(4);
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t(static_cast<uint8_t>(data_[pos_++])) << (8 * i);
    return v;
  }
  uint64_t U64() {
    Need(8);
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= uint64_t(static_cast<uint8_t>(data_[pos_++])) << (8 * i);
    return v;
  }
  int32_t I32() { return static_cast<int32_t>(U32()); }
  int64_t I64() { return static_cast<int64_t>(U64()); }
  double F64() {
    const uint64_t bits = U64();
    double v;
    std::memcpy(&v, &bits, 8);
    return v;
  }
  std::string Str() {
    const uint32_t n = Count(1);
    std::string s = data_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  Vec2 Point() {
    const double x = F64();
    return {x, F64()};
  }
  Polyline Line() {
    Polyline line(Count(16));
    for (auto& p : line) p = Point();
    return line;
  }
  std::vector<int64_t> Ids() {
    std::vector<int64_t> ids(Count(8));
    for (auto& id : ids) id = I64();
    return ids;
  }
  std::optional<int64_t> OptI64() {
    if (!U8()) return std::nullopt;
    return I64();
  }
  std::optional<double> OptF64() {
    if (!U8()) return std::nullopt;
    return F64();
  }
  // An element count, checked against the bytes left (each element >= min_bytes).
  uint32_t Count(size_t min_bytes) {
    const uint32_t n = U32();
    if (n > (data_.size() - pos_) / min_bytes) Fail("element count " + std::to_string(n) + " exceeds the record");
    return n;
  }
  void ExpectEnd() {
    if (pos_ != data_.size()) Fail(std::to_string(data_.size() - pos_) + " trailing bytes");
  }
  [[noreturn]] void Fail(const std::string& detail) const { throw InputError(file_, what_, detail); }

 private:
  void Need(size_t n) {
    if (data_.size() - pos_ < n) Fail("record truncated at byte " + std::to_string(pos_));
  }
  const std::string& data_;
  const std::string& file_;
  const std::string& what_;
  size_t pos_ = 0;
};

Map DecodeMap(Decoder& d, uint32_t version) {
  Map map;
  map.lane_segments.resize(d.Count(8));
  for (auto& lane : map.lane_segments) {
    lane.id = d.I64();
    const uint8_t type = d.U8();
    if (type > static_cast<uint8_t>(LaneType::kUnknown)) d.Fail("bad lane type");
    lane.lane_type = static_cast<LaneType>(type);
    lane.is_intersection = d.U8() != 0;
    lane.centerline = d.Line();
    lane.left_boundary = d.Line();
    lane.right_boundary = d.Line();
    lane.left_mark_type = d.Str();
    lane.right_mark_type = d.Str();
    lane.predecessors = d.Ids();
    lane.successors = d.Ids();
    lane.left_neighbor = d.OptI64();
    lane.right_neighbor = d.OptI64();
    if (version >= 2) {
      lane.speed_limit_mps = d.OptF64();
      if (lane.speed_limit_mps && !(*lane.speed_limit_mps > 0 && std::isfinite(*lane.speed_limit_mps)))
        d.Fail("lane " + std::to_string(lane.id) + ": speed limit must be positive and finite");
    }
  }
  map.crossings.resize(d.Count(8));
  for (auto& c : map.crossings) {
    c.id = d.I64();
    for (auto& p : c.edge1) p = d.Point();
    for (auto& p : c.edge2) p = d.Point();
  }
  map.drivable_areas.resize(d.Count(8));
  for (auto& a : map.drivable_areas) {
    a.id = d.I64();
    a.boundary = d.Line();
  }
  d.ExpectEnd();
  return map;
}

}  // namespace

std::string EncodeMap(const Map& map, uint32_t version) {
  Encoder e;
  e.U32(static_cast<uint32_t>(map.lane_segments.size()));
  for (const auto& lane : map.lane_segments) {
    e.I64(lane.id);
    e.U8(static_cast<uint8_t>(lane.lane_type));
    e.U8(lane.is_intersection ? 1 : 0);
    e.Line(lane.centerline);
    e.Line(lane.left_boundary);
    e.Line(lane.right_boundary);
    e.Str(lane.left_mark_type);
    e.Str(lane.right_mark_type);
    e.Ids(lane.predecessors);
    e.Ids(lane.successors);
    e.OptI64(lane.left_neighbor);
    e.OptI64(lane.right_neighbor);
    if (version >= 2) e.OptF64(lane.speed_limit_mps);
  }
  e.U32(static_cast<uint32_t>(map.crossings.size()));
  for (const auto& c : map.crossings) {
    e.I64(c.id);
    for (Vec2 p : c.edge1) e.Point(p);
    for (Vec2 p : c.edge2) e.Point(p);
  }
  e.U32(static_cast<uint32_t>(map.drivable_areas.size()));
  for (const auto& a : map.drivable_areas) {
    e.I64(a.id);
    e.Line(a.boundary);
  }
  return std::move(e.bytes());
}

std::string EncodeScenario(const Scenario& s, uint32_t map_index) {
  Encoder e;
  e.Str(s.id);
  e.Str(s.source);
  e.Str(s.city);
  e.Str(s.source_path);
  e.F64(s.dt_s);
  e.I32(s.num_timesteps);
  e.I32(s.num_observed);
  e.U32(static_cast<uint32_t>(s.timestamps_ns.size()));
  for (int64_t t : s.timestamps_ns) e.I64(t);
  e.Str(s.focal_track_id);
  e.Str(s.ego_track_id);
  e.U32(static_cast<uint32_t>(s.tracks.size()));
  for (const auto& track : s.tracks) {
    e.Str(track.id);
    e.U8(static_cast<uint8_t>(track.type));
    e.U8(static_cast<uint8_t>(track.category));
    e.OptF64(track.length_m);
    e.OptF64(track.width_m);
    e.U32(static_cast<uint32_t>(track.states.size()));
    for (const auto& st : track.states) {
      e.U8(st.valid ? 1 : 0);
      if (!st.valid) continue;
      e.F64(st.x);
      e.F64(st.y);
      e.F64(st.heading);
      e.F64(st.vx);
      e.F64(st.vy);
    }
  }
  e.U32(static_cast<uint32_t>(s.interaction_labels.size()));
  for (const auto& l : s.interaction_labels) {
    e.Str(l.neighbor_id);
    e.I32(l.mode);
    e.F64(l.cumulative_bearing_change_rad);
  }
  e.U32(static_cast<uint32_t>(s.tags.size()));
  for (const auto& [k, v] : s.tags) {  // std::map: sorted, so deterministic
    e.Str(k);
    e.Str(v);
  }
  e.U32(map_index);
  return std::move(e.bytes());
}

// ---- writer ------------------------------------------------------------------------------

ShardWriter::ShardWriter(std::string path, int zstd_level, uint32_t version)
    : file_(std::move(path)), zstd_level_(zstd_level), version_(version) {
  if (version < kOldestShardVersion || version > kShardVersion)
    throw ConfigError("shard version", std::to_string(version) + ": this build writes " +
                      std::to_string(kOldestShardVersion) + " to " + std::to_string(kShardVersion));
  out_ = std::fopen(file_.temp_path().c_str(), "wb");
  if (!out_) throw Error(file_.path() + ": cannot write: " + std::strerror(errno));
  const std::string zeros(kHeaderSize, '\0');  // the header is filled in by Finish()
  WriteBytes(zeros.data(), zeros.size());
}

ShardWriter::~ShardWriter() {
  if (out_) std::fclose(out_);
}

void ShardWriter::WriteBytes(const void* data, size_t n) {
  if (std::fwrite(data, 1, n, out_) != n)
    throw Error(file_.path() + ": write failed: " + std::strerror(errno));
  offset_ += n;
}

ShardWriter::Entry ShardWriter::WriteRecord(const std::string& raw) {
  std::string compressed(ZSTD_compressBound(raw.size()), '\0');
  const size_t n = ZSTD_compress(compressed.data(), compressed.size(), raw.data(), raw.size(),
                                 zstd_level_);
  if (ZSTD_isError(n)) throw Error(file_.path() + ": zstd: " + ZSTD_getErrorName(n));
  if (raw.size() > 0xFFFFFFFFu || n > 0xFFFFFFFFu) throw Error(file_.path() + ": record over 4 GiB");
  Entry entry{offset_, static_cast<uint32_t>(n), static_cast<uint32_t>(raw.size()),
              Crc32(compressed.data(), n), 0};
  WriteBytes(compressed.data(), n);
  return entry;
}

void ShardWriter::Add(const Scenario& scenario) {
  COGDRIVE_CHECK(!finished_, "ShardWriter::Add after Finish");
  uint32_t map_index = kNoMap;
  if (scenario.map) {
    auto it = map_by_pointer_.find(scenario.map.get());
    if (it != map_by_pointer_.end()) {
      map_index = it->second;
    } else {
      std::string raw = EncodeMap(*scenario.map, version_);
      auto found = map_by_content_.find(raw);
      if (found != map_by_content_.end()) {
        map_index = found->second;
      } else {
        map_index = static_cast<uint32_t>(map_entries_.size());
        map_entries_.push_back(WriteRecord(raw));
        map_by_content_.emplace(std::move(raw), map_index);
      }
      map_by_pointer_.emplace(scenario.map.get(), map_index);
      keep_alive_.push_back(scenario.map);
    }
  }
  Entry entry = WriteRecord(EncodeScenario(scenario, map_index));
  entry.map_index = map_index;
  scene_entries_.push_back(entry);
}

void ShardWriter::Finish() {
  COGDRIVE_CHECK(!finished_, "ShardWriter::Finish twice");
  Encoder index;
  for (const auto* entries : {&map_entries_, &scene_entries_})
    for (const Entry& e : *entries) {
      index.U64(e.offset);
      index.U32(e.size);
      index.U32(e.raw_size);
      index.U32(e.crc);
      index.U32(e.map_index);
    }
  const uint64_t index_offset = offset_;
  WriteBytes(index.bytes().data(), index.bytes().size());
  Encoder footer;
  footer.U32(Crc32(index.bytes().data(), index.bytes().size()));
  footer.bytes().append(kEndMagic, 8);
  WriteBytes(footer.bytes().data(), footer.bytes().size());

  Encoder header;
  header.bytes().append(kMagic, 8);
  header.U32(version_);
  header.U32(kHeaderSize);
  header.U64(scene_entries_.size());
  header.U64(map_entries_.size());
  header.U64(index_offset);
  header.U32(Crc32(header.bytes().data(), header.bytes().size()));
  header.U32(0);
  const bool ok = std::fseek(out_, 0, SEEK_SET) == 0 &&
                  std::fwrite(header.bytes().data(), 1, kHeaderSize, out_) == kHeaderSize &&
                  std::fflush(out_) == 0 && ::fsync(::fileno(out_)) == 0;
  const bool closed = std::fclose(out_) == 0;
  out_ = nullptr;
  if (!ok || !closed) throw Error(file_.path() + ": write failed: " + std::strerror(errno));
  file_.Commit();
  finished_ = true;
}

// ---- reader ------------------------------------------------------------------------------

ShardReader::ShardReader(std::string path) : path_(std::move(path)) {
  fd_ = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw InputError(path_, "", std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd_, &st) != 0) throw InputError(path_, "", "cannot stat");
  const uint64_t file_size = static_cast<uint64_t>(st.st_size);
  auto read_at = [&](uint64_t offset, size_t n, const std::string& what) {
    std::string buf(n, '\0');
    if (offset + n > file_size ||
        ::pread(fd_, buf.data(), n, static_cast<off_t>(offset)) != static_cast<ssize_t>(n))
      throw InputError(path_, what, "file truncated (" + std::to_string(file_size) + " bytes)");
    return buf;
  };
  auto close_and_throw = [&](const std::string& what, const std::string& detail) {
    ::close(fd_);
    fd_ = -1;
    throw InputError(path_, what, detail);
  };
  try {
    const std::string header = read_at(0, kHeaderSize, "header");
    if (std::memcmp(header.data(), kMagic, 8) != 0)
      close_and_throw("header", "not a CogDrive shard (bad magic)");
    Decoder h(header, path_, "header");
    for (int i = 0; i < 8; ++i) h.U8();
    const uint32_t version = h.U32();
    if (version < kOldestShardVersion || version > kShardVersion)
      close_and_throw("header", "unsupported version " + std::to_string(version) + " (this build reads " +
                                    std::to_string(kOldestShardVersion) + " to " +
                                    std::to_string(kShardVersion) + ")");
    version_ = version;
    if (h.U32() != kHeaderSize) close_and_throw("header", "bad header size");
    const uint64_t num_scenes = h.U64(), num_maps = h.U64(), index_offset = h.U64();
    if (h.U32() != Crc32(header.data(), 40)) close_and_throw("header", "checksum mismatch");
    const uint64_t count = num_scenes + num_maps;
    if (num_scenes > file_size / kEntrySize || num_maps > file_size / kEntrySize ||
        index_offset < kHeaderSize || index_offset + count * kEntrySize + kFooterSize != file_size)
      close_and_throw("header", "scene/map counts and index offset do not match the file size " +
                                    std::to_string(file_size) + " (truncated?)");
    const std::string index = read_at(index_offset, count * kEntrySize, "index");
    const std::string footer = read_at(index_offset + count * kEntrySize, kFooterSize, "footer");
    Decoder f(footer, path_, "footer");
    if (f.U32() != Crc32(index.data(), index.size())) close_and_throw("index", "checksum mismatch");
    if (std::memcmp(footer.data() + 4, kEndMagic, 8) != 0) close_and_throw("footer", "bad end magic");
    Decoder d(index, path_, "index");
    for (uint64_t i = 0; i < count; ++i) {
      Entry e{d.U64(), d.U32(), d.U32(), d.U32(), d.U32()};
      const bool is_map = i < num_maps;
      const std::string what = is_map ? "map " + std::to_string(i)
                                      : "scene " + std::to_string(i - num_maps);
      if (e.offset < kHeaderSize || e.offset + e.size > index_offset)
        close_and_throw(what, "record out of bounds");
      if (!is_map && e.map_index != kNoMap && e.map_index >= num_maps)
        close_and_throw(what, "names map " + std::to_string(e.map_index) + " of " + std::to_string(num_maps));
      (is_map ? maps_ : scenes_).push_back(e);
    }
  } catch (const InputError&) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
    throw;
  }
  map_cache_.resize(maps_.size());
}

ShardReader::~ShardReader() {
  if (fd_ >= 0) ::close(fd_);
}

std::string ShardReader::ReadRecord(const Entry& e, const std::string& what) const {
  std::string compressed(e.size, '\0');
  if (::pread(fd_, compressed.data(), e.size, static_cast<off_t>(e.offset)) != static_cast<ssize_t>(e.size))
    throw InputError(path_, what, "cannot read record");
  if (Crc32(compressed.data(), compressed.size()) != e.crc)
    throw InputError(path_, what, "checksum mismatch (corrupt record)");
  std::string raw(e.raw_size, '\0');
  const size_t n = ZSTD_decompress(raw.data(), raw.size(), compressed.data(), compressed.size());
  if (ZSTD_isError(n)) throw InputError(path_, what, std::string("zstd: ") + ZSTD_getErrorName(n));
  if (n != e.raw_size) throw InputError(path_, what, "decompressed size differs from the index");
  return raw;
}

std::shared_ptr<const Map> ShardReader::MapAt(uint32_t index, const std::string& what) const {
  if (index == kNoMap) return nullptr;
  std::lock_guard<std::mutex> lock(mutex_);
  if (!map_cache_[index]) {
    const std::string map_what = "map " + std::to_string(index);
    const std::string raw = ReadRecord(maps_[index], map_what);
    Decoder d(raw, path_, map_what);
    map_cache_[index] = std::make_shared<const Map>(DecodeMap(d, version_));
  }
  return map_cache_[index];
}

Scenario ShardReader::ReadScene(int index) const {
  if (index < 0 || index >= num_scenes())
    throw std::out_of_range(path_ + ": scene " + std::to_string(index) + " of " +
                            std::to_string(num_scenes()));
  const std::string what = "scene " + std::to_string(index);
  const std::string raw = ReadRecord(scenes_[index], what);
  Decoder d(raw, path_, what);
  Scenario s;
  s.id = d.Str();
  s.source = d.Str();
  s.city = d.Str();
  d.Str();  // the stored source_path; the shard location replaces it
  s.source_path = ShardScenePath(path_, index);
  s.dt_s = d.F64();
  s.num_timesteps = d.I32();
  s.num_observed = d.I32();
  s.timestamps_ns.resize(d.Count(8));
  for (auto& t : s.timestamps_ns) t = d.I64();
  s.focal_track_id = d.Str();
  s.ego_track_id = d.Str();
  s.tracks.resize(d.Count(8));
  for (auto& track : s.tracks) {
    track.id = d.Str();
    const uint8_t type = d.U8(), category = d.U8();
    if (type >= kNumObjectTypes || category > 3) d.Fail("track '" + track.id + "': bad type/category");
    track.type = static_cast<ObjectType>(type);
    track.category = static_cast<TrackCategory>(category);
    track.length_m = d.OptF64();
    track.width_m = d.OptF64();
    track.states.resize(d.Count(1));
    for (auto& st : track.states) {
      st.valid = d.U8() != 0;
      if (!st.valid) continue;
      st.x = d.F64();
      st.y = d.F64();
      st.heading = d.F64();
      st.vx = d.F64();
      st.vy = d.F64();
    }
  }
  s.interaction_labels.resize(d.Count(8));
  for (auto& l : s.interaction_labels) {
    l.neighbor_id = d.Str();
    l.mode = d.I32();
    l.cumulative_bearing_change_rad = d.F64();
  }
  const uint32_t num_tags = d.Count(8);
  for (uint32_t i = 0; i < num_tags; ++i) {
    std::string key = d.Str();
    s.tags[key] = d.Str();
  }
  const uint32_t map_index = d.U32();
  d.ExpectEnd();
  if (map_index != scenes_[index].map_index) d.Fail("map index differs from the index table");
  s.map = MapAt(map_index, what);
  try {
    ValidateScenario(s);
  } catch (const Error& e) {
    throw InputError(path_, what, e.what());
  }
  return s;
}

std::vector<Scenario> ShardReader::ReadAll() const {
  std::vector<Scenario> scenes;
  scenes.reserve(scenes_.size());
  for (int i = 0; i < num_scenes(); ++i) scenes.push_back(ReadScene(i));
  return scenes;
}

std::vector<Scenario> ReadShard(const std::string& path) { return ShardReader(path).ReadAll(); }

}  // namespace cogdrive::io
