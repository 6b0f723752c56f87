#include "cogdrive/model/config.h"

#include <cmath>
#include <limits>

namespace cogdrive::model {

using nlohmann::json;

ConfigSection::ConfigSection(const json& j, std::string prefix)
    : j_(j.is_null() ? empty_ : j), prefix_(std::move(prefix)) {
  if (!j_.is_object()) throw ConfigError(prefix_.empty() ? "config" : prefix_, "expected a JSON object");
}

bool ConfigSection::Has(const std::string& key) const { return j_.contains(key); }

const json* ConfigSection::find(const std::string& key) {
  used_.insert(key);
  auto it = j_.find(key);
  return it == j_.end() ? nullptr : &*it;
}

void ConfigSection::Get(const std::string& key, double* out) {
  if (const json* v = find(key)) {
    if (!v->is_number()) throw ConfigError(Key(key), "expected a number, got " + v->dump());
    *out = v->get<double>();
  }
}

void ConfigSection::Get(const std::string& key, int64_t* out) {
  if (const json* v = find(key)) {
    if (!v->is_number_integer()) throw ConfigError(Key(key), "expected an integer, got " + v->dump());
    *out = v->get<int64_t>();
  }
}

void ConfigSection::Get(const std::string& key, int* out) {
  int64_t value = *out;
  Get(key, &value);
  if (value < std::numeric_limits<int>::min() || value > std::numeric_limits<int>::max())
    throw ConfigError(Key(key), "integer out of range");
  *out = static_cast<int>(value);
}

void ConfigSection::Get(const std::string& key, bool* out) {
  if (const json* v = find(key)) {
    if (!v->is_boolean()) throw ConfigError(Key(key), "expected true or false, got " + v->dump());
    *out = v->get<bool>();
  }
}

void ConfigSection::Get(const std::string& key, std::string* out) {
  if (const json* v = find(key)) {
    if (!v->is_string()) throw ConfigError(Key(key), "expected a string, got " + v->dump());
    *out = v->get<std::string>();
  }
}

const json& ConfigSection::Raw(const std::string& key) {
  static const json kNull;
  const json* v = find(key);
  return v ? *v : kNull;
}

const json& ConfigSection::Child(const std::string& key) { return Raw(key); }

void ConfigSection::Finish() const {
  for (auto it = j_.begin(); it != j_.end(); ++it)
    if (!used_.count(it.key())) throw ConfigError(Key(it.key()), "unknown key");
}

void ThrowInvalid(const std::string& prefix, const std::string& why) {
  const auto colon = why.find(": ");
  if (colon == std::string::npos) throw ConfigError(prefix, why);
  throw ConfigError(prefix + "." + why.substr(0, colon), why.substr(colon + 2));
}

ModelConfig ParseModelConfig(const json& config) {
  ModelConfig mc;
  ConfigSection root(config, "");
  // features
  {
    ConfigSection s(root.Child("features"), "features");
    auto& f = mc.features;
    s.Get("history_steps", &f.history_steps);
    s.Get("future_steps", &f.future_steps);
    s.Get("agent_radius_m", &f.agent_radius_m);
    s.Get("max_agents", &f.max_agents);
    s.Get("lane_radius_m", &f.lane_radius_m);
    s.Get("max_lanes", &f.max_lanes);
    s.Get("lane_segment_length_m", &f.lane_segment_length_m);
    s.Get("lane_points", &f.lane_points);
    s.Get("num_neighbors", &f.num_neighbors);
    s.Get("route_lane_neighbors", &f.route_lane_neighbors);
    s.Get("route_reach_s", &f.route_reach_s);
    s.Get("route_reach_min_m", &f.route_reach_min_m);
    {
      ConfigSection i(s.Child("interaction"), "features.interaction");
      i.Get("threshold_rad", &f.interaction.threshold_rad);
      i.Get("num_neighbors", &f.interaction.num_neighbors);
      i.Get("max_neighbor_distance_m", &f.interaction.max_neighbor_distance_m);
      i.Finish();
    }
    s.Finish();
    std::string why;
    if (!f.IsValid(&why)) ThrowInvalid("features", why);
  }
  // model
  {
    ConfigSection s(root.Child("model"), "model");
    std::string type = "cogdrive";
    s.Get("type", &type);
    if (type != "cogdrive") throw ConfigError("model.type", "unknown model type '" + type + "' (known: cogdrive)");
    auto& n = mc.net;
    n.future_steps(mc.features.future_steps);
    int64_t v;
    double d;
    v = n.hidden(); s.Get("hidden", &v); n.hidden(v);
    v = n.heads(); s.Get("heads", &v); n.heads(v);
    v = n.encoder_layers(); s.Get("encoder_layers", &v); n.encoder_layers(v);
    v = n.decoder_layers(); s.Get("decoder_layers", &v); n.decoder_layers(v);
    v = n.modes(); s.Get("modes", &v); n.modes(v);
    v = n.future_steps(); s.Get("future_steps", &v); n.future_steps(v);
    d = n.dropout(); s.Get("dropout", &d); n.dropout(d);
    d = n.position_scale_m(); s.Get("position_scale_m", &d); n.position_scale_m(d);
    d = n.speed_scale_mps(); s.Get("speed_scale_mps", &d); n.speed_scale_mps(d);
    d = n.distance_scale_m(); s.Get("distance_scale_m", &d); n.distance_scale_m(d);
    std::string str = n.history_encoder(); s.Get("history_encoder", &str); n.history_encoder(str);
    bool flag = n.cv_residual(); s.Get("cv_residual", &flag); n.cv_residual(flag);
    flag = n.modality_queries(); s.Get("modality_queries", &flag); n.modality_queries(flag);
    str = n.mode_score(); s.Get("mode_score", &str); n.mode_score(str);
    flag = n.agent_scores(); s.Get("agent_scores", &flag); n.agent_scores(flag);
    str = n.output_distribution(); s.Get("output_distribution", &str); n.output_distribution(str);
    n.history_steps(mc.features.history_steps);
    s.Finish();
    std::string why;
    if (!n.IsValid(&why)) ThrowInvalid("model", why);
    if (n.future_steps() != mc.features.future_steps)
      throw ConfigError("model.future_steps", "must equal features.future_steps (" +
                                                  std::to_string(mc.features.future_steps) + ")");
  }
  // loss
  {
    ConfigSection s(root.Child("loss"), "loss");
    auto& l = mc.loss;
    l.mode_threshold_rad(mc.features.interaction.threshold_rad);
    l.position_scale_m(mc.net.position_scale_m());
    l.nll(mc.net.output_distribution());
    double d;
    d = l.cls_weight(); s.Get("cls_weight", &d); l.cls_weight(d);
    d = l.mode_weight(); s.Get("mode_weight", &d); l.mode_weight(d);
    d = l.margin(); s.Get("margin", &d); l.margin(d);
    d = l.cls_ce_weight(); s.Get("cls_ce_weight", &d); l.cls_ce_weight(d);
    std::string hinge = l.cls_hinge(); s.Get("cls_hinge", &hinge); l.cls_hinge(hinge);
    d = l.nll_weight(); s.Get("nll_weight", &d); l.nll_weight(d);
    d = l.yaw_weight(); s.Get("yaw_weight", &d); l.yaw_weight(d);
    d = l.mode_threshold_rad(); s.Get("mode_threshold_rad", &d); l.mode_threshold_rad(d);
    d = l.mode_temperature_rad(); s.Get("mode_temperature_rad", &d); l.mode_temperature_rad(d);
    d = l.position_scale_m(); s.Get("position_scale_m", &d); l.position_scale_m(d);
    d = l.focal_weight(); s.Get("focal_weight", &d); l.focal_weight(d);
    d = l.winner_others_weight(); s.Get("winner_others_weight", &d); l.winner_others_weight(d);
    std::string own = l.others_winner(); s.Get("others_winner", &own); l.others_winner(own);
    d = l.agent_cls_weight(); s.Get("agent_cls_weight", &d); l.agent_cls_weight(d);
    s.Finish();
    std::string why;
    if (!l.IsValid(&why)) ThrowInvalid("loss", why);
  }
  return mc;
}

nlohmann::ordered_json ToJson(const ModelConfig& c) {
  nlohmann::ordered_json j;
  const auto& f = c.features;
  auto& jf = j["features"];
  jf["history_steps"] = f.history_steps;
  jf["future_steps"] = f.future_steps;
  jf["agent_radius_m"] = f.agent_radius_m;
  jf["max_agents"] = f.max_agents;
  jf["lane_radius_m"] = f.lane_radius_m;
  jf["max_lanes"] = f.max_lanes;
  jf["lane_segment_length_m"] = f.lane_segment_length_m;
  jf["lane_points"] = f.lane_points;
  jf["num_neighbors"] = f.num_neighbors;
  jf["route_lane_neighbors"] = f.route_lane_neighbors;
  jf["route_reach_s"] = f.route_reach_s;
  jf["route_reach_min_m"] = f.route_reach_min_m;
  jf["interaction"]["threshold_rad"] = f.interaction.threshold_rad;
  jf["interaction"]["num_neighbors"] = f.interaction.num_neighbors;
  if (std::isfinite(f.interaction.max_neighbor_distance_m))
    jf["interaction"]["max_neighbor_distance_m"] = f.interaction.max_neighbor_distance_m;
  const auto& n = c.net;
  auto& jm = j["model"];
  jm["type"] = "cogdrive";
  jm["hidden"] = n.hidden();
  jm["heads"] = n.heads();
  jm["encoder_layers"] = n.encoder_layers();
  jm["decoder_layers"] = n.decoder_layers();
  jm["modes"] = n.modes();
  jm["future_steps"] = n.future_steps();
  jm["dropout"] = n.dropout();
  jm["position_scale_m"] = n.position_scale_m();
  jm["speed_scale_mps"] = n.speed_scale_mps();
  jm["distance_scale_m"] = n.distance_scale_m();
  jm["history_encoder"] = n.history_encoder();
  jm["cv_residual"] = n.cv_residual();
  jm["modality_queries"] = n.modality_queries();
  jm["mode_score"] = n.mode_score();
  jm["agent_scores"] = n.agent_scores();
  jm["output_distribution"] = n.output_distribution();
  const auto& l = c.loss;
  auto& jl = j["loss"];
  jl["cls_weight"] = l.cls_weight();
  jl["mode_weight"] = l.mode_weight();
  jl["margin"] = l.margin();
  jl["cls_ce_weight"] = l.cls_ce_weight();
  jl["cls_hinge"] = l.cls_hinge();
  jl["nll_weight"] = l.nll_weight();
  jl["yaw_weight"] = l.yaw_weight();
  jl["mode_threshold_rad"] = l.mode_threshold_rad();
  jl["mode_temperature_rad"] = l.mode_temperature_rad();
  jl["position_scale_m"] = l.position_scale_m();
  jl["focal_weight"] = l.focal_weight();
  jl["winner_others_weight"] = l.winner_others_weight();
  jl["others_winner"] = l.others_winner();
  jl["agent_cls_weight"] = l.agent_cls_weight();
  return j;
}

}  // namespace cogdrive::model
