// The configuration side of a batch: target speeds by scene, the variants, the resolved
// config.json.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/sim/batch.h"

namespace cogdrive::sim {
namespace {

using OrderedJson = nlohmann::ordered_json;

// j[a][b]... = value for the dotted name "a.b...".
void SetDotted(OrderedJson* j, const std::string& name, OrderedJson value) {
  OrderedJson* at = j;
  size_t begin = 0;
  for (size_t dot; (dot = name.find('.', begin)) != std::string::npos; begin = dot + 1)
    at = &(*at)[name.substr(begin, dot - begin)];
  (*at)[name.substr(begin)] = std::move(value);
}

// An options struct's fields (ForEachField) as a JSON object, nested at the dots.
template <class Options>
OrderedJson FieldsJson(const Options& o) {
  OrderedJson j = OrderedJson::object();
  o.ForEachField([&](const char* name, const auto& v) {
    using T = std::decay_t<decltype(v)>;
    if constexpr (std::is_same_v<T, planner::QpBackendType>)
      SetDotted(&j, name, v == planner::QpBackendType::kIpopt ? "ipopt" : "tree");
    else
      SetDotted(&j, name, v);
  });
  return j;
}

// Every leaf of an object by its dotted name.
using Leaves = std::map<std::string, const nlohmann::json*>;
void Flatten(const nlohmann::json& j, const std::string& prefix, Leaves* out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string name = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it->is_object()) Flatten(*it, name, out);
    else (*out)[name] = &*it;
  }
}

// Sets the fields of `o` that `leaves` names (key: `section.name`, for the errors); removes
// them from `leaves`.
template <class Options>
void ApplyFields(Leaves* leaves, const std::string& file, const std::string& section, Options* o) {
  o->ForEachField([&](const char* name, auto& field) {
    const auto it = leaves->find(name);
    if (it == leaves->end()) return;
    const nlohmann::json& v = *it->second;
    const std::string key = section.empty() ? std::string(name) : section + "." + name;
    auto wrong = [&](const char* expected) {
      return ConfigError(file, key + ": expected " + expected + ", got " + v.dump());
    };
    using T = std::decay_t<decltype(field)>;
    if constexpr (std::is_same_v<T, bool>) {
      if (!v.is_boolean()) throw wrong("true or false");
      field = v.get<bool>();
    } else if constexpr (std::is_same_v<T, int>) {
      if (!v.is_number_integer() || v.get<int64_t>() < INT32_MIN || v.get<int64_t>() > INT32_MAX)
        throw wrong("an integer");
      field = static_cast<int>(v.get<int64_t>());
    } else if constexpr (std::is_same_v<T, double>) {
      if (!v.is_number()) throw wrong("a number");
      field = v.get<double>();
    } else if constexpr (std::is_same_v<T, planner::QpBackendType>) {
      if (v == "tree") field = planner::QpBackendType::kTree;
      else if (v == "ipopt") field = planner::QpBackendType::kIpopt;
      else throw wrong("\"tree\" or \"ipopt\"");
    }
    leaves->erase(it);
  });
}

// The config object in `text`, from `origin` (a file's path).
nlohmann::json ParseConfigObject(const std::string& text, const std::string& origin) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(origin, "", std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object()) throw InputError(origin, "", "expected a JSON object, got " + std::string(j.type_name()));
  return j;
}

nlohmann::json ReadConfigObject(const std::string& path) { return ParseConfigObject(ReadFileText(path), path); }

// A section's fields (`what`: "planner option (planner.h PlannerOptions)"); an unknown one
// is an error.
template <class Options>
void ApplySection(const nlohmann::json& section, const std::string& path, const std::string& name,
                  const std::string& what, Options* o) {
  if (!section.is_object()) throw ConfigError(path, name + ": expected an object of " + what + "s");
  Leaves leaves;
  Flatten(section, "", &leaves);
  ApplyFields(&leaves, path, name, o);
  if (!leaves.empty()) throw ConfigError(path, name + "." + leaves.begin()->first + ": no such " + what);
}

void ApplyPlannerSection(const nlohmann::json& section, const std::string& path, planner::PlannerOptions* o) {
  ApplySection(section, path, "planner", "planner option (planner.h PlannerOptions)", o);
  std::string why;
  if (!o->IsValid(&why)) throw ConfigError(path, "planner: " + why);
}

}  // namespace

void ApplyPlannerConfigFile(const std::string& path, planner::PlannerOptions* options) {
  const nlohmann::json j = ReadConfigObject(path);
  for (auto it = j.begin(); it != j.end(); ++it)
    if (it.key() != "planner") throw ConfigError(path, it.key() + ": only a \"planner\" section is read here");
  if (j.contains("planner")) ApplyPlannerSection(j["planner"], path, options);
}

void ApplyConfigFile(const std::string& path, SimOptions* options) {
  ApplyConfigText(ReadFileText(path), path, options);
}

void ApplyConfigText(const std::string& json_text, const std::string& origin, SimOptions* options) {
  const nlohmann::json j = ParseConfigObject(json_text, origin);
  Leaves top;
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (it.key() == "planner") {
      ApplyPlannerSection(*it, origin, &options->planner);
    } else if (it.key() == "idm") {
      ApplySection(*it, origin, "idm", "IDM option (sim/agents.h)", &options->idm);
    } else if (it->is_object()) {
      Flatten(*it, it.key(), &top);
    } else {
      top[it.key()] = &*it;
    }
  }
  ApplyFields(&top, origin, "", options);
  if (!top.empty())
    throw ConfigError(origin, top.begin()->first + ": not an option a config file sets (planner, idm, start_s, "
                            "duration_s, scene.*; the rest are flags)");
  std::string why;
  if (!options->IsValid(&why)) throw ConfigError(origin, why);
}

double TargetSpeedFor(const std::string& spec, const std::string& scenario_id) {
  if (spec.empty()) return -1.0;
  auto parse = [&](const std::string& text) {
    size_t used = 0;
    double v = -1;
    try {
      v = std::stod(text, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != text.size() || !(v >= 0) || !std::isfinite(v))
      throw ConfigError("--target-speed", "expected a speed >= 0 in m/s, got '" + text + "' in '" + spec + "'");
    return v;
  };
  if (spec.find('=') == std::string::npos) return parse(spec);
  double fallback = -1.0;
  size_t begin = 0;
  while (begin <= spec.size()) {
    const size_t end = std::min(spec.find(',', begin), spec.size());
    const std::string item = spec.substr(begin, end - begin);
    const size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0)
      throw ConfigError("--target-speed", "expected PREFIX=V entries separated by commas, got '" + item + "'");
    const std::string prefix = item.substr(0, eq);
    const double v = parse(item.substr(eq + 1));
    if (prefix == "*") fallback = v;
    else if (scenario_id.rfind(prefix, 0) == 0) return v;
    begin = end + 1;
  }
  return fallback;
}

std::vector<NamedVariant> SelectVariants(bool compare, const std::string& main_predictor,
                                         const std::vector<std::string>& predictors,
                                         const std::vector<std::string>& planners) {
  std::vector<NamedVariant> variants;
  if (compare) {
    variants.push_back({main_predictor, PlannerVariant::kTree});
    variants.push_back({main_predictor == "lane-following" ? "constant-velocity" : "lane-following",
                        PlannerVariant::kTree});
    variants.push_back({main_predictor, PlannerVariant::kSingleMode});
    return variants;
  }
  std::vector<std::string> names = predictors;
  if (names.empty()) names.push_back(main_predictor);
  std::vector<std::string> kinds = planners;
  if (kinds.empty()) kinds.push_back("tree");
  for (const auto& pr : names)
    for (const auto& pl : kinds) variants.push_back({pr, ParsePlannerVariant(pl)});
  return variants;
}

std::string BatchConfigJson(const BatchOptions& batch, const std::vector<NamedVariant>& variants,
                            const std::string& target_speed, const std::string& route_source,
                            const std::string& agents) {
  const SimOptions& s = batch.sim;
  const planner::PlannerOptions& p = s.planner;
  nlohmann::ordered_json j;
  j["paths"] = batch.paths;
  j["ego"] = s.ego_id;
  if (target_speed.empty()) {  // the rule planner::TargetSpeed applies, with this run's scene.* bounds
    char rule[200];
    std::snprintf(rule, sizeof(rule),
                  "auto (logged speed clamped to [%g m/s, the lane's limit], or to [%g, %g] m/s where the map has none)",
                  s.scene.min_auto_speed_mps, s.scene.default_speed_mps, s.scene.max_auto_speed_mps);
    j["target_speed"] = rule;
  } else {
    j["target_speed"] = target_speed;
  }
  j["route"] = s.route;
  j["route_source"] = route_source;
  j["agents"] = agents;
  j["idm"] = FieldsJson(s.idm);
  s.sumo.ForEachField([&](const char* name, const auto& value) { j["sumo"][name] = value; });
  j.update(FieldsJson(s));  // start_s, duration_s, "scene": {...}
  nlohmann::ordered_json v = nlohmann::ordered_json::array();
  for (const auto& x : variants) v.push_back({{"predictor", x.predictor}, {"planner", ToString(x.planner)}});
  j["variants"] = v;
  j["budget"] = BudgetDescription(p);
  j["planner"] = FieldsJson(p);  // every planner option (planner.h ForEachField)
  j["plant_limits"] = FieldsJson(s.plant_limits);
  return j.dump(2) + "\n";
}

}  // namespace cogdrive::sim
