#include "feature_store.h"

#include <fcntl.h>
#include <unistd.h>

#include <cstring>
#include <fstream>
#include <type_traits>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"

namespace cogdrive::train {

namespace {

constexpr char kMagic[9] = "CDFEAT1\n";
constexpr char kIndexMagic[9] = "CDFEATIX";

// Bytes out: the fields of a record or of the index, in order.
struct Writer {
  std::string out;
  template <typename T>
  void Pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void Int(const int& v) { Pod<int32_t>(v); }
  template <typename T>
  void Vec(const std::vector<T>& v) {
    Pod<uint64_t>(v.size());
    if (!v.empty()) out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void Str(const std::string& s) {
    Pod<uint64_t>(s.size());
    out += s;
  }
  void StrVec(const std::vector<std::string>& v) {
    Pod<uint64_t>(v.size());
    for (const auto& s : v) Str(s);
  }
  template <typename E>
  void EnumVec(const std::vector<E>& v) {
    std::vector<int32_t> ints;
    for (E e : v) ints.push_back(static_cast<int32_t>(e));
    Vec(ints);
  }
};

// Bytes in, the same calls filling the fields; every length is checked against what is left.
struct Reader {
  const std::string& in;
  const std::string& source;
  size_t at = 0;
  void Need(size_t n) {
    if (n > in.size() - at)
      throw Error(source + ": truncated feature record (need " + std::to_string(n) + " bytes at " + std::to_string(at) + ")");
  }
  template <typename T>
  T Pod() {
    Need(sizeof(T));
    T v;
    std::memcpy(&v, in.data() + at, sizeof(T));
    at += sizeof(T);
    return v;
  }
  void Int(int& v) { v = Pod<int32_t>(); }
  template <typename T>
  void Vec(std::vector<T>& v) {
    const uint64_t n = Pod<uint64_t>();
    if (n > (in.size() - at) / sizeof(T)) throw Error(source + ": bad vector length in a feature record");
    v.resize(n);
    if (n) std::memcpy(v.data(), in.data() + at, n * sizeof(T));
    at += n * sizeof(T);
  }
  void Str(std::string& s) {
    const uint64_t n = Pod<uint64_t>();
    Need(n);
    s = in.substr(at, n);
    at += n;
  }
  void StrVec(std::vector<std::string>& v) {
    const uint64_t n = Pod<uint64_t>();
    if (n > in.size() - at) throw Error(source + ": bad string count in a feature record");
    v.resize(n);
    for (auto& s : v) Str(s);
  }
  template <typename E>
  void EnumVec(std::vector<E>& v) {
    std::vector<int32_t> ints;
    Vec(ints);
    v.clear();
    for (int32_t e : ints) v.push_back(static_cast<E>(e));
  }
};

// The one field list of a record, for writing (Writer, const features) and reading (Reader).
template <typename Io, typename Features>
void RecordFields(Io& io, Features& f) {
  io.Str(f.scenario_id);
  io.Int(f.current_step);
  io.Int(f.history_steps);
  io.Int(f.future_steps);
  io.Int(f.lane_points);
  io.Int(f.num_agents);
  io.Int(f.num_lanes);
  io.Int(f.edges_per_token);
  io.StrVec(f.agent_ids);
  io.EnumVec(f.agent_types);
  io.Vec(f.agent_poses);
  io.Vec(f.agent_history);
  io.Vec(f.lane_ids);
  io.EnumVec(f.lane_types);
  io.Vec(f.lane_poses);
  io.Vec(f.lane_features);
  io.Vec(f.edge_index);
  io.Vec(f.edge_rel);
  io.Vec(f.future);
  io.Vec(f.future_valid);
  io.Vec(f.neighbor_index);
  io.Vec(f.neighbor_mode);
  io.Vec(f.neighbor_side);
}

}  // namespace

std::string EncodeFeatures(const features::SceneFeatures& f) {
  Writer w;
  RecordFields(w, f);
  return w.out;
}

features::SceneFeatures DecodeFeatures(const std::string& bytes, const std::string& source) {
  Reader r{bytes, source};
  features::SceneFeatures f;
  RecordFields(r, f);
  if (r.at != bytes.size()) throw Error(source + ": trailing bytes in a feature record");
  return f;
}

FeatureStore::FeatureStore(
    const std::string& path, uint64_t key,
    const std::function<int(const std::function<void(const features::SceneFeatures&, bool)>&)>& build)
    : path_(path) {
  if (Open(key)) {
    reused_ = true;
    return;
  }
  offsets_.clear();
  sizes_.clear();
  rare_.clear();
  {
    AtomicFile file(path);
    std::ofstream out(file.temp_path(), std::ios::binary | std::ios::trunc);
    if (!out) throw Error(path + ": cannot open for writing");
    out.write(kMagic, 8);
    uint64_t at = 8;
    const int skipped = build([&](const features::SceneFeatures& f, bool rare) {
      const std::string bytes = EncodeFeatures(f);
      out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
      offsets_.push_back(at);
      sizes_.push_back(bytes.size());
      rare_.push_back(rare ? 1 : 0);
      at += bytes.size();
    });
    Writer w;
    w.Pod<uint64_t>(key);
    w.Pod<int64_t>(skipped);
    w.Vec(offsets_);
    w.Vec(sizes_);
    w.Vec(rare_);
    w.Pod<uint64_t>(at);
    w.out.append(kIndexMagic, 8);
    out.write(w.out.data(), static_cast<std::streamsize>(w.out.size()));
    out.flush();
    if (!out) throw Error(path + ": write failed (disk full?)");
    out.close();
    file.Commit();
  }
  offsets_.clear();
  sizes_.clear();
  rare_.clear();
  if (!Open(key)) throw Error(path + ": the feature file just written cannot be read back");
}

FeatureStore::~FeatureStore() {
  if (fd_ >= 0) ::close(fd_);
}

bool FeatureStore::Open(uint64_t key) {
  const int fd = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  auto fail = [&] {
    ::close(fd);
    return false;
  };
  const off_t end = ::lseek(fd, 0, SEEK_END);
  if (end < 24) return fail();
  char tail[16];
  if (::pread(fd, tail, 16, end - 16) != 16 || std::memcmp(tail + 8, kIndexMagic, 8) != 0) return fail();
  uint64_t index_at = 0;
  std::memcpy(&index_at, tail, 8);
  if (index_at < 8 || index_at > static_cast<uint64_t>(end) - 16) return fail();
  std::string index(static_cast<size_t>(end - 8 - static_cast<off_t>(index_at)), '\0');
  if (::pread(fd, index.data(), index.size(), static_cast<off_t>(index_at)) != static_cast<ssize_t>(index.size()))
    return fail();
  // Parsed into locals, kept only when the whole index is valid (a failed parse must leave
  // nothing behind for the rebuild to append to).
  std::vector<uint64_t> offsets, sizes;
  std::vector<uint8_t> rare;
  int64_t skipped = 0;
  try {
    Reader r{index, path_};
    if (r.Pod<uint64_t>() != key) return fail();  // another config or data: rebuild
    skipped = r.Pod<int64_t>();
    r.Vec(offsets);
    r.Vec(sizes);
    r.Vec(rare);
    if (r.Pod<uint64_t>() != index_at || r.at != index.size()) return fail();  // the index ends with its offset
    if (offsets.size() != sizes.size() || offsets.size() != rare.size() || skipped < 0) return fail();
    for (size_t i = 0; i < offsets.size(); ++i)
      if (offsets[i] < 8 || sizes[i] > index_at || offsets[i] > index_at - sizes[i]) return fail();
  } catch (const Error&) {
    return fail();
  }
  offsets_ = std::move(offsets);
  sizes_ = std::move(sizes);
  rare_ = std::move(rare);
  skipped_ = static_cast<int>(skipped);
  fd_ = fd;
  return true;
}

features::SceneFeatures FeatureStore::Get(size_t i) const {
  if (i >= offsets_.size()) throw Error(path_ + ": scene " + std::to_string(i) + " out of range");
  std::string bytes(sizes_[i], '\0');
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::pread(fd_, bytes.data() + done, bytes.size() - done, static_cast<off_t>(offsets_[i] + done));
    if (n <= 0) throw Error(path_ + ": read failed at scene " + std::to_string(i));
    done += static_cast<size_t>(n);
  }
  return DecodeFeatures(bytes, path_);
}

void Prefetcher::Request(std::vector<size_t> indices) {
  pending_indices_ = indices;
  pending_ = std::async(std::launch::async, [this, indices = std::move(indices)] {
    std::vector<features::SceneFeatures> out;
    for (size_t i : indices) out.push_back(store_.Get(i));
    return out;
  });
}

std::vector<features::SceneFeatures> Prefetcher::Next(const std::vector<size_t>& indices) {
  if (pending_.valid()) {
    std::vector<features::SceneFeatures> got = pending_.get();
    if (pending_indices_ == indices) return got;
  }
  std::vector<features::SceneFeatures> out;
  for (size_t i : indices) out.push_back(store_.Get(i));
  return out;
}

}  // namespace cogdrive::train
