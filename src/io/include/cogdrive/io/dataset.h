// cogdrive/io/dataset.h — one entry point for every scene source: a file or a folder of
// thousands, whatever the format (Argoverse 2, INTERACTION, CogDrive shards).
//
// Example:
//   cogdrive::io::LoadOptions opt;
//   auto summary = cogdrive::io::ForEachScene("data/av2", opt,
//       [](const cogdrive::Scenario& s) { ...; return true; /* false stops */ });
//   for (const auto& p : summary.problems) std::cerr << p.path << ": " << p.message << "\n";
#pragma once

#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

#include "cogdrive/core/scenario.h"
#include "cogdrive/io/av2.h"
#include "cogdrive/io/interaction.h"

namespace cogdrive::io {

enum class SourceKind { kAv2, kInteraction, kShard };  // kShard: *.cdshard (io/shard.h)
const char* ToString(SourceKind kind);

struct SceneSource {
  std::string path;  // the parquet / csv file
  SourceKind kind;
};

// Sources under a path: the path itself when it is a recognised file (or an AV2 scenario
// folder), else every recognised file below it, sorted by path. Throws InputError when the
// path does not exist or holds no recognised file.
std::vector<SceneSource> ListSceneSources(const std::string& path);

struct LoadOptions {
  Av2ReadOptions av2;
  InteractionReadOptions interaction;
  bool strict = false;  // stop at the first bad source (rethrow) instead of skipping it
};

struct LoadProblem {
  std::string path;
  std::string message;
};

struct LoadSummary {
  int num_sources = 0;
  int num_scenes = 0;
  int num_skipped = 0;               // sources that failed and were skipped
  std::vector<LoadProblem> problems;  // one per skipped source
  std::vector<std::string> warnings;
};

// Writes a LoadSummary's warnings, skipped sources and their count to `out`, one line each
// ("warning: ...", "skipped: ...", "N of M sources skipped").
void ReportLoadProblems(const LoadSummary& summary, std::ostream& out);

// Every scene of one source. Throws cogdrive::Error on bad input.
std::vector<Scenario> LoadSource(const SceneSource& source, const LoadOptions& options,
                                 std::vector<std::string>* warnings = nullptr);

// Calls `visit` for every scene under `path`, in source order, skipping (and recording)
// bad sources unless options.strict. `visit` returns false to stop early.
LoadSummary ForEachScene(const std::string& path, const LoadOptions& options,
                         const std::function<bool(const Scenario&)>& visit);

// Convenience: reads one scene (the first of the source); throws when there is none.
Scenario ReadScene(const std::string& path, const LoadOptions& options = {});

}  // namespace cogdrive::io
