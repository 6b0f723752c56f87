// python/src/bindings.h — shared pieces of the `cogdrive` Python extension (_cogdrive).
//
// Conventions of every binding: arrays are numpy float64 (int64 ids and timestamps, bool
// masks) in the scenario's map frame, metres, radians, seconds, m/s; shapes are documented on
// each property. Long calls (loading, predicting, planning, simulating, scoring, rendering)
// release the GIL. C++ errors become cogdrive.Error / InputError / ConfigError carrying the
// C++ message (file, field, what was expected).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <mutex>
#include <string>

#include "cogdrive/core/forecast.h"
#include "cogdrive/core/geometry.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/predict/predictor.h"
#include "cogdrive/predict/route_completion.h"

namespace cogdrive::python {

namespace py = pybind11;

// A scene shared between Python objects (a forecast or plan keeps its scene alive).
using ScenePtr = std::shared_ptr<const Scenario>;

// A forecast with the scene it was made on (its origin step is a step of that scene).
struct Forecast {
  JointForecast forecast;
  ScenePtr scene;
};

// A predictor behind a mutex: one Python object may be used from several threads.
struct Predictor {
  std::unique_ptr<predict::Predictor> impl;
  std::string spec;  // what the user named: a built-in name or a checkpoint path
  std::mutex mutex;
  // The forecast of `tracks` (empty: every track valid at `step`) from observed step `step`
  // over `horizon` steps (<= 0: the scene's future steps, else 60; capped at the predictor's
  // maximum), conditioned on `ego` (empty: the scene's default). Releases the GIL.
  Forecast Predict(const ScenePtr& scene, int step, const std::string& ego,
                   const std::vector<std::string>& tracks, int horizon);
};
// Makes a predictor from a name ("constant-velocity", "lane-following", "cogdrive" = the
// shipped model) or a checkpoint path (*.pt). Throws ConfigError for an unknown name.
std::shared_ptr<Predictor> MakePredictor(const std::string& spec, int threads, const std::string& device,
                                         const predict::RouteCompletionOptions& routes = {});

// numpy helpers: a new C-contiguous float64 array of `shape` filled with `fill`.
py::array_t<double> NewArray(const std::vector<py::ssize_t>& shape, double fill = 0.0);
// The step a call means: `step` when >= 0, else the scene's last observed step; checked.
int ResolveObservedStep(const Scenario& scene, int step, const char* field);
// A path argument: str or os.PathLike (os.fspath), as a string.
std::string PathArg(const py::handle& obj);
// A polyline as float64 [n, 2].
py::array_t<double> PolylineArray(const Polyline& line);
// Whether a Python argument is a path (str or os.PathLike).
bool IsPathLike(const py::handle& obj);
// json.loads(text): a C++ JSON report as the same Python dict.
py::object JsonToPython(const std::string& text);

void BindScene(py::module_& m);
void BindForecast(py::module_& m);
void BindPlanning(py::module_& m);

}  // namespace cogdrive::python
