#include "cogdrive/generate/scene_origin.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/io/shard.h"
#include "selection.h"

namespace cogdrive::generate {

namespace {

// `over`'s members replace those of *base, objects member by member (not merge_patch: a null
// value is a value here, infinity).
void Overlay(const nlohmann::json& over, nlohmann::json* base) {
  if (!over.is_object() || !base->is_object()) {
    *base = over;
    return;
  }
  for (auto it = over.begin(); it != over.end(); ++it) Overlay(it.value(), &(*base)[it.key()]);
}

}  // namespace

SceneOrigin GeneratedSceneOrigin(const Scenario& scene, const std::string& config_path) {
  const std::string what = "scene " + scene.id;
  std::string missing;
  for (const char* tag : {"seed", "task", "layout"})
    if (!scene.tags.count(tag)) missing += std::string(missing.empty() ? "" : ", ") + tag;
  if (!missing.empty())
    throw InputError(scene.source_path, what,
                     "not a generated scene: no tag " + missing +
                         " (SUMO co-simulation needs a scene made by `cogdrive generate`)");
  SceneOrigin origin;
  origin.config_path = config_path;
  if (origin.config_path.empty()) {
    const std::filesystem::path shard(io::SourceFileOf(scene.source_path));
    origin.config_path = (shard.parent_path() / "generate_config.json").string();
  }
  if (!std::filesystem::exists(origin.config_path))
    throw InputError(origin.config_path, what,
                     "missing: the generating run's options are needed to rebuild its simulation");
  nlohmann::json file;
  try {
    file = nlohmann::json::parse(ReadFileText(origin.config_path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(origin.config_path, "", std::string("not JSON: ") + e.what());
  }
  // Older runs' files lack some fields: today's defaults, then the file's values.
  nlohmann::json merged = nlohmann::json::parse(RunConfigJson(GenerateOptions{}).dump());
  file.erase("histogram");
  Overlay(file, &merged);
  ReadRunConfig(merged, origin.config_path, "", &origin.options);

  const auto integer = [&](const char* tag) {
    const std::string& v = scene.tags.at(tag);
    char* end = nullptr;
    const unsigned long long n = std::strtoull(v.c_str(), &end, 10);
    if (v.empty() || *end != '\0')
      throw InputError(scene.source_path, what + " tag " + tag,
                       "expected an integer, got '" + v + "'");
    return n;
  };
  if (integer("seed") != origin.options.seed)
    throw InputError(origin.config_path, what,
                     "seed " + std::to_string(origin.options.seed) +
                         " differs from the scene's tag " + scene.tags.at("seed") +
                         ": the file belongs to another run");
  origin.task_index = static_cast<int>(integer("task"));
  const LayoutKind layout =
      origin.options.layouts[origin.task_index % origin.options.layouts.size()];
  if (scene.tags.at("layout") != ToString(layout))
    throw InputError(origin.config_path, what,
                     std::string("task ") + scene.tags.at("task") + " is a " + ToString(layout) +
                         " task in this run, the scene's layout tag says " +
                         scene.tags.at("layout"));
  if (scene.timestamps_ns.empty() || scene.timestamps_ns[0] % 100000000 != 0)
    throw InputError(scene.source_path, what + " timestamps",
                     "expected SUMO times on the 0.1 s grid");
  origin.first_step = static_cast<int>(scene.timestamps_ns[0] / 100000000);
  return origin;
}

}  // namespace cogdrive::generate
