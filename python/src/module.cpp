// python/src/module.cpp — the `cogdrive._cogdrive` extension: exceptions, helpers, scenes and
// maps (cogdrive/core/scenario.h, cogdrive/map/map.h, cogdrive/io/dataset.h).
#include <chrono>
#include <cmath>
#include <limits>
#include <type_traits>

#include "bindings.h"
#include "cogdrive/core/error.h"
#include "cogdrive/io/dataset.h"
#include "cogdrive/map/map.h"
#ifdef COGDRIVE_HAVE_TORCH
#include "cogdrive/model/model_predictor.h"
#endif

namespace cogdrive::python {

py::array_t<double> NewArray(const std::vector<py::ssize_t>& shape, double fill) {
  py::array_t<double> a(shape);
  std::fill(a.mutable_data(), a.mutable_data() + a.size(), fill);
  return a;
}

int ResolveObservedStep(const Scenario& scene, int step, const char* field) {
  const int resolved = step < 0 ? scene.num_observed - 1 : step;
  if (resolved < 0 || resolved >= scene.num_timesteps)
    throw ConfigError(field, "step " + std::to_string(resolved) + " outside scene " + scene.id + "'s steps [0, " +
                                 std::to_string(scene.num_timesteps) + ")");
  return resolved;
}

std::string PathArg(const py::handle& obj) {
  return py::str(py::module_::import("os").attr("fspath")(obj)).cast<std::string>();
}

py::array_t<double> PolylineArray(const Polyline& line) {
  py::array_t<double> a = NewArray({static_cast<py::ssize_t>(line.size()), 2});
  auto r = a.mutable_unchecked<2>();
  for (size_t i = 0; i < line.size(); ++i) r(i, 0) = line[i].x, r(i, 1) = line[i].y;
  return a;
}

bool IsPathLike(const py::handle& obj) { return py::isinstance<py::str>(obj) || py::hasattr(obj, "__fspath__"); }

py::object JsonToPython(const std::string& text) { return py::module_::import("json").attr("loads")(text); }

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();


// Per-track, per-step arrays of a scene; `width` values per state (NaN where invalid).
template <class F>
py::array_t<double> StateArray(const Scenario& s, int width, F&& get) {
  std::vector<py::ssize_t> shape = {static_cast<py::ssize_t>(s.tracks.size()), s.num_timesteps};
  if (width > 1) shape.push_back(width);
  py::array_t<double> a = NewArray(shape, kNaN);
  double* out = a.mutable_data();
  for (size_t i = 0; i < s.tracks.size(); ++i)
    for (int t = 0; t < s.num_timesteps; ++t) {
      const AgentState& st = s.tracks[i].states[t];
      if (st.valid) get(st, out + (i * s.num_timesteps + t) * width);
    }
  return a;
}

std::vector<std::shared_ptr<Scenario>> Shared(std::vector<Scenario> scenes) {
  std::vector<std::shared_ptr<Scenario>> out;
  out.reserve(scenes.size());
  for (auto& s : scenes) out.push_back(std::make_shared<Scenario>(std::move(s)));
  return out;
}

// A property listing one field of every lane: polylines as [n, 2] arrays, id lists as lists.
template <class T>
auto LaneField(T LaneSegment::*field) {
  return [field](const Map& map) {
    py::list out;
    for (const auto& lane : map.lane_segments) {
      if constexpr (std::is_same_v<T, Polyline>) out.append(PolylineArray(lane.*field));
      else out.append(py::cast(lane.*field));
    }
    return out;
  };
}

void BindMap(py::module_& m) {
  py::class_<Map, std::shared_ptr<Map>>(m, "Map", "A scene's vector map (map frame, metres).")
      .def_property_readonly("lane_ids", [](const Map& map) {
        std::vector<int64_t> ids;
        for (const auto& l : map.lane_segments) ids.push_back(l.id);
        return py::array_t<int64_t>(ids.size(), ids.data());
      }, "int64 [L]: lane segment ids")
      .def_property_readonly("lane_types", [](const Map& map) {
        std::vector<std::string> v;
        for (const auto& l : map.lane_segments) v.push_back(ToString(l.lane_type));
        return v;
      }, "list[str] [L]: VEHICLE, BIKE, BUS or UNKNOWN")
      .def_property_readonly("is_intersection", [](const Map& map) {
        py::array_t<bool> a(map.lane_segments.size());
        for (size_t i = 0; i < map.lane_segments.size(); ++i) a.mutable_data()[i] = map.lane_segments[i].is_intersection;
        return a;
      }, "bool [L]")
      .def_property_readonly("speed_limits", [](const Map& map) {
        py::array_t<double> a(map.lane_segments.size());
        for (size_t i = 0; i < map.lane_segments.size(); ++i)
          a.mutable_data()[i] = map.lane_segments[i].speed_limit_mps.value_or(std::numeric_limits<double>::quiet_NaN());
        return a;
      }, "float64 [L]: speed limit, m/s; NaN where the map gives none (Argoverse 2 maps never do)")
      .def_property_readonly("centerlines", LaneField(&LaneSegment::centerline), "list of float64 [n, 2] per lane, in the direction of travel")
      .def_property_readonly("left_boundaries", LaneField(&LaneSegment::left_boundary), "list of float64 [n, 2] per lane")
      .def_property_readonly("right_boundaries", LaneField(&LaneSegment::right_boundary), "list of float64 [n, 2] per lane")
      .def_property_readonly("successors", LaneField(&LaneSegment::successors),
                             "list[list[int]] [L]: successor lane ids (may name lanes outside the map)")
      .def_property_readonly("predecessors", LaneField(&LaneSegment::predecessors), "list[list[int]] [L]")
      .def_property_readonly("crossing_ids", [](const Map& map) {
        std::vector<int64_t> ids;
        for (const auto& c : map.crossings) ids.push_back(c.id);
        return py::array_t<int64_t>(ids.size(), ids.data());
      }, "int64 [C]: pedestrian crossing ids")
      .def_property_readonly("crossings", [](const Map& map) {
        py::array_t<double> a = NewArray({static_cast<py::ssize_t>(map.crossings.size()), 2, 2, 2});
        auto r = a.mutable_unchecked<4>();
        for (size_t i = 0; i < map.crossings.size(); ++i)
          for (int p = 0; p < 2; ++p) {
            const Vec2 e[2] = {map.crossings[i].edge1[p], map.crossings[i].edge2[p]};
            for (int e_i = 0; e_i < 2; ++e_i) r(i, e_i, p, 0) = e[e_i].x, r(i, e_i, p, 1) = e[e_i].y;
          }
        return a;
      }, "float64 [C, 2 edges, 2 points, 2]: each crossing's two edges")
      .def_property_readonly("drivable_areas", [](const Map& map) {
        py::list out;
        for (const auto& d : map.drivable_areas) out.append(PolylineArray(d.boundary));
        return out;
      }, "list of float64 [n, 2]: closed boundary polygons")
      .def("__repr__", [](const Map& map) {
        return "<cogdrive.Map " + std::to_string(map.lane_segments.size()) + " lanes, " +
               std::to_string(map.crossings.size()) + " crossings>";
      });
}

void BindScenario(py::module_& m) {
  py::class_<Scenario, std::shared_ptr<Scenario>>(m, "Scenario",
      "One scene (cogdrive/core/scenario.h): A tracks over T steps at dt_s, map frame, metres, "
      "radians, m/s. Per-step arrays are NaN where the track is not valid (see `valid`).")
      .def_readonly("id", &Scenario::id)
      .def_readonly("source", &Scenario::source, "'av2', 'interaction', 'generated', ...")
      .def_readonly("city", &Scenario::city)
      .def_readonly("source_path", &Scenario::source_path)
      .def_readonly("dt_s", &Scenario::dt_s)
      .def_readonly("num_timesteps", &Scenario::num_timesteps)
      .def_readonly("num_observed", &Scenario::num_observed, "steps [0, num_observed) are history")
      .def_readonly("focal_track_id", &Scenario::focal_track_id)
      .def_readonly("ego_track_id", &Scenario::ego_track_id, "AV2: 'AV'; '' when the data has no ego")
      .def_readonly("tags", &Scenario::tags)
      .def_property_readonly("timestamps_ns", [](const Scenario& s) {
        return py::array_t<int64_t>(s.timestamps_ns.size(), s.timestamps_ns.data());
      }, "int64 [T]")
      .def_property_readonly("track_ids", [](const Scenario& s) {
        std::vector<std::string> v;
        for (const auto& t : s.tracks) v.push_back(t.id);
        return v;
      }, "list[str] [A]")
      .def_property_readonly("object_types", [](const Scenario& s) {
        std::vector<std::string> v;
        for (const auto& t : s.tracks) v.push_back(ToString(t.type));
        return v;
      }, "list[str] [A]: Argoverse 2 spelling (vehicle, pedestrian, ...)")
      .def_property_readonly("categories", [](const Scenario& s) {
        std::vector<std::string> v;
        for (const auto& t : s.tracks) v.push_back(ToString(t.category));
        return v;
      }, "list[str] [A]: fragment, unscored, scored, focal")
      .def_property_readonly("valid", [](const Scenario& s) {
        py::array_t<bool> a({static_cast<py::ssize_t>(s.tracks.size()), static_cast<py::ssize_t>(s.num_timesteps)});
        bool* out = a.mutable_data();
        for (size_t i = 0; i < s.tracks.size(); ++i)
          for (int t = 0; t < s.num_timesteps; ++t) out[i * s.num_timesteps + t] = s.tracks[i].states[t].valid;
        return a;
      }, "bool [A, T]")
      .def_property_readonly("positions", [](const Scenario& s) {
        return StateArray(s, 2, [](const AgentState& st, double* o) { o[0] = st.x, o[1] = st.y; });
      }, "float64 [A, T, 2]: box centre, m")
      .def_property_readonly("headings", [](const Scenario& s) {
        return StateArray(s, 1, [](const AgentState& st, double* o) { o[0] = st.heading; });
      }, "float64 [A, T]: rad, CCW from +x")
      .def_property_readonly("velocities", [](const Scenario& s) {
        return StateArray(s, 2, [](const AgentState& st, double* o) { o[0] = st.vx, o[1] = st.vy; });
      }, "float64 [A, T, 2]: m/s")
      .def_property_readonly("sizes", [](const Scenario& s) {
        py::array_t<double> a = NewArray({static_cast<py::ssize_t>(s.tracks.size()), 2});
        auto r = a.mutable_unchecked<2>();
        for (size_t i = 0; i < s.tracks.size(); ++i) {
          const BoxSize b = AgentBoxSize(s.tracks[i]);
          r(i, 0) = b.length_m, r(i, 1) = b.width_m;
        }
        return a;
      }, "float64 [A, 2]: length, width in m (the data's, else the per-type default)")
      .def_property_readonly("interaction_labels", [](const Scenario& s) {
        std::vector<std::tuple<std::string, int, double>> v;
        for (const auto& l : s.interaction_labels) v.emplace_back(l.neighbor_id, l.mode, l.cumulative_bearing_change_rad);
        return v;
      }, "list of (neighbour id, mode -1/0/+1, cumulative bearing change rad); generated scenes only")
      .def_property_readonly("map", [](const Scenario& s) -> py::object {
        if (!s.map) return py::none();
        return py::cast(std::const_pointer_cast<Map>(s.map));
      }, "cogdrive.Map or None")
      .def("index_of", [](const Scenario& s, const std::string& id) {
        for (size_t i = 0; i < s.tracks.size(); ++i)
          if (s.tracks[i].id == id) return static_cast<int>(i);
        throw InputError(s.source_path, "track_id", "no track '" + id + "' in scene " + s.id);
      }, py::arg("track_id"), "row of a track in the per-track arrays")
      .def("__repr__", [](const Scenario& s) {
        return "<cogdrive.Scenario " + s.id + " (" + s.source + ") " + std::to_string(s.tracks.size()) + " tracks, " +
               std::to_string(s.num_timesteps) + " steps>";
      });
}

}  // namespace

void BindScene(py::module_& m) {
  BindMap(m);
  BindScenario(m);
  m.def("load_scenario", [](const py::object& path_obj, int index, const std::string& scenario_id) {
        const std::string path = PathArg(path_obj);
        std::vector<Scenario> scenes;
        {
          py::gil_scoped_release release;
          const auto sources = io::ListSceneSources(path);
          if (sources.size() != 1 && scenario_id.empty())
            throw InputError(path, "path", "one scenario file or folder, found " + std::to_string(sources.size()) +
                                               " sources (use iter_scenarios for a dataset)");
          for (const auto& source : sources) {
            auto loaded = io::LoadSource(source, io::LoadOptions{});
            for (auto& s : loaded) scenes.push_back(std::move(s));
          }
        }
        if (!scenario_id.empty()) {
          for (auto& s : scenes)
            if (s.id == scenario_id) return std::make_shared<Scenario>(std::move(s));
          throw InputError(path, "scenario_id", "no scene '" + scenario_id + "'");
        }
        if (index < 0 || index >= static_cast<int>(scenes.size()))
          throw InputError(path, "index", "scene index " + std::to_string(index) + " outside [0, " +
                                              std::to_string(scenes.size()) + ")");
        return std::make_shared<Scenario>(std::move(scenes[index]));
      }, py::arg("path"), py::arg("index") = 0, py::arg("scenario_id") = "",
      "One scene: an AV2 scenario folder or parquet, an INTERACTION CSV (scene `index` or "
      "`scenario_id` of its cases), or a CogDrive shard.");
  // A test control: busy-waits `seconds` holding the GIL (what a call that forgot to release
  // it looks like to other Python threads).
  m.def("_hold_gil", [](double seconds) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end) {
    }
  }, py::arg("seconds"));
  m.def("_list_sources", [](const py::object& path_obj) {
        const std::string path = PathArg(path_obj);
        std::vector<std::pair<std::string, std::string>> out;
        for (const auto& s : io::ListSceneSources(path)) out.emplace_back(s.path, io::ToString(s.kind));
        return out;
      }, py::arg("path"));
  m.def("_load_source", [](const std::string& path, const std::string& kind) {
        io::SceneSource source{path, io::SourceKind::kAv2};
        if (kind == "interaction") source.kind = io::SourceKind::kInteraction;
        else if (kind == "shard") source.kind = io::SourceKind::kShard;
        else if (kind != "av2") throw ConfigError("kind", "expected av2, interaction or shard, got '" + kind + "'");
        std::vector<Scenario> scenes;
        {
          py::gil_scoped_release release;
          scenes = io::LoadSource(source, io::LoadOptions{});
        }
        return Shared(std::move(scenes));
      }, py::arg("path"), py::arg("kind"));
}

}  // namespace cogdrive::python

PYBIND11_MODULE(_cogdrive, m) {
  namespace py = pybind11;
  m.doc() = "CogDrive's C++ core (see the cogdrive package docstring)";
#ifdef COGDRIVE_HAVE_TORCH
  cogdrive::model::RegisterModelPredictor();  // checkpoints through predict::MakePredictor
#endif
  static py::exception<cogdrive::Error> error(m, "Error", PyExc_RuntimeError);
  static py::exception<cogdrive::InputError> input_error(m, "InputError", error.ptr());
  static py::exception<cogdrive::ConfigError> config_error(m, "ConfigError", error.ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const cogdrive::InputError& e) {
      input_error(e.what());
    } catch (const cogdrive::ConfigError& e) {
      config_error(e.what());
    } catch (const cogdrive::Error& e) {
      error(e.what());
    }
  });
  cogdrive::python::BindScene(m);
  cogdrive::python::BindForecast(m);
  cogdrive::python::BindPlanning(m);
}
