// src/sim/test/sim_scenes.h — constructed scenes shared by the closed-loop tests.
#pragma once

#include <cmath>
#include <memory>
#include <string>

#include "cogdrive/core/scenario.h"
#include "cogdrive/map/map.h"

namespace cogdrive::sim {

// A straight two-way road along +x: one lane (id 1) with centreline y = 0, 4 m wide, from
// x = -100 to 300; one crossing lane (id 2) along +y at x = 30.
inline std::shared_ptr<Map> StraightRoadMap() {
  auto map = std::make_shared<Map>();
  LaneSegment lane;
  lane.id = 1;
  for (double x = -100; x <= 300; x += 10) {
    lane.centerline.push_back({x, 0.0});
    lane.left_boundary.push_back({x, 2.0});
    lane.right_boundary.push_back({x, -2.0});
  }
  map->lane_segments.push_back(lane);
  LaneSegment cross;
  cross.id = 2;
  for (double y = -60; y <= 60; y += 10) {
    cross.centerline.push_back({30.0, y});
    cross.left_boundary.push_back({28.0, y});
    cross.right_boundary.push_back({32.0, y});
  }
  map->lane_segments.push_back(cross);
  return map;
}

inline Track StraightTrack(const std::string& id, int steps, double x0, double y0, double heading, double speed,
                    double dt) {
  Track t;
  t.id = id;
  t.type = ObjectType::kVehicle;
  t.length_m = 4.5;
  t.width_m = 2.0;
  for (int k = 0; k < steps; ++k) {
    AgentState s;
    s.valid = true;
    s.x = x0 + speed * k * dt * std::cos(heading);
    s.y = y0 + speed * k * dt * std::sin(heading);
    s.heading = heading;
    s.vx = speed * std::cos(heading);
    s.vy = speed * std::sin(heading);
    t.states.push_back(s);
  }
  return t;
}

inline Scenario BaseScene(int steps) {
  Scenario s;
  s.id = "constructed";
  s.source = "test";
  s.dt_s = 0.1;
  s.num_timesteps = steps;
  s.num_observed = steps;
  for (int k = 0; k < steps; ++k) s.timestamps_ns.push_back(k * 100000000LL);
  s.map = StraightRoadMap();
  return s;
}

}  // namespace cogdrive::sim
