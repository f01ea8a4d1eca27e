// The Python module `rivulet` (pybind11): rivulet::Simulation with NumPy views of the
// particle arrays. docs/api.md describes it.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "rivulet/rivulet.h"

namespace py = pybind11;
using rivulet::Simulation;

namespace {

// A Python value as the TOML text `--set` takes: bool, int, float, str, or a list of them.
std::string toml_value(const py::handle& v) {
  if (py::isinstance<py::bool_>(v)) return v.cast<bool>() ? "true" : "false";
  if (py::isinstance<py::int_>(v)) return std::to_string(v.cast<long long>());
  if (py::isinstance<py::float_>(v)) {
    std::ostringstream s;
    s.precision(17);
    const double d = v.cast<double>();
    s << d;
    std::string t = s.str();
    if (t.find_first_of(".eEn") == std::string::npos) t += ".0";  // a TOML float, not an integer
    return t;
  }
  if (py::isinstance<py::str>(v)) {
    std::string out = "\"";
    for (char c : v.cast<std::string>()) {
      if (c == '"' || c == '\\') out += '\\';
      out += c;
    }
    return out + "\"";
  }
  if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
    std::string out = "[";
    bool first = true;
    for (const py::handle& e : v) {
      out += (first ? "" : ", ") + toml_value(e);
      first = false;
    }
    return out + "]";
  }
  throw py::type_error("expected a bool, int, float, str or a list of them");
}

// A read-only NumPy view of one particle array, kept alive by (and valid until the next
// step or set of) the simulation that owns it.
template <typename T>
py::array_t<T> view(const std::vector<T>& v, py::handle owner) {
  py::array_t<T> a({static_cast<py::ssize_t>(v.size())}, {static_cast<py::ssize_t>(sizeof(T))}, v.data(), owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

// A property's getter: read-only views of these particle arrays (one array, or a tuple
// of several), owned by the simulation.
template <typename T, typename... More>
auto arrays(std::vector<T> rivulet::Particles::*first, More... more) {
  return [=](py::object self) -> py::object {
    const rivulet::Particles& p = self.cast<const Simulation&>().particles();
    if constexpr (sizeof...(more) == 0) return view(p.*first, self);
    else return py::make_tuple(view(p.*first, self), view(p.*more, self)...);
  };
}

py::object json_loads(const std::string& s) { return py::module_::import("json").attr("loads")(s); }

}  // namespace

PYBIND11_MODULE(rivulet, m) {
  m.doc() = "rivulet: SPH rivers and floods on terrain (docs/api.md)";
  m.attr("__version__") = rivulet::version();
  m.attr("commit") = rivulet::build_commit();
  py::register_exception<rivulet::UserError>(m, "UserError", PyExc_ValueError);
  m.def("scenes", [] {
    std::vector<std::string> names;
    for (const auto& e : rivulet::list_scenes()) names.push_back(e.name);
    return names;
  }, "The built-in scenes' names.");
  m.def("set_threads", &rivulet::set_thread_count, py::arg("n"), "Worker threads for the steps (0: all cores).");

  py::class_<Simulation>(m, "Simulation", "One scene's model, state and workspace (rivulet::Simulation).")
      .def_static(
          "load",
          [](const std::string& name, const std::vector<std::string>& overrides) {
            py::gil_scoped_release free;
            return Simulation::load(name, overrides);
          },
          py::arg("scene"), py::arg("overrides") = std::vector<std::string>{},
          "A built-in scene ('cascade') or a .toml path, with 'key=value' overrides as --set takes them.")
      .def_static("from_toml", &Simulation::from_toml, py::arg("text"), py::arg("dir") = ".",
                  py::arg("overrides") = std::vector<std::string>{}, "A scene from TOML text; dir resolves its paths.")
      .def(
          "set", [](Simulation& s, const std::string& key, const py::object& value) { s.set(key, toml_value(value)); },
          py::arg("key"), py::arg("value"), "Sets a scene key before the first step (a Python value, as TOML).")
      .def(
          "step",
          [](Simulation& s, int64_t n) {
            py::gil_scoped_release free;
            s.step(n);
          },
          py::arg("n") = 1, "Advances n steps. Earlier particle views are invalid afterwards.")
      .def_property_readonly("time", &Simulation::time, "Simulated time (s).")
      .def_property_readonly("steps", &Simulation::steps, "Steps taken.")
      .def_property_readonly("count", [](const Simulation& s) { return s.particles().size(); }, "Particles alive.")
      .def_property_readonly("positions", arrays(&rivulet::Particles::x, &rivulet::Particles::y, &rivulet::Particles::z),
                             "(x, y, z): read-only float32 views of the positions (m), no copies; valid until the next step.")
      .def_property_readonly("velocities",
                             arrays(&rivulet::Particles::vx, &rivulet::Particles::vy, &rivulet::Particles::vz),
                             "(vx, vy, vz): read-only float32 views (m/s).")
      .def_property_readonly("densities", arrays(&rivulet::Particles::density),
                             "Read-only float32 view of the SPH densities (kg/m^3).")
      .def_property_readonly("radii", arrays(&rivulet::Particles::radius), "Read-only float32 view of the radii (m).")
      .def_property_readonly("flags", arrays(&rivulet::Particles::flags),
                             "Read-only uint8 view of the flags (bit 0 frozen, bit 1 touched the terrain).")
      .def_property_readonly("ids", arrays(&rivulet::Particles::id), "Read-only uint32 view of the particles' ids.")
      .def(
          "add_spring",
          [](Simulation& s, double x, double y, double rate, double flow, std::pair<float, float> radius,
             std::tuple<float, float, float> velocity, float spread, const std::string& name) {
            rivulet::SpringSettings sp;
            sp.name = name;
            sp.position = {static_cast<float>(x), static_cast<float>(y), NAN};
            sp.rate = rate;
            sp.flow = flow;
            sp.r_min = radius.first, sp.r_max = radius.second;
            sp.velocity = {std::get<0>(velocity), std::get<1>(velocity), std::get<2>(velocity)};
            sp.spread = spread;
            sp.start = s.time();
            return s.add_spring(sp);
          },
          py::arg("x"), py::arg("y"), py::arg("rate") = 50.0, py::arg("flow") = 0.0,
          py::arg("radius") = std::pair<float, float>{0.2f, 0.3f},
          py::arg("velocity") = std::tuple<float, float, float>{0.f, 0.f, 0.f}, py::arg("spread") = 0.5f,
          py::arg("name") = "", "Adds a spring on the terrain at (x, y) (world m); returns its index.")
      .def("move_spring", &Simulation::move_spring, py::arg("k"), py::arg("x"), py::arg("y"), py::arg("z") = NAN,
           "Moves spring k (z NaN: onto the terrain).")
      .def_property_readonly("springs", [](const Simulation& s) { return s.model().springs.size(); },
                             "The number of springs.")
      .def("set_wind", &Simulation::set_wind, py::arg("vx"), py::arg("vy"), py::arg("vz"), py::arg("drag"),
           "The wind velocity (m/s) the water is dragged toward, at rate drag (1/s).")
      .def("write_particles", &Simulation::write_particles, py::arg("path"), py::arg("ascii") = false,
           "Writes the particles now as a VTK .vtp file.")
      .def(
          "summary", [](const Simulation& s) { return json_loads(s.summary_json()); },
          "The state's summary as summary.json holds it, a dict.")
      .def(
          "run",
          [](const Simulation& s, const std::string& out, int64_t steps, bool render) {
            std::string js;
            {
              py::gil_scoped_release free;
              js = rivulet::summary_json(s.run(out, steps, render));
            }
            return json_loads(js);
          },
          py::arg("out_dir"), py::arg("steps") = -1, py::arg("render") = false,
          "Runs as `rivulet run` does into out_dir from the first state; returns summary.json as a dict.")
      .def_property_readonly("scene_toml", [](const Simulation& s) { return s.model().scene_toml; },
                             "The scene as it runs (TOML).");
}
