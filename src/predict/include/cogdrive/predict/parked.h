// cogdrive/predict/parked.h — parked vehicles stay parked: a predictor's forecast of a car
// that stood through its whole observed history beside the lanes (not in one) is replaced by
// that car standing. A car queued in a lane stands on its lane's centre and keeps its
// forecast; a parked one stands beside the kerb, and a learned model trained mostly on moving
// and queued cars gives it moving modes (on the four real AV2 scenes in ../shared/data at
// 4 s, the shipped model puts 0.02-0.59 of each of the 34 parked cars' probability on modes
// that leave its place, and none of them moves more than 0.8 m in its logged future).
// Parked cars do pull out, though (6 of the 46 tracks this rule kept standing in the real
// closed-loop runs moved later): a track is released the cycle it moves, and a pull-out is
// seen once it has moved max_motion_m or reached max_speed_mps (docs/PLANNER.md *Parked cars
// stay parked*).
//
// A track is parked at the request's current step when all of these hold:
//   - its type is a vehicle (not a bus: buses stand at stops, then leave);
//   - it is valid at the current step, and at every step of the last min_observed_s before;
//   - at every valid observed step its speed is at most max_speed_mps, and its positions
//     stay within max_motion_m of the current one;
//   - its centre is farther than min_lane_offset_m from the centreline of every vehicle or
//     bus lane of the map (a scene without a map has no parked cars);
//   - it is not the planning ego (PredictionRequest::ego_id).
// Every mode of a parked track becomes its current pose (position, heading) at every step,
// with the covariances of its mode that ends nearest that pose (the predictor's own
// uncertainty of it standing). The mode probabilities stay, so the joint modes stay joint.
//
// Frames and units as the forecast's (cogdrive/core/forecast.h): map frame, metres, seconds.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "cogdrive/predict/predictor.h"

namespace cogdrive {
class LaneGraph;  // cogdrive/map/lane_graph.h
}

namespace cogdrive::predict {

// The rule's thresholds; `enabled` switches the wrapper (WithParkedVehicles, eval's
// --keep-parked) only: KeepParked always applies the rule (the closed loop's switch is
// sim::SimOptions::keep_parked).
struct ParkedOptions {
  bool enabled = false;
  double min_observed_s = 3.0;     // s of history the track must be seen standing
  double max_speed_mps = 0.5;      // m/s, at every observed step
  double max_motion_m = 0.5;       // m from the current position, over the observed steps
  double min_lane_offset_m = 1.0;  // m from every vehicle / bus lane centreline
  // False with *why naming the field when out of range (all finite and > 0).
  bool IsValid(std::string* why) const;
};

// Whether `track` is parked at the request's current step (the rule above; `graph` indexes
// the request's map).
bool IsParked(const Track& track, const PredictionRequest& request, const ParkedOptions& options,
              const LaneGraph& graph);

// Makes the parked agents of *forecast stand (see above) and returns their ids, in the
// forecast's order. A request without a scenario or map: nothing changes.
std::vector<std::string> KeepParked(const PredictionRequest& request, const ParkedOptions& options,
                                    const LaneGraph& graph, JointForecast* forecast);

// `base` with parked vehicles kept parked. Name(): base's name + "+parked". Returns base as
// it is when options are disabled. Throws ConfigError("--keep-parked", ...) on invalid options.
std::unique_ptr<Predictor> WithParkedVehicles(std::unique_ptr<Predictor> base, const ParkedOptions& options);

}  // namespace cogdrive::predict
