// python/src/forecast.cpp — predictors, forecasts and scoring (cogdrive/predict/predictor.h,
// cogdrive/eval/evaluate.h) for the `cogdrive` Python package.
#include <filesystem>
#include <map>

#include "bindings.h"
#include "cogdrive/core/error.h"
#include "cogdrive/eval/evaluate.h"
#include "cogdrive/eval/predictions.h"
#include "cogdrive/eval/submission.h"

namespace cogdrive::python {

namespace {

// The shipped AV2-timed model: next to the installed package (wheel), else in the source tree.
std::string ShippedModel() {
  const std::string package_dir = py::module_::import("cogdrive").attr("__path__").cast<py::list>()[0].cast<std::string>();
  for (const std::string& p : {package_dir + "/models/cogdrive.pt", std::string(COGDRIVE_SOURCE_DIR) + "/models/cogdrive.pt"})
    if (std::filesystem::exists(p)) return p;
  throw ConfigError("Predictor", "'cogdrive': no shipped model (models/cogdrive.pt) found; give a checkpoint path");
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Forecast arrays: per agent, mode, step, `width` values from `get`.
template <class F>
py::array_t<double> ForecastArray(const JointForecast& f, std::vector<py::ssize_t> tail, F&& get) {
  const py::ssize_t a = f.agents.size(), k = f.NumModes(), t = f.NumSteps();
  py::ssize_t width = 1;
  for (auto d : tail) width *= d;
  std::vector<py::ssize_t> shape = {a, k, t};
  shape.insert(shape.end(), tail.begin(), tail.end());
  py::array_t<double> out = NewArray(shape);
  double* o = out.mutable_data();
  for (py::ssize_t i = 0; i < a; ++i)
    for (py::ssize_t j = 0; j < k; ++j)
      for (py::ssize_t s = 0; s < t; ++s) get(f.agents[i].modes[j][s], o + ((i * k + j) * t + s) * width);
  return out;
}

// Predictions of a Python object: a dict {scenario id: Forecast} (or a single Forecast).
// `focal`: if given, scenario id -> the forecast scene's focal track (the submission's
// probabilities when tracks carry their own).
eval::PredictionSet PredictionsFrom(const py::handle& obj, std::map<std::string, std::string>* focal = nullptr) {
  eval::PredictionSet set;
  auto note_focal = [&](const std::string& id, const Forecast& f) {
    if (focal && !f.scene->focal_track_id.empty()) (*focal)[id] = f.scene->focal_track_id;
  };
  if (py::isinstance<Forecast>(obj)) {
    const auto& f = obj.cast<const Forecast&>();
    set[f.scene->id] = eval::FromForecast(f.forecast);
    note_focal(f.scene->id, f);
    return set;
  }
  if (!py::isinstance<py::dict>(obj))
    throw ConfigError("predictions", "expected a path, a Predictor, a Forecast or a dict {scenario_id: Forecast}");
  for (const auto& [key, value] : obj.cast<py::dict>()) {
    if (!py::isinstance<Forecast>(value))
      throw ConfigError("predictions", "the value of '" + py::str(key).cast<std::string>() + "' is not a cogdrive.Forecast");
    const std::string id = py::str(key).cast<std::string>();
    set[id] = eval::FromForecast(value.cast<const Forecast&>().forecast);
    note_focal(id, value.cast<const Forecast&>());
  }
  return set;
}

eval::EvalOptions EvalOptionsFrom(int k, const std::string& targets, double miss_threshold_m) {
  eval::EvalOptions o;
  o.k = k;
  const auto t = eval::ParseEvalTargets(targets);
  if (!t) throw ConfigError("targets", "expected focal, scored or all, got '" + targets + "'");
  o.targets = *t;
  o.miss_threshold_m = miss_threshold_m;
  return o;
}

// evaluate(): `scenarios` is a path (read as `cogdrive eval` reads it) or Scenario objects.
py::object Evaluate(const py::object& predictions, const py::object& scenarios, int k, const std::string& targets,
                    double miss_threshold_m) {
  const eval::EvalOptions options = EvalOptionsFrom(k, targets, miss_threshold_m);
  std::unique_ptr<eval::PredictionSource> source;
  std::shared_ptr<Predictor> predictor;
  if (IsPathLike(predictions)) {
    const std::string path = PathArg(predictions);
    py::gil_scoped_release release;
    source = std::make_unique<eval::FileSource>(path);
  } else if (py::isinstance<Predictor>(predictions)) {
    predictor = predictions.cast<std::shared_ptr<Predictor>>();
    source = std::make_unique<eval::PredictorSource>(*predictor->impl, options.targets);
  } else {
    source = std::make_unique<eval::FileSource>(PredictionsFrom(predictions), "predictions");
  }
  std::unique_lock<std::mutex> lock;
  if (predictor) lock = std::unique_lock<std::mutex>(predictor->mutex);
  eval::EvalReport report;
  if (IsPathLike(scenarios)) {
    const std::string path = PathArg(scenarios);
    py::gil_scoped_release release;
    report = eval::EvaluateDataset(path, io::LoadOptions{}, options, *source);
  } else {
    std::vector<ScenePtr> keep;
    if (py::isinstance<Scenario>(scenarios)) keep.push_back(scenarios.cast<ScenePtr>());
    else
      for (const auto& s : scenarios) keep.push_back(s.cast<ScenePtr>());
    std::vector<const Scenario*> scenes;
    for (const auto& s : keep) scenes.push_back(s.get());
    py::gil_scoped_release release;
    report = eval::EvaluateScenes(scenes, options, *source);
  }
  return JsonToPython(eval::ReportJson(report));
}

// write_submission(): the AV2 challenge parquet file of `predictions` (a file or forecasts).
py::dict WriteSubmission(const py::object& predictions, const py::object& path_obj, const std::string& codec) {
  eval::SubmissionOptions options;
  if (codec == "none") options.codec = io::parquet::WriteCodec::kUncompressed;
  else if (codec != "snappy") throw ConfigError("codec", "expected snappy or none, got '" + codec + "'");
  const std::string path = PathArg(path_obj);
  eval::PredictionSet set;
  if (IsPathLike(predictions)) {
    const std::string source = PathArg(predictions);
    py::gil_scoped_release release;
    set = eval::LoadPredictions(source);
  } else {
    set = PredictionsFrom(predictions, &options.focal_track_ids);
  }
  eval::SubmissionSummary summary;
  {
    py::gil_scoped_release release;
    summary = eval::WriteSubmission(path, set, options);
  }
  return py::dict(py::arg("num_scenarios") = summary.num_scenarios, py::arg("num_tracks") = summary.num_tracks,
                  py::arg("num_rows") = summary.num_rows, py::arg("bytes") = summary.bytes);
}

}  // namespace

Forecast Predictor::Predict(const ScenePtr& scene, int step, const std::string& ego,
                            const std::vector<std::string>& tracks, int horizon) {
  predict::PredictionRequest request;
  request.scenario = scene.get();
  request.current_step = ResolveObservedStep(*scene, step, "t");
  request.track_ids = tracks;
  request.ego_id = ego;
  const int future = scene->num_timesteps - 1 - request.current_step;
  request.horizon_steps = horizon > 0 ? horizon : (future > 0 ? future : 60);
  request.horizon_steps = predict::ClampHorizon(*impl, request.horizon_steps);
  Forecast out;
  out.scene = scene;
  {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(mutex);
    out.forecast = impl->Predict(request);
  }
  return out;
}

std::shared_ptr<Predictor> MakePredictor(const std::string& spec, int threads, const std::string& device,
                                         const predict::RouteCompletionOptions& routes) {
  auto p = std::make_shared<Predictor>();
  p->spec = spec;
  predict::PredictorSpec made{spec, "", device, threads};
  if (spec == "cogdrive" || EndsWith(spec, ".pt")) {
    made.checkpoint = spec == "cogdrive" ? ShippedModel() : spec;
    if (!predict::CheckpointsSupported())
      throw ConfigError("Predictor", "'" + spec + "': this build has no model support (LibTorch)");
    if (!std::filesystem::exists(made.checkpoint)) throw InputError(made.checkpoint, "", "checkpoint not found");
  }
  py::gil_scoped_release release;
  p->impl = predict::WithLaneRoutes(predict::MakePredictor(made), routes);
  return p;
}

void BindForecast(py::module_& m) {
  py::class_<Forecast>(m, "Forecast",
      "A joint K-mode forecast (cogdrive/core/forecast.h): mode k of every agent is one joint "
      "future with probability probabilities[k]; step t is (t + 1) * dt_s after origin_step.")
      .def_property_readonly("probabilities", [](const Forecast& f) {
        return py::array_t<double>(f.forecast.mode_probabilities.size(), f.forecast.mode_probabilities.data());
      }, "float64 [K], summing to 1")
      .def_property_readonly("agent_probabilities", [](const Forecast& f) {
        const auto& jf = f.forecast;
        py::array_t<double> out({static_cast<py::ssize_t>(jf.agents.size()), static_cast<py::ssize_t>(jf.NumModes())});
        auto o = out.mutable_unchecked<2>();
        for (size_t a = 0; a < jf.agents.size(); ++a) {
          const auto& p = jf.agents[a].Probabilities(jf.mode_probabilities);
          for (size_t k = 0; k < p.size(); ++k) o(a, k) = p[k];
        }
        return out;
      }, "float64 [A, K]: each agent's own probability of its modes (the joint ones where the "
         "predictor gives none), each row summing to 1")
      .def_property_readonly("track_ids", [](const Forecast& f) {
        std::vector<std::string> v;
        for (const auto& a : f.forecast.agents) v.push_back(a.id);
        return v;
      }, "list[str] [A]")
      .def_property_readonly("trajectories", [](const Forecast& f) {
        return ForecastArray(f.forecast, {2}, [](const ForecastState& s, double* o) { o[0] = s.x, o[1] = s.y; });
      }, "float64 [A, K, T, 2]: positions, map frame, m")
      .def_property_readonly("headings", [](const Forecast& f) {
        return ForecastArray(f.forecast, {}, [](const ForecastState& s, double* o) { o[0] = s.heading; });
      }, "float64 [A, K, T]: rad")
      .def_property_readonly("covariances", [](const Forecast& f) {
        return ForecastArray(f.forecast, {2, 2}, [](const ForecastState& s, double* o) {
          o[0] = s.cov_xx, o[1] = o[2] = s.cov_xy, o[3] = s.cov_yy;
        });
      }, "float64 [A, K, T, 2, 2]: position covariance, m^2 (zeros from predictors without one)")
      .def_property_readonly("dt_s", [](const Forecast& f) { return f.forecast.dt_s; })
      .def_property_readonly("origin_step", [](const Forecast& f) { return f.forecast.origin_step; })
      .def_property_readonly("scenario_id", [](const Forecast& f) { return f.scene->id; })
      .def("__repr__", [](const Forecast& f) {
        return "<cogdrive.Forecast " + f.scene->id + " step " + std::to_string(f.forecast.origin_step) + ": " +
               std::to_string(f.forecast.agents.size()) + " agents x " + std::to_string(f.forecast.NumModes()) +
               " modes x " + std::to_string(f.forecast.NumSteps()) + " steps>";
      });

  py::class_<Predictor, std::shared_ptr<Predictor>>(m, "Predictor",
      "Predictor(spec, threads=2, device='cpu', route_modes=0, route_threshold_m=1.0): spec is "
      "'constant-velocity', 'lane-following', 'cogdrive' (the shipped model) or a checkpoint path "
      "(*.pt) written by `cogdrive train`; route_modes > 0 completes each agent's least probable "
      "modes with lane-following routes it has no mode for (`--route-modes`, docs/MODEL.md section 11).")
      .def(py::init([](const py::object& spec, int threads, const std::string& device, int route_modes,
                       double route_threshold_m) {
             return MakePredictor(PathArg(spec), threads, device, {route_modes, route_threshold_m});
           }), py::arg("spec"), py::arg("threads") = 2, py::arg("device") = "cpu", py::arg("route_modes") = 0,
           py::arg("route_threshold_m") = 1.0)
      .def("predict", [](Predictor& p, const ScenePtr& scene, int t, const std::string& ego,
                         const std::vector<std::string>& tracks, int horizon) {
        return p.Predict(scene, t, ego, tracks, horizon);
      }, py::arg("scenario"), py::arg("t") = -1, py::arg("ego") = "", py::arg("tracks") = std::vector<std::string>{},
         py::arg("horizon") = 0,
         "Forecast from observed step t (-1: the last observed) of `tracks` (empty: every track "
         "valid at t), conditioned on the planning ego `ego` (empty: the scene's default), over "
         "`horizon` steps (0: the scene's remaining steps, capped at the model's).")
      .def_property_readonly("name", [](const Predictor& p) { return p.impl->Name(); })
      .def_property_readonly("spec", [](const Predictor& p) { return p.spec; })
      .def_property_readonly("max_horizon_steps", [](const Predictor& p) { return p.impl->MaxHorizonSteps(); })
      .def("__repr__", [](const Predictor& p) { return "<cogdrive.Predictor " + p.spec + ">"; });

  m.def("evaluate", &Evaluate, py::arg("predictions"), py::arg("scenarios"), py::arg("k") = 6,
        py::arg("targets") = "focal", py::arg("miss_threshold_m") = 2.0,
        "Scores predictions against the scenes' ground truth; returns the dict `cogdrive eval "
        "--json` prints. predictions: a predictions file (JSON), a Predictor (asked as `eval "
        "--predictor` asks), a Forecast, or a dict {scenario_id: Forecast}. scenarios: a file or "
        "folder (read as `cogdrive eval` reads it), a Scenario, or a list of them.");
  m.def("write_submission", &WriteSubmission, py::arg("predictions"), py::arg("path"), py::arg("codec") = "snappy",
        "Writes the Argoverse 2 challenge submission (av2-api's ChallengeSubmission.to_parquet "
        "layout: one row per scenario, track and mode) atomically. predictions: a Forecast, a dict "
        "{scenario_id: Forecast}, or a predictions file (JSON or parquet). codec: snappy | none. "
        "Returns {num_scenarios, num_tracks, num_rows, bytes}.");
  m.def("predictor_names", &predict::PredictorNames, "built-in predictor names");
#ifdef COGDRIVE_HAVE_TORCH
  m.attr("HAS_MODEL") = true;
#else
  m.attr("HAS_MODEL") = false;
#endif
}

}  // namespace cogdrive::python
