#include "cogdrive/predict/parked.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "cogdrive/core/error.h"
#include "cogdrive/map/lane_graph.h"

namespace cogdrive::predict {

bool ParkedOptions::IsValid(std::string* why) const {
  const std::pair<const char*, double> fields[] = {{"min_observed_s", min_observed_s},
                                                   {"max_speed_mps", max_speed_mps},
                                                   {"max_motion_m", max_motion_m},
                                                   {"min_lane_offset_m", min_lane_offset_m}};
  for (const auto& [name, value] : fields)
    if (!(std::isfinite(value) && value > 0)) {
      *why = std::string(name) + ": must be finite and > 0";
      return false;
    }
  return true;
}

namespace {

// Whether p is within `radius` of a vehicle or bus lane's centreline.
bool NearDrivingLane(const LaneGraph& graph, Vec2 p, double radius) {
  for (const LaneMatch& m : graph.NearestLanes(p, radius)) {
    const LaneType type = graph.map().lane_segments[m.lane_index].lane_type;
    if (type == LaneType::kVehicle || type == LaneType::kBus) return true;
  }
  return false;
}

class ParkedPredictor : public Predictor {
 public:
  ParkedPredictor(std::unique_ptr<Predictor> base, ParkedOptions options)
      : base_(std::move(base)), options_(options) {}
  std::string Name() const override { return base_->Name() + "+parked"; }
  int MaxHorizonSteps() const override { return base_->MaxHorizonSteps(); }
  std::string TimingMismatch(const Scenario& scenario) const override { return base_->TimingMismatch(scenario); }
  JointForecast Predict(const PredictionRequest& request) override {
    JointForecast forecast = base_->Predict(request);
    if (forecast.agents.empty() || request.scenario == nullptr || !request.scenario->map) return forecast;
    if (!graph_ || map_ != request.scenario->map) {  // the map's lane index, kept while the map is
      graph_ = std::make_unique<LaneGraph>(request.scenario->map);
      map_ = request.scenario->map;
    }
    KeepParked(request, options_, *graph_, &forecast);
    return forecast;
  }

 private:
  std::unique_ptr<Predictor> base_;
  ParkedOptions options_;
  std::shared_ptr<const Map> map_;
  std::unique_ptr<LaneGraph> graph_;
};

}  // namespace

bool IsParked(const Track& track, const PredictionRequest& request, const ParkedOptions& o,
              const LaneGraph& graph) {
  const int step = request.current_step;
  if (track.id == request.ego_id || track.type != ObjectType::kVehicle || !track.ValidAt(step)) return false;
  const int window = static_cast<int>(std::ceil(o.min_observed_s / request.scenario->dt_s - 1e-9));
  if (step - window < 0) return false;
  const AgentState& now = track.states[step];
  if (!std::isfinite(now.heading)) return false;
  for (int t = 0; t <= step; ++t) {
    const AgentState& s = track.states[t];
    if (!s.valid) {
      if (t >= step - window) return false;  // seen standing at every step of the window
      continue;
    }
    // Written so that a non-finite speed or position is never taken for standing.
    if (!(std::hypot(s.vx, s.vy) <= o.max_speed_mps)) return false;
    if (!(std::hypot(s.x - now.x, s.y - now.y) <= o.max_motion_m)) return false;
  }
  return !NearDrivingLane(graph, now.position(), o.min_lane_offset_m);
}

std::vector<std::string> KeepParked(const PredictionRequest& request, const ParkedOptions& options,
                                    const LaneGraph& graph, JointForecast* forecast) {
  std::vector<std::string> kept;
  if (request.scenario == nullptr || !request.scenario->map) return kept;
  const Scenario& scene = *request.scenario;
  for (AgentForecastTrack& agent : forecast->agents) {
    const Track* track = scene.FindTrack(agent.id);
    if (agent.modes.empty() || track == nullptr || !IsParked(*track, request, options, graph)) continue;
    const AgentState& now = track->states[request.current_step];
    // The predictor's own uncertainty of the car standing: its mode ending nearest the pose.
    size_t nearest = 0;
    double best = std::numeric_limits<double>::infinity();
    for (size_t k = 0; k < agent.modes.size(); ++k) {
      if (agent.modes[k].empty()) continue;
      const ForecastState& end = agent.modes[k].back();
      const double d = std::hypot(end.x - now.x, end.y - now.y);
      if (d < best) best = d, nearest = k;
    }
    const std::vector<ForecastState> standing_cov = agent.modes[nearest];
    for (auto& mode : agent.modes)
      for (size_t t = 0; t < mode.size(); ++t) {
        ForecastState& s = mode[t];
        s.x = now.x;
        s.y = now.y;
        s.heading = now.heading;
        if (t < standing_cov.size()) {
          s.cov_xx = standing_cov[t].cov_xx;
          s.cov_xy = standing_cov[t].cov_xy;
          s.cov_yy = standing_cov[t].cov_yy;
        }
      }
    kept.push_back(agent.id);
  }
  return kept;
}

std::unique_ptr<Predictor> WithParkedVehicles(std::unique_ptr<Predictor> base, const ParkedOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw ConfigError("--keep-parked", why);
  COGDRIVE_CHECK(base != nullptr, "WithParkedVehicles needs a predictor");
  if (!options.enabled) return base;
  return std::make_unique<ParkedPredictor>(std::move(base), options);
}

}  // namespace cogdrive::predict
