#include "rivulet/scene.h"

#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "io/builtin_scenes.h"
#include "rivulet/io.h"

namespace rivulet {

namespace {

std::string fmt_int(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.0f", v);
  return b;
}

// Reads one table strictly: every key must be consumed, every value must have the
// expected type. Records where each key was found for later messages.
class Reader {
 public:
  Reader(const toml::table& t, std::string prefix, SceneSettings& s, const std::set<std::string>& set_keys)
      : t_(t), prefix_(std::move(prefix)), s_(s), set_keys_(set_keys) {}

  std::string key(const std::string& k) const { return prefix_.empty() ? k : prefix_ + "." + k; }

  std::string where(const toml::node& n, const std::string& k) const {
    const std::string full = key(k);
    if (set_keys_.count(full)) return "--set " + full;
    if (n.source().begin.line > 0)
      return s_.source + ":" + std::to_string(n.source().begin.line);
    return s_.source;
  }

  [[noreturn]] void fail(const toml::node& n, const std::string& k, const std::string& what) const {
    throw UserError(where(n, k), key(k) + ": " + what);
  }

  const toml::node* get(const std::string& k) {
    used_.insert(k);
    const toml::node* n = t_.get(k);
    if (n) s_.where[key(k)] = where(*n, k);
    return n;
  }

  template <typename T>
  void number(const std::string& k, T& out) {
    const toml::node* n = get(k);
    if (!n) return;
    double v;
    if (auto i = n->as_integer()) v = static_cast<double>(i->get());
    else if (auto f = n->as_floating_point()) v = f->get();
    else fail(*n, k, "expected a number");
    if constexpr (std::is_integral_v<T>) {
      // The integer must fit the setting's type (a seed is unsigned, a band an int).
      const double lo = std::max(static_cast<double>(std::numeric_limits<T>::min()), -9e15);
      const double hi = std::min(static_cast<double>(std::numeric_limits<T>::max()), 9e15);
      if (v != std::floor(v) || v < lo || v > hi)
        fail(*n, k, "expected an integer in [" + fmt_int(lo) + ", " + fmt_int(hi) + "]");
    } else {
      if (!std::isfinite(v)) fail(*n, k, "expected a finite number");
      if (std::abs(v) > static_cast<double>(std::numeric_limits<T>::max()))
        fail(*n, k, "expected a number of magnitude below " +
                        std::to_string(static_cast<double>(std::numeric_limits<T>::max())));
    }
    out = static_cast<T>(v);
  }

  void boolean(const std::string& k, bool& out) {
    const toml::node* n = get(k);
    if (!n) return;
    if (auto b = n->as_boolean()) out = b->get();
    else fail(*n, k, "expected true or false");
  }

  bool string(const std::string& k, std::string& out) {
    const toml::node* n = get(k);
    if (!n) return false;
    if (auto v = n->as_string()) out = v->get();
    else fail(*n, k, "expected a string");
    // A NUL would cut a path short where the system reads it: another file.
    if (out.find('\0') != std::string::npos) fail(*n, k, "expected a string without NUL characters");
    return true;
  }

  // An array of numbers whose length is one of `sizes`; returns the length read (0: absent).
  size_t numbers(const std::string& k, double* out, std::initializer_list<size_t> sizes) {
    const toml::node* n = get(k);
    if (!n) return 0;
    const toml::array* a = n->as_array();
    std::string expect;
    for (size_t sz : sizes) expect += (expect.empty() ? "" : " or ") + std::to_string(sz);
    if (!a || std::find(sizes.begin(), sizes.end(), a->size()) == sizes.end())
      fail(*n, k, "expected an array of " + expect + " numbers");
    for (size_t q = 0; q < a->size(); ++q) {
      const toml::node& e = *a->get(q);
      if (auto i = e.as_integer()) out[q] = static_cast<double>(i->get());
      else if (auto f = e.as_floating_point()) out[q] = f->get();
      else fail(*n, k, "expected an array of " + expect + " numbers");
      if (!std::isfinite(out[q])) fail(*n, k, "expected finite numbers");
    }
    return a->size();
  }

  // An array of [x, y] pairs with at least `min_count` of them; returns false when absent.
  bool points(const std::string& k, std::vector<Point2>& out, size_t min_count) {
    const toml::node* n = get(k);
    if (!n) return false;
    const toml::array* a = n->as_array();
    const std::string expect = "expected an array of at least " + std::to_string(min_count) +
                               " [x, y] pairs";
    if (!a || a->size() < min_count) fail(*n, k, expect);
    out.clear();
    for (size_t q = 0; q < a->size(); ++q) {
      const toml::array* e = a->get(q)->as_array();
      if (!e || e->size() != 2) fail(*n, k, expect + " (item " + std::to_string(q) + " is not a pair)");
      Point2 pt{};
      for (size_t c = 0; c < 2; ++c) {
        const toml::node& v = *e->get(c);
        if (auto i = v.as_integer()) pt[c] = static_cast<double>(i->get());
        else if (auto f = v.as_floating_point()) pt[c] = f->get();
        else fail(*n, k, expect + " (item " + std::to_string(q) + " holds a non-number)");
        if (!std::isfinite(pt[c])) fail(*n, k, "expected finite coordinates");
      }
      out.push_back(pt);
    }
    return true;
  }

  // Exactly one of point = [x, y], line = [[x, y], ...] and, with `polygon`,
  // polygon = [[x, y], ...]: returns the kind given and puts its vertices in out.
  PlaceKind geometry(bool polygon, std::vector<Point2>& out) {
    int kinds = 0;
    PlaceKind kind = PlaceKind::point;
    double pt[2];
    if (numbers("point", pt, {2})) {
      out = {{pt[0], pt[1]}};
      ++kinds;
    }
    std::vector<Point2> v;
    if (points("line", v, 2)) {
      kind = PlaceKind::line;
      out = v;
      ++kinds;
    }
    if (polygon && points("polygon", v, 1)) {
      kind = PlaceKind::polygon;
      out = v;
      ++kinds;
    }
    if (kinds != 1)
      fail(t_, "point",
           polygon ? "expected exactly one of point = [x, y], line = [[x, y], ...] or polygon = [[x, y], ...]"
                   : "expected exactly one of point = [x, y] or line = [[x, y], [x, y], ...]");
    return kind;
  }

  void coords(const std::string& k, Coords& c) {
    std::string v;
    if (!string(k, v)) return;
    if (v == "world") c = Coords::world;
    else if (v == "pixel") c = Coords::pixel;
    else if (v == "map") c = Coords::map;
    else fail(*t_.get(k), k, "expected \"world\", \"pixel\" or \"map\"");
  }

  const toml::table& table() const { return t_; }

  void vec3(const std::string& k, Vec3& v) {
    double a[3];
    if (numbers(k, a, {3})) v = {float(a[0]), float(a[1]), float(a[2])};
  }

  // Throws for the first key of the table that nobody read.
  void finish(const std::string& allowed) const {
    for (const auto& [k, n] : t_) {
      const std::string name(k.str());
      if (!used_.count(name)) fail(n, name, "unknown key (expected one of: " + allowed + ")");
    }
  }

 private:
  const toml::table& t_;
  std::string prefix_;
  SceneSettings& s_;
  const std::set<std::string>& set_keys_;
  std::set<std::string> used_;
};

const toml::table& sub_table(Reader& r, const toml::table& /*root*/, const std::string& k,
                             const toml::table& empty) {
  const toml::node* n = r.get(k);
  if (!n) return empty;
  if (!n->is_table()) r.fail(*n, k, "expected a table [" + k + "]");
  return *n->as_table();
}

// Applies "a.b[2].c=value" to the parsed document.
void apply_override(toml::table& root, const std::string& item, std::set<std::string>& keys) {
  const auto eq = item.find('=');
  if (eq == std::string::npos || eq == 0)
    throw UserError("--set " + item, "expected key=value (for example sph.viscosity=0.2)");
  std::string key = item.substr(0, eq);
  const std::string value = item.substr(eq + 1);
  // Normalise "springs.0.rate" to "springs[0].rate" for messages.
  std::vector<std::string> parts;
  {
    std::string cur;
    for (char c : key) {
      if (c == '.' || c == '[' || c == ']') {
        if (!cur.empty()) parts.push_back(cur);
        cur.clear();
      } else {
        cur += c;
      }
    }
    if (!cur.empty()) parts.push_back(cur);
  }
  if (parts.empty()) throw UserError("--set " + item, "expected key=value");
  std::string norm;
  for (const auto& p : parts) {
    const bool idx = !p.empty() && std::all_of(p.begin(), p.end(), ::isdigit);
    norm += idx ? "[" + p + "]" : (norm.empty() ? "" : ".") + p;
  }
  keys.insert(norm);
  toml::node_view<toml::node> cur{root};
  toml::table* table = &root;
  toml::array* array = nullptr;
  for (size_t q = 0; q + 1 < parts.size(); ++q) {
    const std::string& p = parts[q];
    toml::node* next = nullptr;
    if (array) {
      size_t i = std::numeric_limits<size_t>::max();  // past any array: a number too large for size_t stays it
      const bool idx = std::all_of(p.begin(), p.end(), ::isdigit);
      if (idx) std::from_chars(p.data(), p.data() + p.size(), i);
      if (!idx || i >= array->size())
        throw UserError("--set " + norm, "index " + p + " is not in the array (it has " +
                                             std::to_string(array->size()) + " entries)");
      next = array->get(i);
    } else {
      next = table->get(p);
      if (!next) next = &table->insert_or_assign(p, toml::table{}).first->second;
    }
    if (next->is_table()) {
      table = next->as_table();
      array = nullptr;
    } else if (next->is_array()) {
      array = next->as_array();
      table = nullptr;
    } else {
      throw UserError("--set " + norm, "'" + p + "' is not a table");
    }
  }
  if (!table) throw UserError("--set " + norm, "expected a key after the array index");
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + value);
  } catch (const toml::parse_error&) {
    parsed = toml::table{};
    parsed.insert("v", value);  // a bare word is a string
  }
  table->insert_or_assign(parts.back(), std::move(*parsed.get("v")));
}

void read_terrain(Reader& top, const toml::table& root, SceneSettings& s,
                  const std::set<std::string>& keys) {
  static const toml::table empty;
  const toml::table& t = sub_table(top, root, "terrain", empty);
  Reader r(t, "terrain", s, keys);
  std::string path;
  const bool raster = r.string("raster", path);
  std::string gen;
  const bool generator = r.string("generator", gen);
  if (raster && generator)
    r.fail(*t.get("raster"), "raster", "give either terrain.raster or terrain.generator, not both");
  s.terrain_from_raster = raster;
  if (raster) {
    s.raster.path = path;
    r.number("band", s.raster.band);
    double crop[4];
    if (r.numbers("crop", crop, {4})) {
      for (int q = 0; q < 4; ++q)
        if (crop[q] != std::floor(crop[q]) || crop[q] < 0 || crop[q] > 1e9)
          r.fail(*t.get("crop"), "crop", "expected four integer pixel counts >= 0: [col, row, width, height]");
      for (int q = 0; q < 4; ++q) s.raster.crop[q] = static_cast<int>(crop[q]);
    }
    r.number("height_scale", s.raster.height_scale);
    std::string nodata;
    if (r.string("nodata", nodata)) {
      if (nodata == "wall") s.raster.nodata = NodataPolicy::wall;
      else if (nodata == "hole") s.raster.nodata = NodataPolicy::hole;
      else r.fail(*t.get("nodata"), "nodata", "expected \"wall\" or \"hole\"");
    }
    r.number("wall_height", s.raster.wall_height);
    r.number("stride", s.raster.stride);
    r.string("crs", s.raster.crs);
    r.finish("raster, band, crop, height_scale, nodata, wall_height, stride, crs");
    return;
  }
  if (generator) s.generator.kind = gen;
  GeneratorSettings& g = s.generator;
  double two[2];
  if (r.numbers("size", two, {2})) g.size_x = two[0], g.size_y = two[1];
  if (r.numbers("cells", two, {2})) {
    if (two[0] != std::floor(two[0]) || two[1] != std::floor(two[1]))
      r.fail(*t.get("cells"), "cells", "expected two integer sample counts");
    g.cells_x = static_cast<int>(std::clamp(two[0], -1.0, 1e9));
    g.cells_y = static_cast<int>(std::clamp(two[1], -1.0, 1e9));
  }
  r.number("slope", g.slope);
  r.number("depth", g.depth);
  r.number("cliff_height", g.cliff_height);
  r.number("bank_width", g.bank_width);
  r.number("bed_width", g.bed_width);
  r.number("roughness", g.roughness);
  r.number("seed", g.seed);
  r.finish("generator, raster, size, cells, slope, depth, cliff_height, bank_width, bed_width, "
           "roughness, seed");
}

void read_springs(Reader& top, const toml::table& /*root*/, SceneSettings& s,
                  const std::set<std::string>& keys) {
  const toml::node* n = top.get("springs");
  if (!n) return;
  const toml::array* a = n->as_array();
  if (!a) top.fail(*n, "springs", "expected an array of tables [[springs]]");
  for (size_t q = 0; q < a->size(); ++q) {
    const std::string pre = "springs[" + std::to_string(q) + "]";
    const toml::table* t = a->get(q)->as_table();
    if (!t) top.fail(*a->get(q), "springs", "expected an array of tables [[springs]]");
    Reader r(*t, pre, s, keys);
    SpringSettings sp;
    sp.name = "spring" + std::to_string(q);
    r.string("name", sp.name);
    double v[3];
    const size_t np = r.numbers("position", v, {2, 3});
    double px[2];
    const size_t npx = r.numbers("pixel", px, {2});
    if ((np == 0) == (npx == 0))
      r.fail(*t, "position", "expected exactly one of position = [x, y(, z)] or pixel = [col, row]");
    if (np) sp.position = {float(v[0]), float(v[1]), np == 3 ? float(v[2]) : NAN};
    if (npx) {
      sp.position = {float(px[0]), float(px[1]), NAN};
      sp.at_pixel = true;
    }
    r.number("above_terrain", sp.above_terrain);
    r.number("spread", sp.spread);
    r.number("rate", sp.rate);
    r.number("flow", sp.flow);
    double rr[2];
    if (r.numbers("radius", rr, {2})) sp.r_min = float(rr[0]), sp.r_max = float(rr[1]);
    r.vec3("velocity", sp.velocity);
    r.number("start", sp.start);
    r.number("stop", sp.stop);
    r.number("max_particles", sp.max_particles);
    r.finish("name, position, pixel, above_terrain, spread, rate, flow, radius, velocity, start, "
             "stop, max_particles");
    s.springs.push_back(sp);
  }
}

void read_sinks(Reader& top, const toml::table& root, SceneSettings& s,
                const std::set<std::string>& keys) {
  (void)root;
  const toml::node* n = top.get("sinks");
  if (!n) return;
  const toml::array* a = n->as_array();
  if (!a) top.fail(*n, "sinks", "expected an array of tables [[sinks]]");
  for (size_t q = 0; q < a->size(); ++q) {
    const std::string pre = "sinks[" + std::to_string(q) + "]";
    const toml::table* t = a->get(q)->as_table();
    if (!t) top.fail(*a->get(q), "sinks", "expected an array of tables [[sinks]]");
    Reader r(*t, pre, s, keys);
    SinkSettings sk;
    sk.name = "sink" + std::to_string(q);
    r.string("name", sk.name);
    double v[4];
    if (r.numbers("center", v, {2})) sk.center = {float(v[0]), float(v[1])};
    r.number("radius", sk.radius);
    if (r.numbers("box", v, {4})) sk.box = {float(v[0]), float(v[1]), float(v[2]), float(v[3])};
    r.finish("name, center, radius, box");
    s.sinks.push_back(sk);
  }
}


// An array of tables [[name]], each read by `one`.
template <typename F>
void read_array(Reader& top, const std::string& name, SceneSettings& s, const std::set<std::string>& keys,
                F one) {
  const toml::node* n = top.get(name);
  if (!n) return;
  const toml::array* a = n->as_array();
  if (!a) top.fail(*n, name, "expected an array of tables [[" + name + "]]");
  for (size_t q = 0; q < a->size(); ++q) {
    const toml::table* t = a->get(q)->as_table();
    if (!t) top.fail(*a->get(q), name, "expected an array of tables [[" + name + "]]");
    Reader r(*t, name + "[" + std::to_string(q) + "]", s, keys);
    one(r, *t, q);
  }
}

// The places of a vector file (relative to the scene's directory): GeoJSON by rivulet's
// own reader (fuzzed; it names the line of an error), any other format through OGR.
std::vector<PlaceSettings> places_of_file(const std::string& file, const SceneSettings& s, Coords coords) {
  std::filesystem::path pf(file);
  if (pf.is_relative()) pf = std::filesystem::path(s.source_dir) / pf;
  std::string ext = pf.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const bool geojson = ext == ".geojson" || ext == ".json";
  return geojson ? read_places_geojson(pf.string(), coords) : read_places_vector(pf.string(), coords);
}

// `line_file` (a vector file; its only line, or the one named `line_feature`) in place
// of `line`: false when the table has no line_file. The line is in map coordinates (of
// the file's own coordinate system when it has one).
bool file_line(Reader& r, const toml::table& t, const SceneSettings& s, std::vector<Point2>& line, LineFile& src,
               std::string* name = nullptr) {
  std::string file, feature;
  const bool has_feature = r.string("line_feature", feature);
  if (!r.string("line_file", file)) {
    if (has_feature) r.fail(t, "line_feature", "names a feature of line_file, which is not given");
    return false;
  }
  if (t.get("line") || t.get("point")) r.fail(t, "line_file", "expected line_file or line (or point), not both");
  std::vector<PlaceSettings> lines;
  std::string names;
  for (PlaceSettings& p : places_of_file(file, s, Coords::map))
    if (p.kind == PlaceKind::line) {
      names += (names.empty() ? "'" : ", '") + p.name + "'";
      if (feature.empty() || p.name == feature) lines.push_back(std::move(p));
    }
  if (lines.empty())
    r.fail(t, "line_file",
           file + (feature.empty() ? " holds no line" : " holds no line named '" + feature + "'") +
               (names.empty() ? "; expected a LineString feature" : "; its lines: " + names));
  if (lines.size() > 1)
    r.fail(t, "line_feature",
           file + " holds " + std::to_string(lines.size()) + " lines" + (feature.empty() ? "" : " named '" + feature + "'") +
               " (" + names + "); expected line_feature = \"NAME\" naming one");
  line = lines[0].points;
  src.used = true;
  src.crs = lines[0].crs;
  src.where = r.key("line_file") + " (" + lines[0].where + ")";
  if (name) *name = lines[0].name;
  return true;
}

void read_dams(Reader& top, SceneSettings& s, const std::set<std::string>& keys) {
  read_array(top, "dams", s, keys, [&](Reader& r, const toml::table& t, size_t q) {
    DamSettings d;
    d.name = "dam" + std::to_string(q);
    r.string("name", d.name);
    r.coords("coords", d.coords);
    if (!file_line(r, t, s, d.line, d.line_file) && !r.points("line", d.line, 2))
      r.fail(t, "line", "expected the wall's axis: line = [[x, y], [x, y], ...] or line_file = \"FILE\"");
    const toml::node* crest = t.get("crest");
    r.number("crest", d.crest);
    if (!crest) r.fail(t, "crest", "expected the crest elevation: crest = <m>");
    r.number("thickness", d.thickness);
    r.number("water_level", d.water_level);
    double pt[2];
    if (r.numbers("reservoir", pt, {2})) d.reservoir = {pt[0], pt[1]};
    r.number("radius", d.radius);
    r.number("max_particles", d.max_particles);
    if (const toml::node* b = r.get("breach")) {
      if (!b->is_table()) r.fail(*b, "breach", "expected a table [dams.breach]");
      Reader br(*b->as_table(), r.key("breach"), s, keys);
      d.breach = true;
      br.number("time", d.breach_time);
      br.number("duration", d.breach_duration);
      br.number("width", d.breach_width);
      br.number("bottom", d.breach_bottom);
      br.number("at", d.breach_at);
      br.finish("time, duration, width, bottom, at");
    }
    r.finish("name, coords, line, line_file, line_feature, crest, thickness, water_level, reservoir, radius, "
             "max_particles, breach");
    s.dams.push_back(d);
  });
}

void read_hydrographs(Reader& top, SceneSettings& s, const std::set<std::string>& keys) {
  read_array(top, "hydrographs", s, keys, [&](Reader& r, const toml::table& t, size_t q) {
    HydrographSettings h;
    h.name = "hydrograph" + std::to_string(q);
    r.string("name", h.name);
    r.coords("coords", h.coords);
    if (!file_line(r, t, s, h.where, h.line_file)) r.geometry(false, h.where);
    if (!r.points("table", h.table, 2))
      r.fail(t, "table", "expected the inflow: table = [[t, Q], ...] (s, m^3/s), at least two rows");
    if (const toml::node* rn = t.get("radius"); rn && !rn->is_array()) {
      r.number("radius", h.r_min);  // one radius for every particle
      h.r_max = h.r_min;
    } else {
      double rr[2];
      const size_t nr = r.numbers("radius", rr, {1, 2});
      if (nr == 1) h.r_min = h.r_max = float(rr[0]);
      if (nr == 2) h.r_min = float(rr[0]), h.r_max = float(rr[1]);
    }
    r.number("spread", h.spread);
    r.number("above_terrain", h.above_terrain);
    r.vec3("velocity", h.velocity);
    r.finish("name, coords, point, line, line_file, line_feature, table, radius, spread, above_terrain, velocity");
    s.hydrographs.push_back(h);
  });
}

void read_places(Reader& top, SceneSettings& s, const std::set<std::string>& keys) {
  read_array(top, "places", s, keys, [&](Reader& r, const toml::table&, size_t q) {
    PlaceSettings p;
    p.name = "place" + std::to_string(q);
    r.string("name", p.name);
    r.coords("coords", p.coords);
    p.kind = r.geometry(true, p.points);
    r.finish("name, coords, point, line, polygon");
    s.places.push_back(p);
  });
}

// [[gauges]]: cross-sections the discharge is measured through (a line each).
void read_gauges(Reader& top, SceneSettings& s, const std::set<std::string>& keys) {
  read_array(top, "gauges", s, keys, [&](Reader& r, const toml::table& t, size_t q) {
    PlaceSettings g;
    g.name = "gauge" + std::to_string(q);
    const bool named = r.string("name", g.name);
    r.coords("coords", g.coords);
    LineFile src;
    std::string feature_name;
    if (file_line(r, t, s, g.points, src, &feature_name)) {
      // From a file: its coordinates, its coordinate system, its name unless the table gives one.
      g.coords = Coords::map, g.crs = src.crs, g.where = src.where, g.from_file = true;
      if (!named) g.name = feature_name;
    } else if (!r.points("line", g.points, 2)) {
      r.fail(t, "line",
             "expected the cross-section: line = [[x, y], [x, y], ...], at least two vertices, or line_file = \"FILE\"");
    }
    g.kind = PlaceKind::line;
    r.finish("name, coords, line, line_file, line_feature");
    s.gauges.push_back(g);
  });
}

// [boundary]: "edges" sets all four, then each edge by its name.
void read_boundary(Reader& top, const toml::table& root, SceneSettings& s, const std::set<std::string>& keys) {
  static const toml::table empty;
  Reader r(sub_table(top, root, "boundary", empty), "boundary", s, keys);
  auto edge = [&](const std::string& k, EdgeKind& e) {
    std::string v;
    if (!r.string(k, v)) return;
    if (v == "open") e = EdgeKind::open;
    else if (v == "closed") e = EdgeKind::closed;
    else r.fail(*r.table().get(k), k, "expected \"open\" (outflow) or \"closed\" (a wall)");
  };
  EdgeKind all = EdgeKind::open;
  if (r.table().get("edges")) {
    edge("edges", all);
    s.edges.edge = {all, all, all, all};
  }
  for (int k = 0; k < 4; ++k) edge(edge_name(k), s.edges.edge[k]);
  r.finish("edges, west, east, south, north");
}

// [flood]: on when the table is there, or when the scene has dams, hydrographs or
// places (read before it), unless it says otherwise.
void read_flood(Reader& top, const toml::table& root, SceneSettings& s, const std::set<std::string>& keys) {
  static const toml::table empty;
  const bool present = root.get("flood") != nullptr;
  Reader r(sub_table(top, root, "flood", empty), "flood", s, keys);
  FloodSettings& f = s.flood;
  f.enabled = present || !s.dams.empty() || !s.hydrographs.empty() || !s.places.empty() || !s.gauges.empty();
  r.boolean("enabled", f.enabled);
  r.number("threshold", f.threshold);
  r.number("interval", f.interval);
  r.number("gauge_interval", f.gauge_interval);
  r.string("places_file", f.places_file);
  r.coords("places_coords", f.places_coords);
  r.finish("enabled, threshold, interval, gauge_interval, places_file, places_coords");
}

// The flood scenario: dams, hydrographs, places, the domain's edges and the flood
// answers, in that order.
void read_scenario(Reader& top, const toml::table& root, SceneSettings& s,
                   const std::set<std::string>& keys) {
  read_dams(top, s, keys);
  read_hydrographs(top, s, keys);
  read_places(top, s, keys);
  read_gauges(top, s, keys);
  read_boundary(top, root, s, keys);
  read_flood(top, root, s, keys);
}

void read_sim(Reader& top, const toml::table& root, SceneSettings& s, const std::set<std::string>& keys) {
  static const toml::table empty;
  Reader r(sub_table(top, root, "sim", empty), "sim", s, keys);
  r.number("duration", s.duration);
  r.number("steps", s.steps);
  r.number("dt", s.integrator.dt);
  r.number("seed", s.seed);
  r.number("threads", s.threads);
  std::string v;
  if (r.string("integrator", v)) {
    if (!parse_integrator(v, s.integrator.scheme))
      r.fail(*root["sim"]["integrator"].node(), "integrator", std::string("expected ") + integrator_names());
  }
  r.number("tolerance", s.integrator.tolerance);
  r.number("dt_min", s.integrator.dt_min);
  r.number("dt_max", s.integrator.dt_max);
  r.number("cfl", s.integrator.cfl);
  if (r.string("neighbors", v)) {
    if (!parse_neighbor_method(v, s.neighbors))
      r.fail(*root["sim"]["neighbors"].node(), "neighbors", std::string("expected one of ") + neighbor_method_names());
  }
  if (r.string("on_instability", v)) {
    if (v == "stop") s.on_instability = OnInstability::stop;
    else if (v == "remove") s.on_instability = OnInstability::remove;
    else r.fail(*root["sim"]["on_instability"].node(), "on_instability", "expected \"stop\" or \"remove\"");
  }
  r.finish("duration, steps, dt, seed, threads, integrator, tolerance, dt_min, dt_max, cfl, neighbors, on_instability");
}

void read_sph(Reader& top, const toml::table& root, SceneSettings& s, const std::set<std::string>& keys) {
  static const toml::table empty;
  Reader r(sub_table(top, root, "sph", empty), "sph", s, keys);
  SphSettings& p = s.sph;
  r.number("rest_density", p.rest_density);
  r.number("stiffness", p.stiffness);
  r.number("viscosity", p.viscosity);
  r.number("h", p.h);
  r.boolean("clamp_negative_pressure", p.clamp_negative_pressure);
  r.vec3("gravity", p.gravity);
  r.vec3("wind", p.wind);
  r.number("wind_drag", p.wind_drag);
  std::string v;
  if (r.string("model", v) && !parse_sph_model(v, p.model))
    r.fail(*root["sph"]["model"].node(), "model", std::string("expected ") + sph_model_names());
  r.number("expected_speed", p.expected_speed);
  r.number("sound_speed", p.sound_speed);
  r.number("alpha", p.alpha);
  r.number("kinematic_viscosity", p.kinematic_viscosity);
  r.number("delta", p.delta);
  r.number("manning", p.manning);
  r.string("manning_raster", p.manning_raster);
  r.number("density_tolerance", p.density_tolerance);
  r.number("divergence_tolerance", p.divergence_tolerance);
  r.number("max_iterations", p.max_iterations);
  r.number("warm_start", p.warm_start);
  r.number("settle", p.settle);
  r.finish("model, rest_density, stiffness, viscosity, h, clamp_negative_pressure, gravity, wind, wind_drag, "
           "expected_speed, sound_speed, alpha, kinematic_viscosity, delta, manning, manning_raster, density_tolerance, "
           "divergence_tolerance, max_iterations, warm_start, settle");
}

void read_collision(Reader& top, const toml::table& root, SceneSettings& s, const std::set<std::string>& keys) {
  static const toml::table empty;
  Reader r(sub_table(top, root, "collision", empty), "collision", s, keys);
  CollisionSettings& c = s.collision;
  r.boolean("particles", c.particles);
  r.number("particle_restitution", c.particle_restitution);
  r.number("terrain_restitution", c.terrain_restitution);
  r.number("terrain_friction", c.terrain_friction);
  r.number("bisection_iterations", c.bisection_iterations);
  r.number("contact_tolerance", c.contact_tolerance);
  r.number("max_bounces", c.max_bounces);
  r.boolean("frozen", c.frozen);
  r.number("frozen_speed", c.frozen_speed);
  r.number("contact_radius", c.contact_radius);
  r.finish("particles, particle_restitution, terrain_restitution, terrain_friction, "
           "bisection_iterations, contact_tolerance, max_bounces, frozen, frozen_speed, contact_radius");
}

// output.carpet: a comma-separated list of mesh formats, each once.
void read_carpet_formats(Reader& r, const toml::table& root, const std::string& formats,
                         std::vector<std::string>& carpet) {
  carpet.clear();
  size_t at = 0;
  while (at <= formats.size()) {
    const size_t comma = std::min(formats.find(',', at), formats.size());
    std::string f = formats.substr(at, comma - at);
    f.erase(0, f.find_first_not_of(' '));
    f.erase(f.find_last_not_of(' ') + 1);
    if (!is_carpet_mesh_format(f))
      r.fail(*root["output"]["carpet"].node(), "carpet",
             "expected a comma-separated list of " + carpet_mesh_format_list() + " (got \"" + f + "\")");
    if (std::find(carpet.begin(), carpet.end(), f) == carpet.end()) carpet.push_back(f);
    at = comma + 1;
  }
}

void read_output(Reader& top, const toml::table& root, SceneSettings& s, const std::set<std::string>& keys) {
  static const toml::table empty;
  Reader r(sub_table(top, root, "output", empty), "output", s, keys);
  r.number("interval", s.output.interval);
  r.boolean("vtp", s.output.vtp);
  if (std::string f; r.string("vtk_format", f)) {
    if (f != "binary" && f != "ascii") r.fail(*r.get("vtk_format"), "vtk_format", "expected \"binary\" or \"ascii\"");
    s.output.vtk_binary = f == "binary";
  }
  std::string formats;
  if (r.string("carpet", formats)) read_carpet_formats(r, root, formats, s.output.carpet);
  r.number("carpet_spacing", s.output.carpet_spacing);
  r.number("carpet_leaf", s.output.carpet_leaf);
  r.boolean("render", s.output.render);
  r.number("frame_interval", s.output.frame_interval);
  r.number("fps", s.output.fps);
  r.number("width", s.output.width);
  r.number("height", s.output.height);
  r.boolean("particles", s.output.render_particles);
  r.boolean("waves", s.output.render_waves);
  r.finish("interval, vtp, vtk_format, carpet, carpet_spacing, carpet_leaf, render, frame_interval, fps, width, height, particles, waves");
}

// [camera]: position and target together, or neither (automatic framing).
// [render]: what the frames measure.
void read_render(Reader& top, const toml::table& root, SceneSettings& s, const std::set<std::string>& keys) {
  static const toml::table empty;
  Reader r(sub_table(top, root, "render", empty), "render", s, keys);
  r.boolean("water_mask", s.output.water_mask);
  r.number("samples", s.output.samples);
  r.finish("water_mask, samples");
}

void read_camera(Reader& top, const toml::table& root, SceneSettings& s, const std::set<std::string>& keys) {
  static const toml::table empty;
  Reader r(sub_table(top, root, "camera", empty), "camera", s, keys);
  bool pos = false, tgt = false;
  if (root["camera"]["position"]) {
    r.vec3("position", s.output.camera_position);
    pos = true;
  }
  if (root["camera"]["target"]) {
    r.vec3("target", s.output.camera_target);
    tgt = true;
  }
  if (pos != tgt) r.fail(*root["camera"][pos ? "position" : "target"].node(), pos ? "position" : "target",
                         "expected both camera.position and camera.target (or neither, for automatic framing)");
  s.output.camera_set = pos && tgt;
  r.number("fov", s.output.camera_fov);
  r.finish("position, target, fov");
}

// The TOML document, its syntax errors reported at their line.
toml::table parse_toml(const std::string& text, const std::string& source) {
  try {
    return toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw UserError(source + ":" + std::to_string(e.source().begin.line),
                    std::string("not valid TOML: ") + std::string(e.description()));
  }
}

// The places of flood.places_file (relative to the scene's directory) join the scene's.
void read_places_file(SceneSettings& s) {
  if (s.flood.places_file.empty()) return;
  for (PlaceSettings& p : places_of_file(s.flood.places_file, s, s.flood.places_coords)) s.places.push_back(p);
}

// The scene as it runs: `root` (the overrides applied) with each relative path made
// absolute against `dir`, so that the text reads the same files from anywhere.
std::string resolved_text(toml::table root, const std::string& dir) {
  auto absolute = [&](toml::node* n) {
    toml::value<std::string>* v = n ? n->as_string() : nullptr;
    if (!v) return;
    const std::string p = v->get();
    // GDAL's own names (/vsizip/..., NETCDF:"file":var) are left as they are.
    if (p.empty() || p.rfind("/vsi", 0) == 0 || p.find(':') != std::string::npos) return;
    const std::filesystem::path q(p);
    if (q.is_relative()) *v = (std::filesystem::path(dir) / q).lexically_normal().string();
  };
  absolute(root["terrain"]["raster"].node());
  absolute(root["sph"]["manning_raster"].node());
  absolute(root["flood"]["places_file"].node());
  for (const char* list : {"dams", "hydrographs", "gauges"})
    if (toml::array* a = root[list].as_array())
      for (toml::node& e : *a)
        if (toml::table* t = e.as_table()) absolute(t->get("line_file"));
  std::ostringstream out;
  out << root << "\n";
  return out.str();
}

}  // namespace

SceneSettings parse_scene(const std::string& text, const std::string& source,
                          const std::string& source_dir, const std::vector<std::string>& overrides) {
  SceneSettings s;
  s.source = source;
  s.source_dir = source_dir;
  toml::table root = parse_toml(text, source);
  std::set<std::string> keys;
  for (const auto& o : overrides) apply_override(root, o, keys);

  Reader top(root, "", s, keys);
  top.string("name", s.name);
  top.string("description", s.description);
  read_terrain(top, root, s, keys);
  read_sim(top, root, s, keys);
  read_sph(top, root, s, keys);
  read_collision(top, root, s, keys);
  read_springs(top, root, s, keys);
  read_sinks(top, root, s, keys);
  read_scenario(top, root, s, keys);
  read_output(top, root, s, keys);
  read_camera(top, root, s, keys);
  read_render(top, root, s, keys);
  top.finish("name, description, terrain, sim, sph, collision, springs, sinks, dams, hydrographs, places, gauges, "
             "boundary, flood, output, camera, render");
  read_places_file(s);
  try {
    validate(s);
  } catch (const SettingsError& e) {
    auto it = s.where.find(e.key);
    throw UserError(it != s.where.end() ? it->second : s.source, e.key + ": " + e.what());
  }
  s.resolved_toml = resolved_text(root, source_dir);
  return s;
}

SceneSource read_scene_source(const std::string& name_or_path) {
  for (const BuiltinScene& b : builtin_scenes())
    if (name_or_path == b.name) return {b.text, std::string(b.name) + ".toml", "/"};
  namespace fs = std::filesystem;
  const fs::path p(name_or_path);
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) {
    std::string names;
    for (const BuiltinScene& b : builtin_scenes()) names += (names.empty() ? "" : ", ") + std::string(b.name);
    throw UserError(name_or_path, "no such scene file, and not a built-in scene (built-in: " + names + ")");
  }
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  if (!in.good() && !in.eof()) throw UserError(name_or_path, "cannot read the scene file");
  return {ss.str(), name_or_path, p.parent_path().empty() ? "." : p.parent_path().string()};
}

SceneSettings load_scene(const std::string& name_or_path, const std::vector<std::string>& overrides) {
  const SceneSource src = read_scene_source(name_or_path);
  return parse_scene(src.text, src.source, src.dir, overrides);
}

std::vector<SceneEntry> list_scenes() {
  std::vector<SceneEntry> out;
  for (const BuiltinScene& b : builtin_scenes()) {
    SceneEntry e{b.name, ""};
    try {
      e.description = toml::parse(b.text)["description"].value_or(std::string());
    } catch (const toml::parse_error&) {
    }
    out.push_back(e);
  }
  return out;
}

Model load_model(const std::string& name_or_path, const std::vector<std::string>& overrides) {
  return model_of_scene(load_scene(name_or_path, overrides));
}

Model model_of_scene(const SceneSettings& s) {
  try {
    return build_model(s);
  } catch (const SettingsError& e) {
    auto it = s.where.find(e.key);
    throw UserError(it != s.where.end() ? it->second : s.source, e.key + ": " + e.what());
  } catch (const UserError& e) {
    if (!e.where().empty()) throw;
    auto it = s.where.find(s.terrain_from_raster ? "terrain.raster" : "terrain.generator");
    throw UserError(it != s.where.end() ? it->second : s.source, std::string("terrain: ") + e.what());
  }
}

}  // namespace rivulet
