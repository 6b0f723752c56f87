// Closed-loop simulation: metrics against hand-computed values on constructed runs, the
// scripted low-probability-mode scene (tree avoids, single-mode collides), every real scene
// in ../shared/data without crash or NaN, and the GIF writer read back by giflib's decoder.
#include <gif_lib.h>
#include <sys/wait.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/io/dataset.h"
#include "cogdrive/map/map.h"
#include "cogdrive/map/lane_graph.h"
#include "cogdrive/predict/baselines.h"
#include "cogdrive/predict/parked.h"
#include "cogdrive/predict/predictor.h"
#include "cogdrive/sim/closed_loop.h"
#include "cogdrive/sim/metrics.h"
#include "cogdrive/sim/render.h"
#include "cogdrive/viz/canvas.h"
#include "cogdrive/viz/gif.h"
#include "sim_scenes.h"
#include "test_cli.h"
#include "test_data.h"

namespace cogdrive::sim {
namespace {

// A hand-made run: the ego at constant speed v along y = y_of(k), 31 samples (3 s).
SimRun ConstructedRun(double v, const std::vector<Track>& agents) {
  SimRun run;
  run.scenario_id = "constructed";
  run.ego_id = "ego";
  run.predictor = "none";
  run.variant = "tree";
  run.dt_s = 0.1;
  run.start_step = 0;
  run.end_step = 30;
  run.corridor.centerline = {{-100, 0}, {300, 0}};
  run.corridor.left_boundary = {{-100, 2}, {300, 2}};
  run.corridor.right_boundary = {{-100, -2}, {300, -2}};
  run.scene = BaseScene(31);
  for (const Track& t : agents) run.scene.tracks.push_back(t);
  for (int k = 0; k <= 30; ++k) {
    EgoSample e;
    e.step = k;
    e.t_s = 0.1 * k;
    e.x = v * 0.1 * k;
    e.v = v;
    run.ego.push_back(e);
    if (k < 30) run.cycles.push_back({});
  }
  return run;
}

TEST(SimMetrics, BoxGeometry) {
  const OrientedBox a{{0, 0}, 0.0, 4.0, 2.0};
  EXPECT_TRUE(BoxesOverlap(a, {{3.9, 0}, 0.0, 4.0, 2.0}));
  EXPECT_FALSE(BoxesOverlap(a, {{4.1, 0}, 0.0, 4.0, 2.0}));
  EXPECT_NEAR(BoxDistance(a, {{7.0, 0}, 0.0, 4.0, 2.0}), 3.0, 1e-12);
  // A box rotated by 45 deg whose corner points at a's right side: corner at x = 3 + sqrt(2).
  EXPECT_NEAR(BoxDistance(a, {{3.0 + std::sqrt(2.0), 0}, kPi / 4, 2.0, 2.0}), 1.0, 1e-9);
  // Diagonal gap between corners: (2, 1) and (5, 5) -> 5 m.
  EXPECT_NEAR(BoxDistance(a, {{6, 6}, 0.0, 2.0, 2.0}), 5.0, 1e-12);
}

TEST(SimMetrics, HandComputedRunAgainstAStoppedCar) {
  // Ego 4.8 x 1.9 at 10 m/s from x = 0 to 30; a parked car (4.5 x 2.0) centred at x = 40.
  Track parked = StraightTrack("parked", 31, 40.0, 0.0, 0.0, 0.0, 0.1);
  const RunMetrics m = ComputeMetrics(ConstructedRun(10.0, {parked}));
  EXPECT_FALSE(m.collided());
  // Last sample: ego front 30 + 2.4 = 32.4, parked rear 40 - 2.25 = 37.75.
  EXPECT_NEAR(m.min_distance_m, 5.35, 1e-9);
  EXPECT_EQ(m.closest_agent, "parked");
  // TTC at the last sample: 5.35 m / 10 m/s = 0.535 s -> first 0.1 s grid point 0.6 s.
  EXPECT_NEAR(m.min_ttc_s, 0.6, 1e-9);
  // TTC on the 0.1 s grid is below 0.95 s (i.e. <= 0.9 s) where the gap 35.35 - k <= 9 m:
  // samples k = 27..30.
  EXPECT_NEAR(m.ttc_below_threshold_s, 0.4, 1e-9);
  EXPECT_NEAR(m.progress_m, 30.0, 1e-9);
  EXPECT_NEAR(m.mean_speed_mps, 10.0, 1e-12);
  EXPECT_NEAR(m.max_abs_lon_jerk, 0.0, 1e-9);
  EXPECT_TRUE(m.comfortable);
  EXPECT_DOUBLE_EQ(m.off_drivable_s, 0.0);
}

// Overlaps the log put there are listed, not counted as the ego's: a car already touching the ego at the
// start (initial_overlaps), and a pedestrian whose track begins inside the ego's box at
// k = 12 (appeared_overlaps). The same pedestrian tracked from k = 5, 4.25 m ahead of the
// ego's front and standing, is a collision the ego drove into (at k = 10).
TEST(SimMetrics, OverlapsTheLogCreatedAreListedNotCounted) {
  Track touching = StraightTrack("touching", 31, -4.6, 0.0, 0.0, 10.0, 0.1);  // its front at the ego's rear
  Track appears = StraightTrack("appears", 31, 12.0, 0.5, 0.0, 0.0, 0.1);    // the ego's centre at k = 12
  appears.type = ObjectType::kPedestrian;
  appears.length_m = appears.width_m = 0.7;
  for (int k = 0; k < 12; ++k) appears.states[k].valid = false;
  const RunMetrics m = ComputeMetrics(ConstructedRun(10.0, {touching, appears}));
  EXPECT_FALSE(m.collided()) << MetricsLine(m);
  EXPECT_EQ(m.initial_overlaps, std::vector<std::string>{"touching"});
  EXPECT_EQ(m.appeared_overlaps, std::vector<std::string>{"appears"});
  EXPECT_EQ(MetricsFromJson(MetricsJson(m), "test").appeared_overlaps, m.appeared_overlaps);
  Track seen = appears;
  seen.id = "seen";
  for (int k = 5; k < 12; ++k) seen.states[k].valid = true;
  const RunMetrics ms = ComputeMetrics(ConstructedRun(10.0, {seen}));
  ASSERT_EQ(ms.collisions.size(), 1u) << MetricsLine(ms);
  EXPECT_EQ(ms.collisions[0].agent_id, "seen");
  EXPECT_EQ(ms.collisions[0].step, 10);  // the ego's front at 12.4, past its rear at 11.65
  EXPECT_TRUE(ms.collisions[0].at_fault);
  EXPECT_FALSE(ms.collisions[0].log_overlap);
  EXPECT_TRUE(ms.appeared_overlaps.empty());
  // A contact the log holds too: the logged ego drove the same line through the same
  // standing box (a detection in the lane that no logged driver hit). Listed, not at fault;
  // logged 3 m to the side of it, the same contact is the ego's.
  SimRun same = ConstructedRun(10.0, {seen});
  same.logged_ego = StraightTrack("ego", 31, 0.0, 0.0, 0.0, 10.0, 0.1);
  const RunMetrics ml = ComputeMetrics(same);
  ASSERT_EQ(ml.collisions.size(), 1u) << MetricsLine(ml);
  EXPECT_TRUE(ml.collisions[0].log_overlap);
  EXPECT_FALSE(ml.collisions[0].at_fault);
  EXPECT_FALSE(ml.at_fault_collision());
  EXPECT_TRUE(MetricsFromJson(MetricsJson(ml), "test").collisions[0].log_overlap);
  same.logged_ego = StraightTrack("ego", 31, 0.0, 3.0, 0.0, 10.0, 0.1);
  const RunMetrics aside = ComputeMetrics(same);
  ASSERT_EQ(aside.collisions.size(), 1u);
  EXPECT_FALSE(aside.collisions[0].log_overlap);
  EXPECT_TRUE(aside.collisions[0].at_fault);
}

TEST(SimMetrics, CollisionClassesOffRoadAndComfort) {
  // A stationary car in the ego's way at x = 20: contact when the ego front reaches 17.75.
  Track blocker = StraightTrack("blocker", 31, 20.0, 0.0, 0.0, 0.0, 0.1);
  // A car coming from behind faster than the ego, reaching it at k = 20.
  Track rear = StraightTrack("rear", 31, -4.65 - 20 * 0.1 * 5.0, 0.0, 0.0, 15.0, 0.1);
  SimRun run = ConstructedRun(10.0, {blocker, rear});
  for (int k = 10; k < 15; ++k) run.ego[k].y = 3.0;  // 5 samples with the ego off the road
  const RunMetrics m = ComputeMetrics(run);
  ASSERT_EQ(m.collisions.size(), 2u);
  const CollisionEvent& first = m.collisions[0];
  EXPECT_EQ(first.agent_id, "blocker");
  EXPECT_EQ(first.kind, "stationary_agent");
  EXPECT_TRUE(first.at_fault);
  // Ego front 10 t + 2.4 >= 17.75 at t = 1.535 s -> sample 16.
  EXPECT_EQ(first.step, 16);
  const CollisionEvent& second = m.collisions[1];
  EXPECT_EQ(second.agent_id, "rear");
  EXPECT_EQ(second.kind, "rear");
  EXPECT_FALSE(second.at_fault);
  EXPECT_TRUE(m.at_fault_collision());
  EXPECT_NEAR(m.off_drivable_s, 0.5, 1e-9);

  // Constant acceleration 3 m/s^2 (speed linear in time) exceeds nuPlan's 2.4.
  SimRun accel = ConstructedRun(5.0, {});
  for (size_t k = 0; k < accel.ego.size(); ++k) {
    accel.ego[k].v = 5.0 + 3.0 * 0.1 * k;
    accel.ego[k].acceleration = 3.0;
  }
  const RunMetrics ma = ComputeMetrics(accel);
  EXPECT_NEAR(ma.max_lon_accel, 3.0, 1e-9);
  EXPECT_NEAR(ma.max_abs_lon_jerk, 0.0, 1e-6);
  EXPECT_FALSE(ma.comfortable);
  ASSERT_EQ(ma.comfort_violations.size(), 1u);
  EXPECT_NE(ma.comfort_violations[0].find("max_lon_accel"), std::string::npos);
}

// Golden values from scipy 1.10.1 (Debian's python3-scipy), an independent reference:
//   v = [0, 0, 0, 1, 3, 2, 5, 4, 4, 6, 8, 7]; savgol_filter(v, 8, 2),
//   savgol_filter(v, 5, 2, deriv=1, delta=0.1), savgol_filter(v, 5, 3, deriv=2, delta=0.1),
//   savgol_filter(v, 12, 2, deriv=1, delta=0.1) (nuPlan's window 15 clamped to 12 samples).
TEST(SimMetrics, SavitzkyGolayMatchesScipy) {
  const std::vector<double> v = {0, 0, 0, 1, 3, 2, 5, 4, 4, 6, 8, 7};
  const std::vector<std::vector<double>> want = {
      {-0.375, 0.10119047619, 0.660714285714, 1.303571428571, 2.71875, 3.40625, 3.84375, 4.65625,
       5.029761904762, 5.839285714286, 6.732142857143, 7.708333333333},
      {-7.285714285714, -0.142857142857, 7.0, 7.0, 11.0, 8.0, 4.0, 7.0, 8.0, 10.0, 7.142857142857,
       4.285714285714},
      {-28.571428571428, 21.428571428572, 71.428571428571, -14.285714285714, 14.285714285714,
       -28.571428571429, -28.571428571429, -14.285714285714, 114.285714285714, -28.571428571429,
       -278.571428571429, -528.571428571429},
      {5.819180819181, 6.108891108891, 6.398601398601, 6.688311688312, 6.978021978022,
       7.267732267732, 7.557442557443, 7.847152847153, 8.136863136863, 8.426573426573,
       8.716283716284, 9.005994005994}};
  const std::vector<std::vector<double>> got = {
      SavitzkyGolay(v, 8, 2, 0, 0.1), SavitzkyGolay(v, 5, 2, 1, 0.1), SavitzkyGolay(v, 5, 3, 2, 0.1),
      SavitzkyGolay(v, 15, 2, 1, 0.1)};
  for (size_t c = 0; c < want.size(); ++c) {
    ASSERT_EQ(got[c].size(), v.size());
    for (size_t k = 0; k < v.size(); ++k) EXPECT_NEAR(got[c][k], want[c][k], 1e-8) << "case " << c << " sample " << k;
  }
}

// The comfort signals read the ego state's acceleration, as nuPlan reads
// dynamic_car_state.center_acceleration_2d, not a derivative of the speed samples: a run
// whose state says 3 m/s^2 throughout is over nuPlan's 2.4 even where its speed samples do
// not change (they are not what is read), and its lateral acceleration is v * yaw_rate.
TEST(SimMetrics, ComfortReadsTheStatesAccelerationAsNuPlanDoes) {
  SimRun run = ConstructedRun(10.0, {});
  for (EgoSample& e : run.ego) {
    e.acceleration = 3.0;
    e.yaw_rate = 0.4;  // 10 m/s * 0.4 rad/s = 4 m/s^2 across, within 4.89
  }
  const RunMetrics m = ComputeMetrics(run);
  EXPECT_NEAR(m.max_lon_accel, 3.0, 1e-9);
  EXPECT_NEAR(m.max_abs_lat_accel, 4.0, 1e-9);
  EXPECT_NEAR(m.max_abs_lon_jerk, 0.0, 1e-9);
  ASSERT_EQ(m.comfort_violations.size(), 1u);
  EXPECT_NE(m.comfort_violations[0].find("max_lon_accel"), std::string::npos);
}

// The logged ego's comfort, read the same way over the run's steps: a log that brakes at
// 6 m/s^2 from 1.0 s (its speed falling 0.6 m/s per step) is uncomfortable (its
// acceleration the central difference of the logged speed: -6 inside the braking, -3 at its
// first sample; golden value from numpy and scipy), a log at constant speed is comfortable, and a log that ends with the run
// (no 0.5 s past its end) is not judged. The simulated ego's own comfort is unchanged.
TEST(SimMetrics, TheLoggedEgosComfortIsReadTheSameWay) {
  auto with_log = [](const Track& log) {
    SimRun run = ConstructedRun(10.0, {});
    run.logged_ego = log;
    return run;
  };
  Track braking = StraightTrack("ego", 41, 0.0, 0.0, 0.0, 10.0, 0.1);
  for (int k = 10; k < 41; ++k) {
    const double v = std::max(10.0 - 0.6 * (k - 10), 0.0);
    braking.states[k].vx = v;
  }
  const RunMetrics hard = ComputeMetrics(with_log(braking));
  EXPECT_TRUE(hard.comfortable);
  EXPECT_EQ(hard.logged_comfortable, 0);
  ASSERT_FALSE(hard.logged_comfort_violations.empty());
  // numpy.gradient(v, 0.1) then scipy.signal.savgol_filter(., 8, 2) (scipy 1.10.1): its
  // minimum is -6.28125 at sample 12, the quadratic's overshoot at the braking's onset.
  EXPECT_EQ(hard.logged_comfort_violations[0], "min_lon_accel -6.28 < -4.05");

  const RunMetrics steady = ComputeMetrics(with_log(StraightTrack("ego", 41, 0.0, 0.0, 0.0, 10.0, 0.1)));
  EXPECT_EQ(steady.logged_comfortable, 1);
  EXPECT_TRUE(steady.logged_comfort_violations.empty());

  const RunMetrics ends = ComputeMetrics(with_log(StraightTrack("ego", 31, 0.0, 0.0, 0.0, 10.0, 0.1)));
  EXPECT_EQ(ends.logged_comfortable, -1);
  EXPECT_NE(ends.logged_comfort_unjudged.find("step 31"), std::string::npos) << ends.logged_comfort_unjudged;

  // metrics.json keeps all three; the aggregate counts the judged runs.
  EXPECT_EQ(MetricsFromJson(MetricsJson(hard), "test").logged_comfortable, 0);
  EXPECT_EQ(MetricsFromJson(MetricsJson(steady), "test").logged_comfortable, 1);
  EXPECT_EQ(MetricsFromJson(MetricsJson(ends), "test").logged_comfortable, -1);
  const std::vector<AggregateRow> rows = Aggregate({hard, steady, ends});
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].logged_comfort_runs, 2);
  EXPECT_NEAR(rows[0].logged_comfortable_rate, 0.5, 1e-12);
  EXPECT_NEAR(rows[0].comfortable_where_logged_rate, 1.0, 1e-12);
}

TEST(SimMetrics, ALateralContactIsAtFaultOnlyWithTheEgoOutOfItsLane) {
  // A car beside the ego (same x, 10 m/s) drifts towards it at 1 m/s. nuPlan's rule: a
  // lateral contact is the ego's fault only when the ego straddles lanes or leaves the
  // drivable surface. The lane (StraightRoadMap, id 1) is 4 m wide, the ego 1.9 m.
  auto drifting = [](double y0) {
    Track t = StraightTrack("drifter", 31, 0.0, y0, 0.0, 10.0, 0.1);
    for (size_t k = 0; k < t.states.size(); ++k) {
      t.states[k].y = y0 - 0.1 * k;
      t.states[k].vy = -1.0;
    }
    return t;
  };
  // The ego in the middle of its lane: the car's box (2 m wide) touches it at y < 1.95.
  const RunMetrics in_lane = ComputeMetrics(ConstructedRun(10.0, {drifting(3.5)}));
  ASSERT_EQ(in_lane.collisions.size(), 1u);
  EXPECT_EQ(in_lane.collisions[0].kind, "lateral");
  EXPECT_FALSE(in_lane.collisions[0].ego_out_of_lane);
  EXPECT_FALSE(in_lane.collisions[0].at_fault);
  // The ego 1.5 m left of the centre: its left corners are 0.45 m over the lane's edge (more
  // than the 0.3 m tolerance): the same contact is at fault.
  SimRun out = ConstructedRun(10.0, {drifting(5.0)});
  for (EgoSample& e : out.ego) e.y = 1.5;
  const RunMetrics over = ComputeMetrics(out);
  ASSERT_EQ(over.collisions.size(), 1u);
  EXPECT_EQ(over.collisions[0].kind, "lateral");
  EXPECT_TRUE(over.collisions[0].ego_out_of_lane);
  EXPECT_TRUE(over.collisions[0].at_fault);
  // Read back from metrics.json as written.
  const RunMetrics back = MetricsFromJson(MetricsJson(over), "test");
  EXPECT_TRUE(back.collisions[0].ego_out_of_lane);
}

TEST(SimMetrics, TraceHasOneRowPerSampleWithTheFilteredSignalsAndTheCycle) {
  // Speed linear in time (3 m/s^2): the trace's lon_accel is 3 everywhere, its jerk 0.
  SimRun run = ConstructedRun(5.0, {});
  for (size_t k = 0; k < run.ego.size(); ++k) {
    run.ego[k].v = 5.0 + 3.0 * 0.1 * k;
    run.ego[k].acceleration = 3.0;
  }
  run.cycles[4].status = planner::PlanStatus::kFallbackInfeasible;
  run.cycles[4].fallback = planner::FallbackKind::kComfortableBraking;
  run.cycles[4].verified_safe = true;
  run.cycles[4].blocker.kind = "collision";
  run.cycles[4].blocker.agent_id = "car, \"7\"";  // a comma and quotes: the field is quoted
  run.cycles[3].warm_started = true;
  run.cycles[3].branches = 4;
  run.cycles[3].sqp_iterations = 2;
  run.cycles[3].qp_iterations = 37;
  run.cycles[4].sharp_retry = true;
  run.cycles[3].num_agents = 5;
  run.cycles[3].num_modes = 18;
  run.cycles[3].qp_rows = 812;
  run.cycles[3].planned_stop = true;
  run.cycles[3].limiter.kind = "collision";
  run.cycles[3].limiter.agent_id = "199437";
  run.cycles[3].limiter.t_s = 4.9;
  run.cycles[2].limiter.kind = "corridor";
  run.cycles[2].limiter.t_s = 0.8;
  run.cycles[3].cycle_s = 0.0251;
  run.cycles[3].predict_s = 0.0071;
  run.cycles[3].plan_s = 0.0172;
  run.cycles[3].qp_s = 0.0115;
  run.cycles[3].setup_s = 0.0021;
  run.cycles[3].check_s = 0.0004;
  std::istringstream in(TraceCsv(run));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("step,t_s,x,y,heading,v,acceleration,jerk,steering,yaw_rate,lon_accel,lon_jerk", 0), 0u);
  std::vector<std::string> rows;
  while (std::getline(in, line)) rows.push_back(line);
  ASSERT_EQ(rows.size(), run.ego.size());
  auto field = [](const std::string& row, int i) {  // unquoted fields only
    std::istringstream r(row);
    std::string f;
    for (int j = 0; j <= i; ++j) std::getline(r, f, ',');
    return f;
  };
  for (const std::string& row : rows) {
    EXPECT_NEAR(std::stod(field(row, 10)), 3.0, 1e-3) << row;  // lon_accel
    EXPECT_NEAR(std::stod(field(row, 11)), 0.0, 1e-3) << row;  // lon_jerk
  }
  EXPECT_EQ(field(rows[4], 15), "comfortable_braking");
  EXPECT_EQ(field(rows[4], 16), "1");
  EXPECT_NE(rows[4].find("\"collision with car, \"\"7\"\""), std::string::npos) << rows[4];
  EXPECT_EQ(field(rows[3], 17), "1");  // warm
  EXPECT_EQ(field(rows[3], 18), "4");  // branches
  EXPECT_EQ(field(rows[3], 19), "2");  // SQP iterations
  EXPECT_EQ(field(rows[3], 20), "37"); // QP iterations
  EXPECT_EQ(field(rows[4], 17), "0");
  EXPECT_EQ(field(rows[3], 21), "0");  // solved once
  EXPECT_EQ(field(rows[4], 21), "1");  // solved again with weights.jerk
  EXPECT_EQ(field(rows[3], 22), "");  // a plan: no blocker
  // The forecast's and the QP's size; no wall time (two runs give the same file).
  EXPECT_EQ(field(rows[3], 23), "5");    // agents
  EXPECT_EQ(field(rows[3], 24), "18");   // modes
  EXPECT_EQ(field(rows[3], 25), "812");  // QP rows
  EXPECT_EQ(field(rows[3], 26), "1");    // the last-resort stop
  EXPECT_EQ(field(rows[4], 26), "0");
  // What held each returned plan: the agent (quoted) or the kind, and when.
  EXPECT_EQ(field(rows[3], 27), "\"199437\"");
  EXPECT_EQ(field(rows[3], 28), "4.9");
  EXPECT_EQ(field(rows[2], 27), "\"corridor\"");
  EXPECT_EQ(field(rows[2], 28), "0.8");
  EXPECT_EQ(field(rows[1], 27), "");  // none
  EXPECT_EQ(field(rows[1], 28), "");
  const std::string trace = TraceCsv(run);
  EXPECT_EQ(trace.substr(0, trace.find('\n')).find("_ms"), std::string::npos);
  EXPECT_NE(trace.find(",agents,modes,qp_rows,stop,limiter,limiter_t_s\n"), std::string::npos);
  // The last sample: no cycle (one comma per cycle column: 15).
  EXPECT_EQ(rows.back().substr(rows.back().size() - 15), std::string(15, ','));
  EXPECT_NE(rows.back()[rows.back().size() - 16], ',');
  // metrics.json counts the limited cycles per limiter, and reads them back.
  const RunMetrics m = ComputeMetrics(run);
  EXPECT_EQ(m.limited_cycles, 2);
  EXPECT_EQ(m.limiting_agents, (std::map<std::string, int>{{"199437", 1}, {"corridor", 1}}));
  const RunMetrics back = MetricsFromJson(MetricsJson(m), "test");
  EXPECT_EQ(back.limited_cycles, 2);
  EXPECT_EQ(back.limiting_agents, m.limiting_agents);
  // The run's line names what held most of its plans (a tie: the first by id).
  EXPECT_NE(MetricsLine(m).find("held by 199437 in 1/"), std::string::npos) << MetricsLine(m);
  // timing.csv: where each cycle's wall time went.
  std::istringstream timing(TimingCsv(run));
  std::getline(timing, line);
  EXPECT_EQ(line, "step,cycle_ms,predict_ms,plan_ms,qp_ms,setup_ms,check_ms,sqp_iterations,qp_iterations,qp_rows");
  std::vector<std::string> cycles;
  while (std::getline(timing, line)) cycles.push_back(line);
  ASSERT_EQ(cycles.size(), run.cycles.size());
  EXPECT_EQ(cycles[3], std::to_string(run.cycles[3].step) + ",25.100,7.100,17.200,11.500,2.100,0.400,2,37,812");
}

TEST(SimMetrics, Percentiles) {
  const Percentiles p = ComputePercentiles({4, 1, 3, 2, 5});
  EXPECT_DOUBLE_EQ(p.p50, 3.0);
  EXPECT_DOUBLE_EQ(p.p90, 4.6);
  EXPECT_DOUBLE_EQ(p.max, 5.0);
  EXPECT_DOUBLE_EQ(p.mean, 3.0);
}

// The scripted crossing: a car from the right (x = 30) heading +y at 8 m/s really crosses;
// the predictor says it yields (stops before the road) with p = 0.8 and goes on with p = 0.2.
class ScriptedCrossingPredictor : public predict::Predictor {
 public:
  std::string Name() const override { return "scripted"; }
  JointForecast Predict(const predict::PredictionRequest& r) override {
    JointForecast f;
    f.dt_s = r.scenario->dt_s;
    f.origin_step = r.current_step;
    f.mode_probabilities = {0.8, 0.2};
    for (const std::string& id : r.track_ids) {
      const Track* t = r.scenario->FindTrack(id);
      const AgentState& s = t->states[r.current_step];
      AgentForecastTrack a;
      a.id = id;
      a.length_m = 4.5;
      a.width_m = 2.0;
      const double v = std::hypot(s.vx, s.vy);
      const double stop_y = -5.75;  // front bumper 3.5 m before the lane centre
      const double d = stop_y - s.y;
      const double decel = d > 0.5 ? v * v / (2 * d) : 1e9;  // already past: holds its place
      for (int mode = 0; mode < 2; ++mode) {
        std::vector<ForecastState> states;
        for (int k = 1; k <= r.horizon_steps; ++k) {
          const double tau = k * f.dt_s;
          ForecastState st;
          st.x = s.x;
          st.heading = s.heading;
          if (id != "crosser") {  // the ego (forecast too: the planner's nominal) keeps its speed
            st.x = s.x + v * tau * std::cos(s.heading);
            st.y = s.y + v * tau * std::sin(s.heading);
          } else if (mode == 1) {
            st.y = s.y + v * tau;
          } else {
            const double t_stop = decel < 1e8 ? v / decel : 0.0;
            const double tt = std::min(tau, t_stop);
            st.y = s.y + v * tt - 0.5 * decel * tt * tt * (decel < 1e8);
          }
          st.cov_xx = st.cov_yy = 0.01 + 0.01 * tau;
          states.push_back(st);
        }
        a.modes.push_back(states);
      }
      f.agents.push_back(a);
    }
    return f;
  }
};

// The shared-data Argoverse 2 scene testing::kAv2Ids[i] into *scene; false when the data is
// not there (the caller skips).
bool LoadAv2(int i, Scenario* scene) {
  const std::string dir = testing::Av2Dir(testing::kAv2Ids[i]);
  if (!std::filesystem::exists(dir)) return false;
  *scene = io::ReadScene(dir);
  return true;
}

Scenario CrossingScene() {
  Scenario s = BaseScene(80);
  // Ego from x = -10 at 10 m/s (logged constant); the crossing car starts at y = -33 so it
  // is at y = -25 when control starts (t = 1 s) and fills the ego lane about 3 s later.
  s.tracks.push_back(StraightTrack("ego", 80, -10.0, 0.0, 0.0, 10.0, 0.1));
  s.tracks.push_back(StraightTrack("crosser", 80, 30.0, -33.0, kPi / 2, 8.0, 0.1));
  s.ego_track_id = "ego";
  s.focal_track_id = "crosser";
  return s;
}

TEST(SimClosedLoop, TreePlannerAvoidsTheLowProbabilityCrossingSingleModeHitsIt) {
  const Scenario scene = CrossingScene();
  ScriptedCrossingPredictor predictor;
  SimOptions o;
  o.start_s = 1.0;
  o.duration_s = 6.0;
  o.target_speed_mps = 10.0;
  o.planner.time_budget_s = 2.0;  // deterministic: no fallback for lack of time on a busy machine
  o.variant = PlannerVariant::kSingleMode;
  const SimRun single = RunClosedLoop(scene, predictor, o);
  const RunMetrics ms = ComputeMetrics(single);
  o.variant = PlannerVariant::kTree;
  const SimRun tree = RunClosedLoop(scene, predictor, o);
  const RunMetrics mt = ComputeMetrics(tree);
  EXPECT_EQ(single.cycles.size(), 60u);
  ASSERT_TRUE(ms.collided()) << MetricsLine(ms);
  EXPECT_EQ(ms.collisions[0].agent_id, "crosser");
  EXPECT_TRUE(ms.collisions[0].at_fault);
  EXPECT_FALSE(mt.collided()) << MetricsLine(mt);
  EXPECT_GT(mt.min_distance_m, 0.3);
  // The tree still gets on with the drive once the crossing is clear.
  EXPECT_GT(mt.progress_m, 25.0);
  for (const CycleRecord& c : tree.cycles) EXPECT_GE(c.num_modes, 2);
  for (const CycleRecord& c : single.cycles) EXPECT_LE(c.num_modes, 1);
}

// Without a target speed the ego keeps its start speed, up to its lane's speed limit where
// the map has one (metrics.json says which).
TEST(SimClosedLoop, TheAutomaticTargetSpeedStopsAtTheLanesSpeedLimit) {
  Scenario scene = CrossingScene();  // the ego at 10 m/s along lane 1
  predict::ConstantVelocityPredictor predictor;
  SimOptions o;
  o.start_s = 1.0;
  o.duration_s = 0.2;
  const RunMetrics free_run = ComputeMetrics(RunClosedLoop(scene, predictor, o));
  EXPECT_DOUBLE_EQ(free_run.target_speed_mps, 10.0);
  EXPECT_EQ(free_run.target_speed_source, "ego speed");
  auto map = std::make_shared<Map>(*scene.map);
  for (auto& lane : map->lane_segments) lane.speed_limit_mps = 8.0;
  scene.map = map;
  const RunMetrics limited = ComputeMetrics(RunClosedLoop(scene, predictor, o));
  EXPECT_DOUBLE_EQ(limited.target_speed_mps, 8.0);
  EXPECT_EQ(limited.target_speed_source, "speed limit");
  o.scene.use_speed_limits = false;
  EXPECT_DOUBLE_EQ(ComputeMetrics(RunClosedLoop(scene, predictor, o)).target_speed_mps, 10.0);
  o.target_speed_mps = 6.0;
  EXPECT_EQ(ComputeMetrics(RunClosedLoop(scene, predictor, o)).target_speed_source, "given");
}

// Two cycles from 1.0 s at 10 m/s: what the handover tests below read is the first sample.
SimOptions HandoverOptions() {
  SimOptions o;
  o.start_s = 1.0;
  o.duration_s = 0.2;
  o.target_speed_mps = 10.0;
  return o;
}

TEST(SimClosedLoop, TheEgoStartsWithTheAccelerationItsLoggedSpeedsShow) {
  // start_at_logged_acceleration: the crossing scene's ego, logged at a constant 10 m/s,
  // starts at a = 0. Logged as braking at 2 m/s^2 up to the start (speeds 0.2 m/s apart,
  // 0.1 s apart): it starts at -2, the least-squares slope of its last 0.5 s of speeds (at 0
  // with the option off). One valid sample before the start is too few: 0.
  Scenario scene = CrossingScene();
  predict::ConstantVelocityPredictor predictor;
  SimOptions o = HandoverOptions();
  o.start_at_logged_acceleration = true;
  EXPECT_DOUBLE_EQ(RunClosedLoop(scene, predictor, o).ego.front().acceleration, 0.0);
  Track& ego = scene.tracks[0];
  for (int k = 0; k <= 10; ++k) ego.states[k].vx = 12.0 - 0.2 * k;
  EXPECT_NEAR(RunClosedLoop(scene, predictor, o).ego.front().acceleration, -2.0, 1e-9);
  o.start_at_logged_acceleration = false;  // the default: at 0
  EXPECT_DOUBLE_EQ(RunClosedLoop(scene, predictor, o).ego.front().acceleration, 0.0);
  o.start_at_logged_acceleration = true;
  for (int k = 0; k < 9; ++k) ego.states[k].valid = false;
  EXPECT_DOUBLE_EQ(RunClosedLoop(scene, predictor, o).ego.front().acceleration, 0.0);
}

TEST(SimClosedLoop, TheEgoStartsWithTheSteeringItsLoggedHeadingsShow) {
  // start_at_logged_steering: the crossing scene's ego, logged straight at 10 m/s, starts at
  // steering 0. Logged turning at 0.5 rad/s (headings 0.05 rad apart, 0.1 s apart, across
  // the +-pi seam): it starts at the bicycle's steering for curvature 0.5 / 10 per metre,
  // atan(0.05 * wheelbase), and at the yaw rate that steering gives. Off, or below 1 m/s, or
  // with one valid sample before the start: 0.
  Scenario scene = CrossingScene();
  predict::ConstantVelocityPredictor predictor;
  SimOptions o = HandoverOptions();
  o.start_at_logged_steering = true;
  EXPECT_DOUBLE_EQ(RunClosedLoop(scene, predictor, o).ego.front().steering, 0.0);
  Track& ego = scene.tracks[0];
  for (int k = 0; k <= 10; ++k) ego.states[k].heading = WrapAngle(kPi - 0.3 + 0.05 * k);
  ASSERT_LT(ego.states[10].heading, 0.0);  // the seam lies inside the last 0.5 s
  const double wheelbase = o.planner.geometry.wheelbase_m;
  const SimRun turning = RunClosedLoop(scene, predictor, o);
  EXPECT_NEAR(turning.ego.front().steering, std::atan(0.05 * wheelbase), 1e-9);
  EXPECT_NEAR(turning.ego.front().yaw_rate, 0.5, 1e-9);
  o.start_at_logged_steering = false;  // the default: at 0
  EXPECT_DOUBLE_EQ(RunClosedLoop(scene, predictor, o).ego.front().steering, 0.0);
  o.start_at_logged_steering = true;
  Scenario slow = scene;
  for (AgentState& st : slow.tracks[0].states) st.vx = 0.8;
  EXPECT_DOUBLE_EQ(RunClosedLoop(slow, predictor, o).ego.front().steering, 0.0);
  for (int k = 0; k < 9; ++k) ego.states[k].valid = false;
  EXPECT_DOUBLE_EQ(RunClosedLoop(scene, predictor, o).ego.front().steering, 0.0);
}

// standstill_hold_mps: an ego rolling at 0.08 m/s, 0.5 m behind a car standing across its lane,
// has a plan that stands; with the hold the plant is at rest from the second step on and
// stays there, without it the plant creeps on at a few mm/s to the end. The hold does not keep a car at rest
// from pulling away on a free road (its plan leaves the stopped speed within 0.5 s).
TEST(SimClosedLoop, TheStandstillHoldBringsACreepingEgoToRest) {
  Scenario blocked = BaseScene(40);
  blocked.tracks.push_back(StraightTrack("ego", 40, 0.0, 0.0, 0.0, 0.08, 0.1));
  blocked.tracks.push_back(StraightTrack("across", 40, 0.08 * 1.0 + 2.4 + 0.5 + 1.0, 0.0, kPi / 2, 0.0, 0.1));
  blocked.ego_track_id = blocked.focal_track_id = "ego";
  predict::ConstantVelocityPredictor predictor;
  SimOptions o;
  o.start_s = 1.0;
  o.duration_s = 2.0;
  o.target_speed_mps = 8.0;
  o.standstill_hold_mps = 0.0;  // off
  const SimRun rolling = RunClosedLoop(blocked, predictor, o);
  o.standstill_hold_mps = 0.1;  // the default
  const SimRun held = RunClosedLoop(blocked, predictor, o);
  ASSERT_GT(held.ego.size(), 3u);
  EXPECT_GT(rolling.ego.back().v, 0.0);  // a few mm/s, to the end (0.0028 m/s at 3 s)
  for (size_t i = 2; i < held.ego.size(); ++i) EXPECT_EQ(held.ego[i].v, 0.0) << i;
  EXPECT_FALSE(ComputeMetrics(held).collided());
  // A free road from rest: the hold lets it go.
  Scenario free_road = BaseScene(60);
  free_road.tracks.push_back(StraightTrack("ego", 60, 0.0, 0.0, 0.0, 0.0, 0.1));
  free_road.ego_track_id = free_road.focal_track_id = "ego";
  o.duration_s = 3.0;
  const SimRun away = RunClosedLoop(free_road, predictor, o);
  EXPECT_GT(away.ego.back().v, 2.0);
  EXPECT_GT(away.ego.back().x, 2.0);
}

TEST(SimClosedLoop, TheWorkBudgetMakesRunsRepeatable) {
  // The default budget counts QP iterations, not seconds: two runs give the same ego, cycle
  // by cycle, whatever else the machine does (the wall clock enters only the timings).
  Scenario scene;
  if (!LoadAv2(1, &scene)) GTEST_SKIP() << "no shared data";
  auto predictor = predict::MakePredictor("lane-following");
  SimOptions o;
  o.duration_s = 2.0;
  o.target_speed_mps = 8.0;
  o.keep_cycle_details = false;
  EXPECT_EQ(o.planner.time_budget_s, 0.0);
  EXPECT_GT(o.planner.work_budget_qp_iterations, 0);
  const SimRun a = RunClosedLoop(scene, *predictor, o);
  const SimRun b = RunClosedLoop(scene, *predictor, o);
  ASSERT_EQ(a.ego.size(), b.ego.size());
  for (size_t i = 0; i < a.ego.size(); ++i) {
    EXPECT_EQ(a.ego[i].x, b.ego[i].x) << i;
    EXPECT_EQ(a.ego[i].v, b.ego[i].v) << i;
  }
  for (size_t i = 0; i < a.cycles.size(); ++i) {
    EXPECT_EQ(a.cycles[i].status, b.cycles[i].status) << i;
    EXPECT_EQ(a.cycles[i].qp_iterations, b.cycles[i].qp_iterations) << i;
    EXPECT_EQ(a.cycles[i].blocker.kind, b.cycles[i].blocker.kind) << i;
  }
  EXPECT_EQ(ComputeMetrics(a).budget, "work: 200 QP iterations");
}

// SimOptions::keep_parked: the planner's forecast of the parked cars of a real scene stands in
// every mode (lane-following gives them speed-up modes that leave), and every other agent's
// forecast is the predictor's own.
TEST(SimClosedLoop, ParkedCarsStayParkedInThePlannersForecast) {
  Scenario scene;
  if (!LoadAv2(1, &scene)) GTEST_SKIP() << "no shared data";
  auto predictor = predict::MakePredictor("lane-following");
  SimOptions o;
  o.duration_s = 0.3;
  o.target_speed_mps = 8.0;
  const SimRun kept = RunClosedLoop(scene, *predictor, o);
  o.keep_parked = false;
  const SimRun own = RunClosedLoop(scene, *predictor, o);
  ASSERT_FALSE(kept.cycles.empty());
  const JointForecast& a = kept.cycles[0].forecast;
  const JointForecast& b = own.cycles[0].forecast;
  ASSERT_EQ(a.agents.size(), b.agents.size());
  predict::PredictionRequest request;
  request.scenario = &scene;
  request.current_step = kept.cycles[0].step;
  request.ego_id = scene.ego_track_id;
  const LaneGraph graph(scene.map);
  std::vector<std::string> ids;  // the forecast's agents the rule calls parked
  int standing = 0, left = 0;
  for (size_t i = 0; i < a.agents.size(); ++i) {
    ASSERT_EQ(a.agents[i].id, b.agents[i].id);
    const bool is_parked = predict::IsParked(*scene.FindTrack(a.agents[i].id), request, {}, graph);
    if (is_parked) ids.push_back(a.agents[i].id);
    double moved = 0.0, differs = 0.0;
    for (size_t k = 0; k < a.agents[i].modes.size(); ++k)
      for (size_t t = 0; t < a.agents[i].modes[k].size(); ++t) {
        const ForecastState &x = a.agents[i].modes[k][t], &y = b.agents[i].modes[k][t], &x0 = a.agents[i].modes[0][0];
        moved = std::max(moved, std::hypot(x.x - x0.x, x.y - x0.y));
        differs = std::max(differs, std::hypot(x.x - y.x, x.y - y.y));
      }
    if (is_parked) {
      EXPECT_LT(moved, 1e-9) << a.agents[i].id;
      ++standing;
      left += differs > 1.0;  // the predictor's own forecast left its place
    } else {
      EXPECT_EQ(differs, 0.0) << a.agents[i].id;
    }
  }
  EXPECT_GE(standing, 3);  // the row of parked cars past the junction, and others
  EXPECT_GE(left, 1);
  // metrics.json names them, with the cycles each was kept standing, and reads them back.
  EXPECT_EQ(kept.cycles[0].parked, ids);
  const RunMetrics m = ComputeMetrics(kept);
  for (const std::string& id : ids) EXPECT_GE(m.parked_agents.count(id), 1u) << id;
  EXPECT_EQ(MetricsFromJson(MetricsJson(m), "test").parked_agents, m.parked_agents);
  EXPECT_TRUE(ComputeMetrics(own).parked_agents.empty());
}

// scene.crossable_widening_m: a two-way street, 3.6 m lanes with a dashed yellow line
// between them, and a car parked 1.5 m into the ego's lane 40 m ahead. Beside it 2.1 m of
// the lane are free, less than the ego's 2 m and its 0.3 m clearance: within its own lane
// the ego stops behind the car (8 s); allowed 1 m over the dashed line (where the oncoming lane
// is empty), it passes at speed and back. Over a solid line it stays behind.
TEST(SimClosedLoop, TheEgoPassesAParkedCarOverACrossableLine) {
  Scenario scene = BaseScene(100);
  auto map = std::make_shared<Map>();
  LaneSegment ours, oncoming;
  ours.id = 1;
  oncoming.id = 3;
  for (double x = -100; x <= 300; x += 10) {
    ours.centerline.push_back({x, 0.0});
    ours.left_boundary.push_back({x, 1.8});
    ours.right_boundary.push_back({x, -1.8});
    oncoming.centerline.insert(oncoming.centerline.begin(), {x, 3.6});
    oncoming.left_boundary.insert(oncoming.left_boundary.begin(), {x, 5.4});
    oncoming.right_boundary.insert(oncoming.right_boundary.begin(), {x, 1.8});
  }
  ours.left_mark_type = oncoming.left_mark_type = "DASHED_YELLOW";
  ours.left_neighbor = 3;
  oncoming.left_neighbor = 1;
  map->lane_segments = {ours, oncoming};
  scene.map = map;
  scene.tracks.push_back(StraightTrack("ego", 100, -10.0, 0.0, 0.0, 8.0, 0.1));
  scene.tracks.push_back(StraightTrack("parked", 100, 40.0, -1.3, 0.0, 0.0, 0.1));  // y -2.3 .. -0.3
  scene.ego_track_id = scene.focal_track_id = "ego";
  predict::ConstantVelocityPredictor predictor;
  SimOptions o;
  o.start_s = 1.0;
  o.duration_s = 8.0;
  o.target_speed_mps = 8.0;
  auto drive = [&](double widening) {
    o.scene.crossable_widening_m = widening;
    return RunClosedLoop(scene, predictor, o);
  };
  const SimRun kept = drive(0.0);
  const RunMetrics mk = ComputeMetrics(kept);
  EXPECT_FALSE(mk.collided()) << MetricsLine(mk);
  EXPECT_LT(kept.ego.back().x, 40.0 - 4.5) << "stops behind the parked car";
  EXPECT_LT(kept.ego.back().v, 1.0);
  const SimRun crossed = drive(1.0);
  const RunMetrics mc = ComputeMetrics(crossed);
  EXPECT_FALSE(mc.collided()) << MetricsLine(mc);
  EXPECT_EQ(mc.unverified_fallbacks, 0);
  EXPECT_GT(crossed.ego.back().x, 40.0 + 4.5) << "passes it";
  EXPECT_GT(crossed.ego.back().v, 6.0);
  double max_y = -1e9;
  for (const EgoSample& e : crossed.ego) max_y = std::max(max_y, e.y);
  EXPECT_GT(max_y + 1.0, 1.8) << "over the line";       // the ego's left side
  EXPECT_LT(max_y + 1.0, 1.8 + 1.0 + 1e-6) << "by at most the widening";
  // A solid line is not crossed, whatever the widening.
  for (LaneSegment& l : map->lane_segments) l.left_mark_type = "SOLID_YELLOW";
  const SimRun solid = drive(1.0);
  EXPECT_LT(solid.ego.back().x, 40.0 - 4.5);
}

// A stalled cycle (the line search refused the SQP's first step whole: PlanStatus::kStalled)
// returns its start unimproved, not a converged plan. 24520ce8 from 3.0 s at 4 m/s with
// lane-following forecasts stalls in 4 cycles (2026-12-25); each stalled plan is its initial
// guess, point for point.
TEST(SimClosedLoop, AStalledPlanIsItsStartUnimproved) {
  Scenario scene;
  if (!LoadAv2(0, &scene)) GTEST_SKIP() << "no shared data";
  auto predictor = predict::MakePredictor("lane-following");
  SimOptions o;
  o.start_s = 3.0;
  o.target_speed_mps = 4.0;
  o.planner.stall_retry_qp_iterations = 0;  // no retry: the stalled plans stand as they are
  const SimRun run = RunClosedLoop(scene, *predictor, o);
  int stalled = 0, moved = 0;
  for (const CycleRecord& c : run.cycles) {
    if (c.fallback != planner::FallbackKind::kNone) continue;
    const planner::Trajectory& start = c.initial_guess.root;
    ASSERT_EQ(start.size(), c.tree.root.size()) << c.step;
    double change = 0.0;
    for (size_t i = 0; i < start.size(); ++i)
      change = std::max({change, std::abs(start[i].x - c.tree.root[i].x), std::abs(start[i].v - c.tree.root[i].v)});
    if (c.status == planner::PlanStatus::kStalled) {
      ++stalled;
      EXPECT_LT(change, 1e-9) << "step " << c.step;
    } else if (change > 1e-3) {
      ++moved;
    }
  }
  EXPECT_GT(stalled, 0);
  EXPECT_GT(moved, 0);  // the other plans are not their starts
  // planner.stall_retry_qp_iterations (the default 80): a stalled warm start is solved again
  // from the cold candidates; where that plan is better, the cycle no longer stalls.
  o.planner.stall_retry_qp_iterations = 80;
  const SimRun retried = RunClosedLoop(scene, *predictor, o);
  int stalled_retried = 0;
  for (const CycleRecord& c : retried.cycles) {
    stalled_retried += c.status == planner::PlanStatus::kStalled;
    if (c.fallback == planner::FallbackKind::kNone) {
      EXPECT_TRUE(c.verified_safe) << c.step;
    }
  }
  EXPECT_LT(stalled_retried, stalled);
  // planner.hold_excused_stand: the QP sees where a standing ego is excused only because it
  // stands (a speed row there), and the steps that stalled are no longer refused.
  o.planner.stall_retry_qp_iterations = 0;
  o.planner.hold_excused_stand = true;
  const SimRun held = RunClosedLoop(scene, *predictor, o);
  int stalled_held = 0;
  for (const CycleRecord& c : held.cycles) {
    stalled_held += c.status == planner::PlanStatus::kStalled;
    if (c.fallback == planner::FallbackKind::kNone) {
      EXPECT_TRUE(c.verified_safe) << c.step;
    }
  }
  EXPECT_LT(stalled_held, stalled);
}

TEST(SimClosedLoop, BadInputIsAClearError) {
  const Scenario scene = CrossingScene();
  ScriptedCrossingPredictor predictor;
  SimOptions o;
  o.start_s = 100.0;
  try {
    RunClosedLoop(scene, predictor, o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("beyond the log"), std::string::npos) << e.what();
  }
  o.start_s = 1.0;
  o.ego_id = "nobody";
  EXPECT_THROW(RunClosedLoop(scene, predictor, o), Error);
  o.ego_id.clear();
  o.duration_s = -1;
  EXPECT_THROW(RunClosedLoop(scene, predictor, o), ConfigError);
  EXPECT_THROW(ParsePlannerVariant("greedy"), ConfigError);
}

TEST(SimClosedLoop, NoLaneNearTheEgoIsAnUndrivenRunNotASkippedScene) {
  Scenario scene = CrossingScene();
  scene.id = "off_the_map";
  for (Track& t : scene.tracks)
    if (t.id == "ego")
      for (AgentState& s : t.states) s.y += 30.0;  // 30 m beside every lane
  ScriptedCrossingPredictor predictor;
  SimOptions o;
  o.start_s = 1.0;
  o.duration_s = 2.0;
  const SimRun run = RunClosedLoop(scene, predictor, o);
  EXPECT_NE(run.no_reference.find("scene.lane_search_radius_m"), std::string::npos) << run.no_reference;
  EXPECT_TRUE(run.cycles.empty());
  const RunMetrics m = ComputeMetrics(run);
  EXPECT_EQ(m.no_reference, run.no_reference);
  EXPECT_NE(MetricsLine(m).find("not driven, no reference"), std::string::npos) << MetricsLine(m);
  const RunMetrics back = MetricsFromJson(MetricsJson(m), "test");
  EXPECT_EQ(back.no_reference, m.no_reference);
  EXPECT_EQ(back.scenario_id, "off_the_map");
  // A metrics.json written before these fields (resume) still reads: neither is required.
  nlohmann::json older = nlohmann::json::parse(MetricsJson(m));
  older.erase("no_reference");
  older.erase("budget_exhausted");
  const RunMetrics old_run = MetricsFromJson(older.dump(), "older");
  EXPECT_TRUE(old_run.no_reference.empty());
  EXPECT_EQ(old_run.budget_exhausted, 0);
  // Aggregates count it apart: the rates are over the driven runs.
  const RunMetrics driven = ComputeMetrics(RunClosedLoop(CrossingScene(), predictor, o));
  const std::vector<AggregateRow> rows = Aggregate({driven, m});
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].runs, 1);
  EXPECT_EQ(rows[0].no_reference_runs, 1);
  EXPECT_DOUBLE_EQ(rows[0].mean_progress_m, driven.progress_m);
  EXPECT_NE(AggregateTable(rows).find("1 more run(s) not driven"), std::string::npos) << AggregateTable(rows);
  EXPECT_NE(AggregateCsv({m}).find(m.no_reference), std::string::npos);
  // A wider lane search finds the road: the same scene is driven.
  o.scene.lane_search_radius_m = 40.0;
  EXPECT_TRUE(RunClosedLoop(scene, predictor, o).no_reference.empty());
}

bool Finite(const EgoSample& e) {
  return std::isfinite(e.x) && std::isfinite(e.y) && std::isfinite(e.v) && std::isfinite(e.heading) &&
         std::isfinite(e.acceleration) && std::isfinite(e.steering);
}

TEST(SimClosedLoop, EveryRealSceneRunsWithoutCrashOrNaN) {
  auto predictor = predict::MakePredictor("lane-following");
  int runs = 0;
  io::ForEachScene(testing::SharedData(), {}, [&](const Scenario& scene) {
    SimOptions o;
    o.duration_s = 2.0;
    if (scene.source == "interaction") o.start_s = 0.9;  // 1 s observed + 3 s future
    o.planner.time_budget_s = 1.0;
    o.keep_cycle_details = false;
    const SimRun run = RunClosedLoop(scene, *predictor, o);
    EXPECT_EQ(run.ego.size(), run.cycles.size() + 1);
    EXPECT_GE(run.cycles.size(), 20u) << scene.id;
    for (const EgoSample& e : run.ego) EXPECT_TRUE(Finite(e)) << scene.id << " step " << e.step;
    const RunMetrics m = ComputeMetrics(run);
    EXPECT_FALSE(std::isnan(m.min_distance_m)) << scene.id;
    EXPECT_TRUE(std::isfinite(m.progress_m)) << scene.id;
    EXPECT_TRUE(std::isfinite(m.max_abs_jerk)) << scene.id;
    EXPECT_GE(m.progress_m, -0.5) << scene.id;
    EXPECT_EQ(MetricsJson(m).find("nan"), std::string::npos) << scene.id;
    ++runs;
    return runs < 6;  // the four AV2 scenes and the first two INTERACTION windows
  });
  EXPECT_GE(runs, 5);
}

TEST(SimRender, SnapshotsAndGifAreWrittenAndReadBack) {
  const Scenario scene = CrossingScene();
  ScriptedCrossingPredictor predictor;
  SimOptions o;
  o.start_s = 1.0;
  o.duration_s = 1.0;
  o.planner.time_budget_s = 2.0;
  const SimRun run = RunClosedLoop(scene, predictor, o);
  const std::string dir = ::testing::TempDir() + "/cogdrive_sim_render";
  std::filesystem::create_directories(dir);
  RunPictureOptions p;
  p.panel_px = 200;
  p.frame_px = 160;
  p.frame_every = 5;
  WriteSnapshotFigure(run, p, dir + "/snap.png");
  WriteAnimation(run, p, dir + "/run.gif");
  EXPECT_GT(std::filesystem::file_size(dir + "/snap.png"), 1000u);
  int err = 0;
  GifFileType* gif = DGifOpenFileName((dir + "/run.gif").c_str(), &err);
  ASSERT_NE(gif, nullptr) << GifErrorString(err);
  ASSERT_EQ(DGifSlurp(gif), GIF_OK);
  EXPECT_EQ(gif->SWidth, 160);
  EXPECT_EQ(gif->SHeight, 160);
  EXPECT_EQ(gif->ImageCount, 2);  // cycles 0 and 5 of 10
  DGifCloseFile(gif, &err);

  SimOptions no_details = o;
  no_details.keep_cycle_details = false;
  EXPECT_THROW(WriteAnimation(RunClosedLoop(scene, predictor, no_details), p, dir + "/x.gif"), ConfigError);
}

TEST(VizGif, PaletteKeepsFlatColoursExactly) {
  viz::GifAnimation gif(4, 2);
  std::vector<uint8_t> frame(4 * 2 * 3, 255);
  frame[0] = 200, frame[1] = 16, frame[2] = 40;  // pixel (0, 0): a saturated red-ish colour
  gif.AddFrame(frame, 10);
  EXPECT_THROW(gif.AddFrame(std::vector<uint8_t>(5), 10), ConfigError);
  const std::string path = ::testing::TempDir() + "/cogdrive_palette.gif";
  gif.Write(path);
  int err = 0;
  GifFileType* g = DGifOpenFileName(path.c_str(), &err);
  ASSERT_NE(g, nullptr);
  ASSERT_EQ(DGifSlurp(g), GIF_OK);
  const ColorMapObject* map = g->SColorMap;
  const GifColorType c0 = map->Colors[g->SavedImages[0].RasterBits[0]];
  const GifColorType c1 = map->Colors[g->SavedImages[0].RasterBits[1]];
  EXPECT_EQ(c0.Red, 200);
  EXPECT_EQ(c0.Green, 16);
  EXPECT_EQ(c0.Blue, 40);
  EXPECT_EQ(c1.Red, 255);
  EXPECT_EQ(c1.Green, 255);
  DGifCloseFile(g, &err);
  EXPECT_THROW(viz::GifAnimation(0, 10), ConfigError);
}

using testing::RunCli;

TEST(SimCli, RealSceneRunWritesMetricsConfigAndPictures) {
  if (std::string(COGDRIVE_CLI).empty()) GTEST_SKIP() << "module test binary: no CLI";
  const std::string dir = testing::TempDir("sim_cli_run");
  std::string text;
  ASSERT_EQ(RunCli("sim " + testing::Av2Dir(testing::kAv2Ids[3]) + " --predictor constant-velocity --duration 1 " +
                       "--target-speed 24520ce8=4,*=7.5 --frame-every 5 --out " + dir + " --no-progress",
                   &text),
            0)
      << text;
  std::ifstream summary_file(dir + "/summary.json");
  const auto summary = nlohmann::json::parse(summary_file);
  ASSERT_EQ(summary["runs"].size(), 1u);
  EXPECT_EQ(summary["runs"][0]["cycles"].get<int>(), 10);
  EXPECT_DOUBLE_EQ(summary["runs"][0]["target_speed_mps"].get<double>(), 7.5);
  EXPECT_EQ(summary["aggregate"][0]["planner"], "tree");
  std::ifstream config_file(dir + "/config.json");
  const auto config = nlohmann::json::parse(config_file);
  EXPECT_EQ(config["target_speed"], "24520ce8=4,*=7.5");
  EXPECT_EQ(config["variants"][0]["predictor"], "constant-velocity");
  const std::string run_dir = dir + "/" + testing::kAv2Ids[3] + "/constant-velocity+tree";
  EXPECT_TRUE(std::filesystem::exists(run_dir + "/metrics.json"));
  EXPECT_TRUE(std::filesystem::exists(run_dir + "/snapshots.png"));
  EXPECT_TRUE(std::filesystem::exists(run_dir + "/run.gif"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/summary.csv"));
}

TEST(SimCli, PlanExitsZeroOnAFallbackAndSaysWhatBlockedIt) {
  if (std::string(COGDRIVE_CLI).empty()) GTEST_SKIP() << "module test binary: no CLI";
  for (const char* id : testing::kAv2Ids) {
    std::string text;
    ASSERT_EQ(RunCli("plan " + testing::Av2Dir(id) + " --t 49 --predictor lane-following --json", &text), 0) << text;
    const auto j = nlohmann::json::parse(text.substr(text.find('{')));
    EXPECT_GE(j["ego_forecast_modes"].get<int>(), 1) << id;  // the ego's own forecast reached the planner
    if (j["fallback"] == "none") {
      EXPECT_FALSE(j.contains("blocker")) << text;
      if (j.contains("limiter")) {  // what holds the plan, when a row does
        EXPECT_TRUE(j["limiter"]["kind"] == "collision" || j["limiter"]["kind"] == "corridor") << text;
        EXPECT_LT(j["limiter"]["margin_m"].get<double>(), planner::kLimiterMarginM) << text;
      }
    } else {
      ASSERT_TRUE(j.contains("blocker")) << text;
      EXPECT_FALSE(j["blocker"]["kind"].get<std::string>().empty()) << text;
      EXPECT_FALSE(j.contains("limiter")) << text;
    }
  }
}

TEST(SimCli, MetricsRecordTheBudgetAndEveryFallbackCycle) {
  if (std::string(COGDRIVE_CLI).empty()) GTEST_SKIP() << "module test binary: no CLI";
  const std::string dir = testing::TempDir("sim_cli_budget");
  std::string text;
  ASSERT_EQ(RunCli("sim " + testing::Av2Dir(testing::kAv2Ids[0]) + " --predictor lane-following --duration 2 " +
                       "--target-speed 4 --pictures 0 --out " + dir + " --no-progress",
                   &text),
            0)
      << text;
  std::ifstream in(dir + "/" + testing::kAv2Ids[0] + "/lane-following+tree/metrics.json");
  const auto m = nlohmann::json::parse(in);
  EXPECT_EQ(m["budget"], "work: 200 QP iterations");
  ASSERT_EQ(m["blocked_cycles"].size(), m["fallbacks"].get<size_t>());
  int counted = 0;
  for (const auto& [kind, n] : m["blocker_kinds"].items()) counted += n.get<int>();
  EXPECT_EQ(counted, m["fallbacks"].get<int>());
  for (const auto& b : m["blocked_cycles"]) {
    EXPECT_FALSE(b["kind"].get<std::string>().empty());
    if (b["kind"] == "collision") {
      EXPECT_FALSE(b["agent"].get<std::string>().empty());
    }
  }
}

TEST(SimCli, ResumeReusesFinishedRuns) {
  if (std::string(COGDRIVE_CLI).empty()) GTEST_SKIP() << "module test binary: no CLI";
  const std::string dir = testing::TempDir("sim_cli_resume");
  const std::string args = "sim " + testing::Av2Dir(testing::kAv2Ids[3]) + " " + testing::Av2Dir(testing::kAv2Ids[2]) +
                           " --predictor constant-velocity --duration 0.5 --pictures 0 --no-progress --out " + dir;
  std::string text;
  ASSERT_EQ(RunCli(args, &text), 0) << text;
  // Mark one finished run: a resumed batch must take it from the file, not simulate it again.
  const std::string path = dir + "/" + testing::kAv2Ids[3] + "/constant-velocity+tree/metrics.json";
  nlohmann::json m;
  {
    std::ifstream in(path);
    m = nlohmann::json::parse(in);
  }
  m["min_distance_m"] = 123.25;
  std::ofstream(path) << m.dump();
  std::filesystem::remove_all(dir + "/" + testing::kAv2Ids[2]);  // this one is run again
  ASSERT_EQ(RunCli(args + " --resume", &text), 0) << text;
  std::ifstream summary_file(dir + "/summary.json");
  const auto summary = nlohmann::json::parse(summary_file);
  ASSERT_EQ(summary["runs"].size(), 2u);
  bool marked = false;
  for (const auto& r : summary["runs"]) marked = marked || r["min_distance_m"] == 123.25;
  EXPECT_TRUE(marked);
  EXPECT_TRUE(std::filesystem::exists(dir + "/" + testing::kAv2Ids[2] + "/constant-velocity+tree/metrics.json"));
  // A damaged file is an error naming it.
  std::ofstream(path) << "{\"scenario_id\": 3}";
  EXPECT_EQ(RunCli(args + " --resume", &text), 1);
  EXPECT_NE(text.find("metrics.json"), std::string::npos) << text;
  EXPECT_NE(text.find("scenario_id"), std::string::npos) << text;
}

TEST(SimCli, BadOptionsNameTheOption) {
  if (std::string(COGDRIVE_CLI).empty()) GTEST_SKIP() << "module test binary: no CLI";
  std::string text;
  EXPECT_EQ(RunCli("sim " + testing::Av2Dir(testing::kAv2Ids[3]) + " --target-speed fast --out " +
                       testing::TempDir("sim_cli_bad"),
                   &text),
            1);
  EXPECT_NE(text.find("--target-speed"), std::string::npos) << text;
  EXPECT_NE(text.find("fast"), std::string::npos) << text;
  EXPECT_EQ(RunCli("sim " + testing::Av2Dir(testing::kAv2Ids[3]) + " --planner greedy --out " +
                       testing::TempDir("sim_cli_bad"),
                   &text),
            1);
  EXPECT_NE(text.find("--planner"), std::string::npos) << text;
}

// What `make demo` runs, at its smallest: one generated scene, no real data folder.
TEST(SimCli, DemoRunsClosedLoopOnGeneratedScenes) {
  if (std::string(COGDRIVE_CLI).empty()) GTEST_SKIP() << "module test binary: no CLI";
  const std::string dir = testing::TempDir("sim_cli_demo");
  std::string text;
  ASSERT_EQ(RunCli("demo --scenes 1 --data " + dir + "/no_real_data --out " + dir, &text), 0) << text;
  EXPECT_NE(text.find("predictor"), std::string::npos) << text;  // the aggregate table
  std::ifstream summary_file(dir + "/generated/summary.json");
  const auto summary = nlohmann::json::parse(summary_file);
  EXPECT_EQ(summary["aggregate"].size(), 3u);  // three variants
  EXPECT_EQ(summary["runs"].size(), 3u);
}

// Across machines (issue 16): the same batch in 3 parts, merged, gives the report one run
// over every scene gives (every field but the timings); wrong merges are refused.
TEST(SimCli, ThreePartsMergedEqualTheWholeRun) {
  if (std::string(COGDRIVE_CLI).empty()) GTEST_SKIP() << "module test binary: no CLI";
  const std::string dir = testing::TempDir("sim_cli_parts");
  const std::string base = "sim " + testing::SharedData() + "/av2 --predictor lane-following --planner tree,single-mode "
                           "--duration 2 --pictures 0 --no-progress";
  std::string text;
  ASSERT_EQ(RunCli(base + " --out " + dir + "/whole", &text), 0) << text;
  std::string parts;
  for (int p = 0; p < 3; ++p) {
    ASSERT_EQ(RunCli(base + " --part " + std::to_string(p) + " --parts 3 --out " + dir + "/p" + std::to_string(p), &text), 0) << text;
    parts += " " + dir + "/p" + std::to_string(p);
  }
  ASSERT_EQ(RunCli("sim --merge" + parts + " --out " + dir + "/merged", &text), 0) << text;
  EXPECT_NE(text.find("merged 3 parts (8 runs)"), std::string::npos) << text;
  auto load = [](const std::string& path) {
    std::ifstream in(path);
    nlohmann::json j = nlohmann::json::parse(in);
    // Timings differ between any two runs (the *_ms fields, a budget blocker's "N QP
    // iterations, T ms"); nothing else may.
    for (const char* section : {"aggregate", "runs"})
      for (auto& row : j[section]) {
        for (auto it = row.begin(); it != row.end();)
          it = it.key().find("_ms") != std::string::npos ? row.erase(it) : std::next(it);
        if (row.contains("blocked_cycles"))
          for (auto& b : row["blocked_cycles"])
            if (b["kind"] == "budget") b.erase("detail");
      }
    return j;
  };
  const auto whole = load(dir + "/whole/summary.json"), merged = load(dir + "/merged/summary.json");
  ASSERT_EQ(whole["runs"].size(), 8u);
  EXPECT_EQ(merged["aggregate"], whole["aggregate"]);
  EXPECT_EQ(merged["runs"], whole["runs"]);
  // A part missing, or given twice, is an error naming it.
  EXPECT_NE(RunCli("sim --merge " + dir + "/p0 " + dir + "/p2 --out " + dir + "/bad", &text), 0);
  EXPECT_NE(text.find("part 1 of 3 is missing"), std::string::npos) << text;
  EXPECT_NE(RunCli("sim --merge " + dir + "/p0 " + dir + "/p0 --out " + dir + "/bad", &text), 0);
  EXPECT_NE(text.find("given twice"), std::string::npos) << text;
  EXPECT_NE(RunCli("sim --merge " + dir + "/whole --out " + dir + "/bad", &text), 0);
  EXPECT_NE(text.find("part.json"), std::string::npos) << text;
}

}  // namespace
}  // namespace cogdrive::sim
