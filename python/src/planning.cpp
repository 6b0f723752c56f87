// python/src/planning.cpp — planning, closed-loop simulation and pictures
// (cogdrive/planner/planner.h, cogdrive/sim/closed_loop.h, cogdrive/viz/scene_render.h) for
// the `cogdrive` Python package.
#include <algorithm>
#include <filesystem>
#include <string>
#include <type_traits>

#include "bindings.h"
#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/planner/planner.h"
#include "cogdrive/planner/scenario_problem.h"
#include "cogdrive/sim/batch.h"
#include "cogdrive/sim/closed_loop.h"
#include "cogdrive/sim/metrics.h"
#include "cogdrive/sim/plan_step.h"
#include "cogdrive/sim/render.h"
#include "cogdrive/viz/canvas.h"
#include "cogdrive/viz/scene_render.h"

namespace cogdrive::python {

namespace {

// One planning cycle's answer (ego, problem planned against, summary) with its scene and step.
struct PlanResult : sim::StepPlan {
  ScenePtr scene;
  int step = 0;
};

struct PyPlanner {
  explicit PyPlanner(const planner::PlannerOptions& o) : impl(o), options(o) {}
  planner::Planner impl;
  planner::PlannerOptions options;
  std::mutex mutex;
};

// Columns of every trajectory array.
const char* const kTrajectoryColumns[] = {"t", "x", "y", "v", "heading", "acceleration", "steering", "jerk", "steering_rate"};

py::array_t<double> TrajectoryArray(const planner::Trajectory& traj) {
  py::array_t<double> a = NewArray({static_cast<py::ssize_t>(traj.size()), 9});
  auto r = a.mutable_unchecked<2>();
  for (size_t i = 0; i < traj.size(); ++i) {
    const auto& p = traj[i];
    const double v[9] = {p.t, p.x, p.y, p.v, p.heading, p.acceleration, p.steering, p.jerk, p.steering_rate};
    for (int c = 0; c < 9; ++c) r(i, c) = v[c];
  }
  return a;
}

PlanResult Plan(PyPlanner& p, const ScenePtr& scene, int t, const py::object& predictor_obj, const py::object& forecast_obj,
                const std::string& ego, double target_speed, bool keep_parked) {
  const int step = ResolveObservedStep(*scene, t, "t");
  planner::ScenarioProblemOptions problem_options;
  problem_options.ego_id = ego;
  problem_options.target_speed_mps = target_speed;
  const Forecast* forecast = nullptr;
  std::shared_ptr<Predictor> predictor;
  if (!forecast_obj.is_none()) {
    if (!predictor_obj.is_none()) throw ConfigError("plan", "give predictor or forecast, not both");
    forecast = &forecast_obj.cast<const Forecast&>();
    if (forecast->scene->id != scene->id)
      throw ConfigError("forecast", "made on scene " + forecast->scene->id + ", planning scene " + scene->id);
  } else {
    predictor = predictor_obj.is_none() ? MakePredictor("lane-following", 0, "cpu")
                                        : predictor_obj.cast<std::shared_ptr<Predictor>>();
  }
  PlanResult result;
  result.scene = scene;
  result.step = step;
  py::gil_scoped_release release;
  std::unique_lock<std::mutex> predictor_lock;
  if (predictor) predictor_lock = std::unique_lock<std::mutex>(predictor->mutex);
  std::lock_guard<std::mutex> lock(p.mutex);
  std::string why;
  auto planned = sim::PlanAtStep(*scene, step, predictor ? predictor->impl.get() : nullptr,
                                 forecast ? &forecast->forecast : nullptr, problem_options, p.impl, &why,
                                 keep_parked);
  if (!planned)
    throw InputError(scene->source_path, "plan", "scene " + scene->id + " step " + std::to_string(step) + ": no planning problem: " + why);
  static_cast<sim::StepPlan&>(result) = std::move(*planned);
  return result;
}

py::object Simulate(const ScenePtr& scene, const py::object& predictor_obj, const std::string& planner_name,
                    const std::string& agents, const py::object& start_s, const py::object& duration_s,
                    double target_speed, const std::string& ego, const std::string& route_source,
                    const py::object& pictures_obj, const py::object& planner_options, const py::object& config) {
  const std::string pictures = pictures_obj.is_none() ? std::string() : PathArg(pictures_obj);
  sim::SimOptions o;
  // The config first (as `cogdrive sim --config`), then the arguments given beside it.
  if (!config.is_none()) {
    if (!planner_options.is_none() && config.contains("planner"))
      throw ConfigError("simulate", "give planner_options or config[\"planner\"], not both");
    const std::string text = py::module_::import("json").attr("dumps")(config).cast<std::string>();
    sim::ApplyConfigText(text, "simulate(config=...)", &o);
  }
  o.ego_id = ego;
  if (!start_s.is_none()) o.start_s = start_s.cast<double>();
  if (!duration_s.is_none()) o.duration_s = duration_s.cast<double>();
  o.target_speed_mps = target_speed;
  o.variant = sim::ParsePlannerVariant(planner_name, "planner");
  o.agents = sim::ParseAgentPolicy(agents, "agents");
  o.route_source = sim::ParseRouteSource(route_source, "route_source");
  if (!planner_options.is_none()) o.planner = planner_options.cast<planner::PlannerOptions>();
  o.keep_cycle_details = !pictures.empty();
  std::shared_ptr<Predictor> predictor = py::isinstance<py::str>(predictor_obj)
                                             ? MakePredictor(predictor_obj.cast<std::string>(), 2, "cpu")
                                             : predictor_obj.cast<std::shared_ptr<Predictor>>();
  std::string metrics;
  {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(predictor->mutex);
    const sim::SimRun run = sim::RunClosedLoop(*scene, *predictor->impl, o);
    if (!pictures.empty() && run.no_reference.empty()) {  // an undriven run has nothing to draw
      std::filesystem::create_directories(pictures);
      sim::WriteSnapshotFigure(run, {}, pictures + "/snapshots.png");
      sim::WriteAnimation(run, {}, pictures + "/run.gif");
      WriteFileAtomic(pictures + "/trace.csv", sim::TraceCsv(run));
    }
    metrics = sim::MetricsJson(sim::ComputeMetrics(run));
  }
  return JsonToPython(metrics);
}

void Render(const ScenePtr& scene, const py::object& path_obj, int t, bool future, double half_width,
            const py::object& forecast_obj, const py::object& plan_obj, const std::string& title) {
  viz::SceneRenderOptions o;
  o.step = t;
  o.draw_future = future;
  o.half_width_m = half_width;
  o.title = title;
  const PlanResult* plan = plan_obj.is_none() ? nullptr : &plan_obj.cast<const PlanResult&>();
  const Forecast* forecast = forecast_obj.is_none() ? nullptr : &forecast_obj.cast<const Forecast&>();
  if (plan && forecast) throw ConfigError("render", "give forecast or plan, not both (a plan draws its forecast)");
  const std::string path = PathArg(path_obj);
  if (plan) o.step = plan->step;
  if (forecast) o.step = forecast->forecast.origin_step;
  py::gil_scoped_release release;
  viz::Canvas canvas;
  viz::DrawScene(canvas, *scene, o);
  std::vector<viz::LegendEntry> legend;
  if (plan) {
    planner::TrajectoryTree tree = plan->summary.tree;
    if (tree.root.empty()) tree.root = plan->summary.execute;  // a fallback: its trajectory
    sim::DrawPlanOverlay(canvas, *scene, plan->step, plan->problem.corridor, plan->problem.forecast, tree);
    legend = sim::PlanLegend();
  } else if (forecast) {
    viz::DrawJointForecast(canvas, *scene, o.step, forecast->forecast);
  }
  viz::DrawSceneAnnotations(canvas, *scene, o, legend);
  canvas.WritePng(path);
}

// The fields of an options struct (core/fields.h) that Python can hold: numbers, bools and
// strings (an enum such as PlannerOptions::backend is left to the config files).
template <class V>
constexpr bool kPythonField = std::is_arithmetic_v<V> || std::is_same_v<V, std::string>;

// Every top-level field of T as a read-write property, and fields() / set(name, value) for
// all of them, nested ones by their dotted config name ("weights.jerk"): the one field list
// the config files use, so a new option reaches Python without another list here.
template <class T, class Cls>
void BindFields(Cls& cls) {
  T probe;
  probe.ForEachField([&](const char* name, auto& probe_value) {
    using V = std::decay_t<decltype(probe_value)>;
    const std::string key = name;
    if constexpr (kPythonField<V>) {
      if (key.find('.') != std::string::npos) return;
      cls.def_property(
          name,
          [key](const T& o) {
            V out{};
            o.ForEachField([&](const char* k, const auto& v) {
              if constexpr (std::is_same_v<std::decay_t<decltype(v)>, V>)
                if (key == k) out = v;
            });
            return out;
          },
          [key](T& o, V value) {
            o.ForEachField([&](const char* k, auto& v) {
              if constexpr (std::is_same_v<std::decay_t<decltype(v)>, V>)
                if (key == k) v = value;
            });
          });
    }
  });
  cls.def("fields", [](const T& o) {
    py::dict out;
    o.ForEachField([&](const char* k, const auto& v) {
      if constexpr (kPythonField<std::decay_t<decltype(v)>>) out[k] = v;
    });
    return out;
  }, "dict: every option by its config-file name (nested ones dotted, e.g. 'weights.jerk')");
  cls.def("set", [](T& o, const std::string& key, py::object value) {
    bool found = false;
    o.ForEachField([&](const char* k, auto& v) {
      using V = std::decay_t<decltype(v)>;
      if constexpr (kPythonField<V>) {
        if (key != k) return;
        found = true;
        try {
          v = value.cast<V>();
        } catch (const py::cast_error&) {
          const char* what = std::is_same_v<V, bool> ? "true or false"
                             : std::is_same_v<V, std::string> ? "a string"
                             : std::is_integral_v<V> ? "an integer" : "a number";
          throw ConfigError(key, std::string("expected ") + what + ", got " + std::string(py::str(value)));
        }
      }
    });
    if (!found) throw ConfigError(key, "no such option (fields() lists them)");
  }, py::arg("name"), py::arg("value"), "Sets one option by its config-file name; raises ConfigError for an unknown name or a wrong type.");
}

void BindPlannerOptions(py::module_& m) {
  py::class_<planner::VehicleLimits> limits(m, "VehicleLimits", "The ego's limits (SI units, rad; cogdrive/planner/vehicle.h).");
  limits.def(py::init<>());
  BindFields<planner::VehicleLimits>(limits);
  py::class_<planner::PlannerOptions> options(m, "PlannerOptions",
      "The trajectory-tree planner's options (cogdrive/planner/planner.h; defaults as there: a "
      "wall-clock budget of time_budget_s; set time_budget_s = 0 and work_budget_qp_iterations "
      "for a deterministic budget). Every top-level option is a property; nested ones through "
      "set('weights.jerk', 8.0) and fields().");
  options.def(py::init<>()).def_readwrite("limits", &planner::PlannerOptions::limits);
  BindFields<planner::PlannerOptions>(options);
}

void BindPlanResult(py::module_& m) {
  py::class_<PlanResult>(m, "PlanResult",
      "One planning cycle. Trajectories are float64 [N, 9] arrays with the columns "
      "TRAJECTORY_COLUMNS (t s, x y m, v m/s, heading rad, acceleration m/s^2, steering rad, "
      "jerk m/s^3, steering_rate rad/s), map frame. A fallback is a result (status, fallback), "
      "not an error.")
      .def_property_readonly("status", [](const PlanResult& r) { return planner::ToString(r.summary.status); })
      .def_property_readonly("fallback", [](const PlanResult& r) { return planner::ToString(r.summary.fallback); })
      .def_property_readonly("used_fallback", [](const PlanResult& r) { return r.summary.used_fallback(); })
      .def_property_readonly("verified_safe", [](const PlanResult& r) { return r.summary.verified_safe; })
      .def_property_readonly("blocker", [](const PlanResult& r) { return r.summary.blocker.kind.empty() ? std::string() : r.summary.blocker.Describe(); })
      .def_property_readonly("limiter", [](const PlanResult& r) { return r.summary.limiter.DescribeLimit(); })
      .def_property_readonly("message", [](const PlanResult& r) { return r.summary.message; })
      .def_property_readonly("root", [](const PlanResult& r) { return TrajectoryArray(r.summary.tree.root); },
                             "[N, 9]: t = 0 .. branch time, safe against every mode")
      .def_property_readonly("branches", [](const PlanResult& r) {
        py::list out;
        for (const auto& b : r.summary.tree.branches)
          out.append(py::dict(py::arg("modes") = b.modes, py::arg("probability") = b.probability,
                              py::arg("states") = TrajectoryArray(b.states)));
        return out;
      }, "list of {modes, probability, states [N, 9]}: one branch per kept forecast mode")
      .def_property_readonly("execute", [](const PlanResult& r) { return TrajectoryArray(r.summary.execute); },
                             "[N, 9]: what to execute (root + most probable branch, or the fallback)")
      .def_property_readonly("cost", [](const PlanResult& r) { return r.summary.cost; })
      .def_property_readonly("sqp_iterations", [](const PlanResult& r) { return r.summary.sqp_iterations; })
      .def_property_readonly("qp_iterations", [](const PlanResult& r) { return r.summary.qp_iterations; })
      .def_property_readonly("qp_rows", [](const PlanResult& r) { return r.summary.qp_rows; })
      .def_property_readonly("warm_started", [](const PlanResult& r) { return r.summary.warm_started; })
      .def_property_readonly("budget_exhausted", [](const PlanResult& r) { return r.summary.budget_exhausted; })
      .def_property_readonly("sharp_retry", [](const PlanResult& r) { return r.summary.sharp_retry; },
                             "solved again with weights.jerk after the smooth solve (smooth_jerk_weight) ended infeasible")
      .def_property_readonly("planned_stop", [](const PlanResult& r) { return r.summary.planned_stop; },
                             "the plan is the last-resort stop (stop_candidate): no plan towards the desired speed met the constraints")
      .def_property_readonly("solve_time_s", [](const PlanResult& r) { return r.summary.total_time_s; })
      .def_property_readonly("ego_id", [](const PlanResult& r) { return r.ego_id; })
      .def_property_readonly("step", [](const PlanResult& r) { return r.step; })
      .def_property_readonly("agent_ids", [](const PlanResult& r) {
        std::vector<std::string> v;
        for (const auto& a : r.problem.forecast.agents) v.push_back(a.id);
        return v;
      }, "the agents planned against")
      .def_property_readonly("corridor", [](const PlanResult& r) {
        const planner::Corridor& c = r.problem.corridor;
        return py::dict(py::arg("centerline") = PolylineArray(c.centerline), py::arg("left") = PolylineArray(c.left_boundary),
                        py::arg("right") = PolylineArray(c.right_boundary));
      }, "{centerline, left, right}: [n, 2] each")
      .def("__repr__", [](const PlanResult& r) {
        return "<cogdrive.PlanResult " + std::string(planner::ToString(r.summary.status)) + ", " +
               std::to_string(r.summary.tree.branches.size()) + " branches>";
      });
}

}  // namespace

void BindPlanning(py::module_& m) {
  BindPlannerOptions(m);
  BindPlanResult(m);
  py::list columns;
  for (const char* c : kTrajectoryColumns) columns.append(c);
  m.attr("TRAJECTORY_COLUMNS") = py::tuple(columns);
  py::class_<PyPlanner>(m, "Planner",
      "Planner(options=None): the trajectory-tree planner. plan() forecasts the agents near the "
      "ego (or takes a Forecast), builds the problem from the map's lane route and plans one "
      "cycle; successive calls on one Planner warm-start from the previous plan (reset() forgets it).")
      .def(py::init([](const py::object& options) {
             return std::make_unique<PyPlanner>(options.is_none() ? planner::PlannerOptions{}
                                                                  : options.cast<planner::PlannerOptions>());
           }), py::arg("options") = py::none())
      .def("plan", &Plan, py::arg("scenario"), py::arg("t") = -1, py::arg("predictor") = py::none(),
           py::arg("forecast") = py::none(), py::arg("ego") = "", py::arg("target_speed") = -1.0,
           py::arg("keep_parked") = true,
           "One cycle at observed step t (-1: last observed). predictor: a Predictor (default "
           "lane-following) or forecast: a Forecast made at t that includes the ego (its own modes "
           "are the nominal). target_speed m/s (< 0: the ego's speed clamped to [3, the lane's limit], or to [8, 15] where the map has none). "
           "keep_parked: the predictor's forecast keeps parked cars standing, as `cogdrive plan` does (a given forecast is used as it is).")
      .def("reset", [](PyPlanner& p) { p.impl.Reset(); })
      .def_property_readonly("options", [](const PyPlanner& p) { return p.options; });
  m.def("simulate", &Simulate, py::arg("scenario"), py::arg("predictor") = "lane-following", py::arg("planner") = "tree",
        py::arg("agents") = "log", py::arg("start_s") = py::none(), py::arg("duration_s") = py::none(),
        py::arg("target_speed") = -1.0, py::arg("ego") = "", py::arg("route_source") = "log",
        py::arg("pictures") = py::none(), py::arg("planner_options") = py::none(), py::arg("config") = py::none(),
        "A closed-loop run as `cogdrive sim` makes it (same defaults, deterministic budget); returns "
        "its metrics.json as a dict. start_s / duration_s: None is the config's or 4.0 / 6.0 s. "
        "pictures: a folder for snapshots.png, run.gif and trace.csv (the run step by step, as "
        "cogdrive sim writes it). config: a dict of what a `cogdrive sim --config` file holds "
        "({\"planner\": {...}, \"idm\": {...}, \"scene\": {...}, \"start_s\": ...}; docs/SIM.md); "
        "the other arguments given beside it win.");
  m.def("render", &Render, py::arg("scenario"), py::arg("path"), py::arg("t") = -1, py::arg("future") = false,
        py::arg("half_width") = 0.0, py::arg("forecast") = py::none(), py::arg("plan") = py::none(),
        py::arg("title") = "",
        "Draws the scene at step t (-1: last observed; a forecast's or plan's own step when given) "
        "to a PNG, with a Forecast's modes or a PlanResult's corridor, forecast and tree.");
}

}  // namespace cogdrive::python
