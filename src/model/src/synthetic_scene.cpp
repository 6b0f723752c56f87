#include "cogdrive/model/synthetic_scene.h"

#include <cmath>
#include <memory>
#include <random>
#include <string>

#include "cogdrive/map/map.h"

namespace cogdrive::model {

Scenario SyntheticScene(int agents, int lanes, uint32_t seed, int history_steps, int future_steps) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> pos(-50, 50), speed(5, 15), ang(-kPi, kPi), r(0, 70);
  Scenario s;
  s.id = "synthetic";
  s.num_timesteps = history_steps + future_steps;
  s.num_observed = history_steps;
  const int now = history_steps - 1;
  for (int a = 0; a < agents; ++a) {
    Track t;
    t.id = "a" + std::to_string(a);
    t.type = ObjectType::kVehicle;
    const double x0 = a == 0 ? 0 : pos(rng), y0 = a == 0 ? 0 : pos(rng), v = speed(rng), h = ang(rng);
    for (int k = 0; k < s.num_timesteps; ++k) {
      AgentState st;
      st.valid = true;
      st.x = x0 + std::cos(h) * v * 0.1 * (k - now);
      st.y = y0 + std::sin(h) * v * 0.1 * (k - now);
      st.heading = h;
      st.vx = v * std::cos(h);
      st.vy = v * std::sin(h);
      t.states.push_back(st);
    }
    s.tracks.push_back(std::move(t));
  }
  s.focal_track_id = "a0";
  auto map = std::make_shared<Map>();
  for (int l = 0; l < lanes; ++l) {
    LaneSegment lane;
    lane.id = l;
    const double rr = r(rng), a = ang(rng), h = ang(rng);
    const Vec2 c{rr * std::cos(a), rr * std::sin(a)};
    lane.centerline = {c - 7.4 * Vec2{std::cos(h), std::sin(h)}, c + 7.4 * Vec2{std::cos(h), std::sin(h)}};
    map->lane_segments.push_back(std::move(lane));
  }
  s.map = map;
  return s;
}

}  // namespace cogdrive::model
