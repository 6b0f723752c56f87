#include "cogdrive/planner/testing/scenes.h"

#include <algorithm>
#include <cmath>

#include "cogdrive/map/polyline.h"

namespace cogdrive::planner {

Corridor StraightCorridor(double x_begin, double x_end, double lane_width_m) {
  Corridor c;
  const double h = 0.5 * lane_width_m;
  c.centerline = {{x_begin, 0.0}, {x_end, 0.0}};
  c.left_boundary = {{x_begin, h}, {x_end, h}};
  c.right_boundary = {{x_begin, -h}, {x_end, -h}};
  return c;
}

std::vector<ForecastState> AgentAlongPath(const Polyline& path, double s0, double v0,
                                           double accel, double v_max, int num_steps, double dt,
                                           double time_offset_s, double sigma0,
                                           double sigma_rate) {
  std::vector<ForecastState> out;
  out.reserve(num_steps);
  // Integrate the speed profile finely from t = 0 to the offset + horizon.
  double s = s0, v = std::clamp(v0, 0.0, v_max), t = 0.0;
  const double h = 0.01;
  for (int step = 0; step < num_steps; ++step) {
    const double target = time_offset_s + (step + 1) * dt;
    while (t < target - 1e-12) {
      const double dh = std::min(h, target - t);
      const double vn = std::clamp(v + accel * dh, 0.0, v_max);
      s += 0.5 * (v + vn) * dh;
      v = vn;
      t += dh;
    }
    ForecastState p;
    const Vec2 q = Interpolate(path, s);
    p.x = q.x;
    p.y = q.y;
    p.heading = HeadingAt(path, s);
    const double sigma = sigma0 + sigma_rate * (step + 1) * dt;
    p.cov_xx = p.cov_yy = sigma * sigma;
    out.push_back(p);
  }
  return out;
}

namespace {

EgoState Ego(double v) {
  EgoState e;
  e.v = v;
  return e;
}

}  // namespace

PlanningProblem CrossingScene(int num_steps, double time_offset_s) {
  PlanningProblem p;
  p.ego = Ego(10.0);
  p.corridor = StraightCorridor(-10.0, 150.0);
  p.desired_speed_mps = 10.0;
  p.forecast.dt_s = 0.1;
  p.forecast.mode_probabilities = {0.5, 0.5};
  AgentForecastTrack a;
  a.id = "crossing";
  a.length_m = 4.6;
  a.width_m = 1.9;
  const Polyline path = {{30.0, -25.0}, {30.0, 40.0}};
  // Yield: 8 m/s braking at 3.5 m/s^2 stops after ~9.1 m, at y ~ -15.9 (off the road).
  a.modes.push_back(AgentAlongPath(path, 0.0, 8.0, -3.5, 15.0, num_steps, 0.1, time_offset_s));
  a.modes.push_back(AgentAlongPath(path, 0.0, 8.0, 0.0, 15.0, num_steps, 0.1, time_offset_s));
  p.forecast.agents.push_back(a);
  return p;
}

PlanningProblem MergeScene(int num_steps, double time_offset_s) {
  PlanningProblem p;
  p.ego = Ego(12.0);
  p.corridor = StraightCorridor(-10.0, 200.0);
  p.desired_speed_mps = 12.0;
  p.forecast.dt_s = 0.1;
  p.forecast.mode_probabilities = {0.6, 0.4};
  AgentForecastTrack a;
  a.id = "merging";
  a.length_m = 4.5;
  a.width_m = 1.8;
  const Polyline merge = {{12.0, -4.5}, {25.0, -4.5}, {45.0, 0.0}, {200.0, 0.0}};
  const Polyline ramp = {{12.0, -4.5}, {60.0, -4.5}};
  a.modes.push_back(AgentAlongPath(merge, 0.0, 10.0, 0.0, 10.0, num_steps, 0.1, time_offset_s,
                                   0.1, 0.05));
  a.modes.push_back(AgentAlongPath(ramp, 0.0, 10.0, -2.0, 10.0, num_steps, 0.1, time_offset_s,
                                   0.1, 0.05));
  p.forecast.agents.push_back(a);
  return p;
}

PlanningProblem OneAgentAhead(double ego_v, double x_begin, double x_end, const char* id,
                              double length_m, double width_m, double x0, double v, int num_steps,
                              double sigma0) {
  PlanningProblem p;
  p.ego = Ego(ego_v);
  p.corridor = StraightCorridor(x_begin, x_end);
  p.desired_speed_mps = ego_v;
  p.forecast.dt_s = 0.1;
  p.forecast.mode_probabilities = {1.0};
  AgentForecastTrack a;
  a.id = id;
  a.length_m = length_m;
  a.width_m = width_m;
  a.modes.push_back(AgentAlongPath({{x0, 0.0}, {x0 + 300.0, 0.0}}, 0.0, v, 0.0, v, num_steps, 0.1, 0.0, sigma0, 0.0));
  p.forecast.agents.push_back(a);
  return p;
}

PlanningProblem BlockedScene(int num_steps) {
  return OneAgentAhead(15.0, -10.0, 150.0, "blocking", 2.0, 4.0, 12.0, 0.0, num_steps, 0.05);
}

PlanningProblem BenchmarkScene(int num_modes, int num_steps, double time_offset_s) {
  PlanningProblem p;
  p.ego = Ego(10.0);
  p.corridor = StraightCorridor(-10.0, 250.0);
  p.desired_speed_mps = 12.0;
  p.forecast.dt_s = 0.1;
  double total = 0.0;
  for (int k = 0; k < num_modes; ++k) {
    p.forecast.mode_probabilities.push_back(1.0 / std::sqrt(k + 1.0));
    total += p.forecast.mode_probabilities.back();
  }
  for (double& w : p.forecast.mode_probabilities) w /= total;
  const int steps = num_steps + 10;  // forecasts a little longer than the plan
  AgentForecastTrack crossing, lead, oncoming;
  crossing.id = "crossing";
  lead.id = "lead";
  oncoming.id = "oncoming";
  const Polyline cross_path = {{40.0, -30.0}, {40.0, 40.0}};
  const Polyline lead_path = {{25.0, 0.0}, {250.0, 0.0}};
  const Polyline oncoming_path = {{90.0, 4.0}, {-100.0, 4.0}};
  for (int k = 0; k < num_modes; ++k) {
    // Even modes: the crossing vehicle yields (brakes harder with k); odd: it goes.
    const double cross_acc = (k % 2 == 0) ? -3.0 - 0.3 * k : 0.2 * k;
    crossing.modes.push_back(AgentAlongPath(cross_path, 0.0, 7.0 + 0.3 * k, cross_acc, 15.0,
                                            steps, 0.1, time_offset_s, 0.1, 0.05));
    lead.modes.push_back(AgentAlongPath(lead_path, 0.0, 9.0, 0.4 - 0.35 * k, 15.0, steps, 0.1,
                                        time_offset_s, 0.1, 0.05));
    oncoming.modes.push_back(AgentAlongPath(oncoming_path, 0.0, 10.0 + 0.6 * k, 0.0, 20.0,
                                            steps, 0.1, time_offset_s, 0.1, 0.02));
  }
  p.forecast.agents = {crossing, lead, oncoming};
  return p;
}

}  // namespace cogdrive::planner
