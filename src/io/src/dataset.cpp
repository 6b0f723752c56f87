#include "cogdrive/io/dataset.h"

#include <ostream>

#include <algorithm>
#include <filesystem>
#include <set>

#include "cogdrive/core/error.h"
#include "cogdrive/io/shard.h"

namespace cogdrive::io {

namespace fs = std::filesystem;

const char* ToString(SourceKind kind) {
  switch (kind) {
    case SourceKind::kAv2: return "av2";
    case SourceKind::kInteraction: return "interaction";
    case SourceKind::kShard: return "shard";
  }
  return "unknown";
}

namespace {

std::optional<SourceKind> KindOfFile(const fs::path& p) {
  const std::string name = p.filename().string(), ext = p.extension().string();
  if (ext == ".parquet" && name.rfind("scenario_", 0) == 0) return SourceKind::kAv2;
  if (ext == ".csv") return SourceKind::kInteraction;
  if (ext == kShardExtension) return SourceKind::kShard;
  return std::nullopt;
}

}  // namespace

std::vector<SceneSource> ListSceneSources(const std::string& path) {
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (ec || !fs::exists(status)) throw InputError(path, "", "no such file or folder");
  std::vector<SceneSource> sources;
  if (fs::is_regular_file(status)) {
    const auto kind = KindOfFile(path);
    if (!kind && fs::path(path).extension() == ".parquet")  // a scenario under another name
      return {{path, SourceKind::kAv2}};
    if (!kind)
      throw InputError(path, "", "not a recognised scene file (expected an Argoverse 2 "
                                 "scenario_*.parquet, an INTERACTION track .csv or a .cdshard)");
    return {{path, *kind}};
  }
  // Walk the folder, following directory symlinks (datasets are often laid out as folders
  // of links to scenario folders). A link back to a folder above it (a loop) is not entered;
  // a file reached by two paths (two links to one folder) is listed once, under the first
  // path in sorted order.
  struct Pending {
    fs::path dir;
    std::vector<fs::path> ancestors;  // real paths from the root down to dir's parent
  };
  std::vector<Pending> pending = {{fs::path(path), {}}};
  while (!pending.empty()) {
    Pending cur = std::move(pending.back());
    pending.pop_back();
    const fs::path real = fs::canonical(cur.dir, ec);
    if (ec) throw InputError(cur.dir.string(), "", "cannot resolve folder: " + ec.message());
    if (std::find(cur.ancestors.begin(), cur.ancestors.end(), real) != cur.ancestors.end()) continue;  // a loop
    cur.ancestors.push_back(real);
    for (fs::directory_iterator it(cur.dir, fs::directory_options::skip_permission_denied, ec), end; it != end;
         it.increment(ec)) {
      if (ec) break;
      std::error_code entry_ec;
      const fs::file_status st = it->status(entry_ec);  // follows symlinks; a broken link is skipped
      if (entry_ec) continue;
      if (fs::is_directory(st)) {
        pending.push_back({it->path(), cur.ancestors});
      } else if (fs::is_regular_file(st)) {
        if (auto kind = KindOfFile(it->path())) sources.push_back({it->path().string(), *kind});
      }
    }
    if (ec) throw InputError(cur.dir.string(), "", "cannot list folder: " + ec.message());
  }
  std::sort(sources.begin(), sources.end(),
            [](const SceneSource& a, const SceneSource& b) { return a.path < b.path; });
  {
    std::set<fs::path> seen_files;
    std::vector<SceneSource> unique;
    for (auto& s : sources) {
      std::error_code c_ec;
      const fs::path real = fs::canonical(s.path, c_ec);
      if (seen_files.insert(c_ec ? fs::path(s.path) : real).second) unique.push_back(std::move(s));
    }
    sources = std::move(unique);
  }
  if (sources.empty())
    throw InputError(path, "", "no scene files found (scenario_*.parquet, track .csv or .cdshard)");
  return sources;
}

std::vector<Scenario> LoadSource(const SceneSource& source, const LoadOptions& options,
                                 std::vector<std::string>* warnings) {
  switch (source.kind) {
    case SourceKind::kAv2: {
      std::vector<Scenario> scenes;
      scenes.push_back(ReadAv2Scenario(source.path, options.av2));
      return scenes;
    }
    case SourceKind::kInteraction:
      return ReadInteractionTracks(source.path, options.interaction, warnings);
    case SourceKind::kShard:
      return ReadShard(source.path);
  }
  throw Error("unknown source kind");
}

LoadSummary ForEachScene(const std::string& path, const LoadOptions& options,
                         const std::function<bool(const Scenario&)>& visit) {
  LoadSummary summary;
  const auto sources = ListSceneSources(path);
  summary.num_sources = static_cast<int>(sources.size());
  for (const auto& source : sources) {
    std::vector<Scenario> scenes;
    try {
      scenes = LoadSource(source, options, &summary.warnings);
    } catch (const std::exception& e) {  // cogdrive::Error, or e.g. bad_alloc from a bad file
      if (options.strict) throw;
      ++summary.num_skipped;
      summary.problems.push_back({source.path, e.what()});
      continue;
    }
    for (const auto& scene : scenes) {
      ++summary.num_scenes;
      if (!visit(scene)) return summary;
    }
  }
  return summary;
}

Scenario ReadScene(const std::string& path, const LoadOptions& options) {
  const auto sources = ListSceneSources(path);
  auto scenes = LoadSource(sources.front(), options);
  if (scenes.empty()) throw InputError(sources.front().path, "", "no scenes in the file");
  return std::move(scenes.front());
}

void ReportLoadProblems(const LoadSummary& summary, std::ostream& out) {
  for (const auto& w : summary.warnings) out << "warning: " << w << "\n";
  for (const auto& p : summary.problems) out << "skipped: " << p.message << "\n";
  if (summary.num_skipped > 0)
    out << summary.num_skipped << " of " << summary.num_sources << " sources skipped\n";
}

}  // namespace cogdrive::io
