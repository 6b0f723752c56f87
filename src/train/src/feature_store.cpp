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

struct Writer {
  std::string out;
  template <typename T>
  void Pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  template <typename T>
  void Vec(const std::vector<T>& v) {
    Pod<uint64_t>(v.size());
    if (!v.empty()) out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void Str(const std::string& s) {
    Pod<uint64_t>(s.size());
    out += s;
  }
};

struct Reader {
  const std::string& in;
  const std::string& source;
  size_t at = 0;
  void Need(size_t n) {
    if (n > in.size() - at) throw Error(source + ": truncated feature record (need " + std::to_string(n) + " bytes at " + std::to_string(at) + ")");
  }
  template <typename T>
  T Pod() {
    Need(sizeof(T));
    T v;
    std::memcpy(&v, in.data() + at, sizeof(T));
    at += sizeof(T);
    return v;
  }
  template <typename T>
  std::vector<T> Vec() {
    const uint64_t n = Pod<uint64_t>();
    if (n > (in.size() - at) / sizeof(T)) throw Error(source + ": bad vector length in a feature record");
    std::vector<T> v(n);
    if (n) std::memcpy(v.data(), in.data() + at, n * sizeof(T));
    at += n * sizeof(T);
    return v;
  }
  std::string Str() {
    const uint64_t n = Pod<uint64_t>();
    Need(n);
    std::string s = in.substr(at, n);
    at += n;
    return s;
  }
};

template <typename E>
std::vector<int32_t> Ints(const std::vector<E>& v) {
  std::vector<int32_t> out;
  for (E e : v) out.push_back(static_cast<int32_t>(e));
  return out;
}
template <typename E>
std::vector<E> Enums(const std::vector<int32_t>& v) {
  std::vector<E> out;
  for (int32_t e : v) out.push_back(static_cast<E>(e));
  return out;
}

}  // namespace

std::string EncodeFeatures(const features::SceneFeatures& f) {
  Writer w;
  w.Str(f.scenario_id);
  for (int v : {f.current_step, f.history_steps, f.future_steps, f.lane_points, f.num_agents, f.num_lanes, f.edges_per_token})
    w.Pod<int32_t>(v);
  w.Pod<uint64_t>(f.agent_ids.size());
  for (const auto& id : f.agent_ids) w.Str(id);
  w.Vec(Ints(f.agent_types));
  w.Vec(f.agent_poses);
  w.Vec(f.agent_history);
  w.Vec(f.lane_ids);
  w.Vec(Ints(f.lane_types));
  w.Vec(f.lane_poses);
  w.Vec(f.lane_features);
  w.Vec(f.edge_index);
  w.Vec(f.edge_rel);
  w.Vec(f.future);
  w.Vec(f.future_valid);
  w.Vec(f.neighbor_index);
  w.Vec(f.neighbor_mode);
  w.Vec(f.neighbor_side);
  return w.out;
}

features::SceneFeatures DecodeFeatures(const std::string& bytes, const std::string& source) {
  Reader r{bytes, source};
  features::SceneFeatures f;
  f.scenario_id = r.Str();
  f.current_step = r.Pod<int32_t>();
  f.history_steps = r.Pod<int32_t>();
  f.future_steps = r.Pod<int32_t>();
  f.lane_points = r.Pod<int32_t>();
  f.num_agents = r.Pod<int32_t>();
  f.num_lanes = r.Pod<int32_t>();
  f.edges_per_token = r.Pod<int32_t>();
  const uint64_t ids = r.Pod<uint64_t>();
  if (ids > bytes.size()) throw Error(source + ": bad agent count in a feature record");
  for (uint64_t i = 0; i < ids; ++i) f.agent_ids.push_back(r.Str());
  f.agent_types = Enums<ObjectType>(r.Vec<int32_t>());
  f.agent_poses = r.Vec<Pose2>();
  f.agent_history = r.Vec<float>();
  f.lane_ids = r.Vec<int64_t>();
  f.lane_types = Enums<LaneType>(r.Vec<int32_t>());
  f.lane_poses = r.Vec<Pose2>();
  f.lane_features = r.Vec<float>();
  f.edge_index = r.Vec<int>();
  f.edge_rel = r.Vec<float>();
  f.future = r.Vec<float>();
  f.future_valid = r.Vec<uint8_t>();
  f.neighbor_index = r.Vec<int>();
  f.neighbor_mode = r.Vec<int>();
  f.neighbor_side = r.Vec<float>();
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
    offsets = r.Vec<uint64_t>();
    sizes = r.Vec<uint64_t>();
    rare = r.Vec<uint8_t>();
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
