#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "rivulet/io.h"

namespace rivulet {

namespace {

using json = nlohmann::json;

// The 1-based line of byte offset `at` in `text`.
size_t line_of(const std::string& text, size_t at) {
  return 1 + static_cast<size_t>(std::count(text.begin(), text.begin() + std::min(at, text.size()), '\n'));
}

class GeoJsonReader {
 public:
  GeoJsonReader(std::string path, Coords coords) : path_(std::move(path)), coords_(coords) {
    stem_ = std::filesystem::path(path_).stem().string();
  }

  std::vector<PlaceSettings> read(const std::string& text) {
    json doc;
    try {
      doc = json::parse(text);
    } catch (const json::parse_error& e) {
      throw UserError(path_ + ":" + std::to_string(line_of(text, e.byte > 0 ? e.byte - 1 : 0)),
                      std::string("not valid GeoJSON: ") + e.what());
    } catch (const json::exception& e) {
      // A number beyond a double's range (1e999) is nlohmann's out_of_range, not a parse_error.
      throw UserError(path_, std::string("not valid GeoJSON: ") + e.what());
    }
    if (!doc.is_object() || !doc.contains("type") || !doc["type"].is_string())
      throw UserError(path_, "not a GeoJSON object: expected {\"type\": \"FeatureCollection\", ...}");
    const std::string type = doc["type"];
    // The old GeoJSON's named coordinate system (RFC 7946 dropped it; QGIS and GDAL
    // still write it): {"type": "name", "properties": {"name": "EPSG:32613"}}.
    if (doc.contains("crs")) {
      const json& c = doc["crs"];
      if (!c.is_object() || type_of(c) != "name" || !c.contains("properties") || !c["properties"].is_object() ||
          !c["properties"].contains("name") || !c["properties"]["name"].is_string() ||
          c["properties"]["name"].get<std::string>().empty())
        throw UserError(path_, "crs: expected {\"type\": \"name\", \"properties\": {\"name\": \"EPSG:32613\"}}");
      crs_ = c["properties"]["name"].get<std::string>();
    }
    if (type == "FeatureCollection") {
      if (!doc.contains("features") || !doc["features"].is_array())
        throw UserError(path_, "FeatureCollection without a \"features\" array");
      for (size_t k = 0; k < doc["features"].size(); ++k) feature(doc["features"][k], k);
    } else if (type == "Feature") {
      feature(doc, 0);
    } else {
      geometry(doc, stem_, "the geometry");
    }
    if (out_.empty()) throw UserError(path_, "no places in the file; expected at least one feature");
    return std::move(out_);
  }

 private:
  [[noreturn]] void fail(const std::string& where, const std::string& what) const {
    throw UserError(path_, where + ": " + what);
  }

  void feature(const json& f, size_t k) {
    const std::string where = "feature " + std::to_string(k);
    if (!f.is_object() || type_of(f) != "Feature")
      fail(where, "expected {\"type\": \"Feature\", \"geometry\": ..., \"properties\": ...}");
    std::string name = stem_ + " " + std::to_string(k);
    if (f.contains("properties") && f["properties"].is_object() && f["properties"].contains("name")) {
      if (!f["properties"]["name"].is_string()) fail(where, "properties.name is not a string");
      name = f["properties"]["name"];
    }
    if (!f.contains("geometry") || !f["geometry"].is_object()) fail(where, "expected a \"geometry\" object");
    geometry(f["geometry"], name, where + " ('" + name + "')");
  }

  // The "type" member of an object; "" when it is missing or not a string (json's
  // value() would throw its own type_error for {"type": 1}).
  static std::string type_of(const json& o) {
    const auto it = o.find("type");
    return it != o.end() && it->is_string() ? it->get<std::string>() : std::string();
  }

  Point2 position(const json& c, const std::string& where) const {
    if (!c.is_array() || c.size() < 2 || !c[0].is_number() || !c[1].is_number())
      fail(where, "expected a position [x, y] of two numbers, got " + c.dump());
    const Point2 p{c[0].get<double>(), c[1].get<double>()};
    if (!std::isfinite(p[0]) || !std::isfinite(p[1])) fail(where, "expected finite coordinates");
    return p;
  }

  std::vector<Point2> positions(const json& c, const std::string& where, size_t min_count) const {
    if (!c.is_array() || c.size() < min_count)
      fail(where, "expected an array of at least " + std::to_string(min_count) + " positions");
    std::vector<Point2> v;
    for (const json& e : c) v.push_back(position(e, where));
    return v;
  }

  void add(const std::string& name, PlaceKind kind, std::vector<Point2> pts, const std::string& where) {
    out_.push_back(file_place(name, kind, std::move(pts), coords_, crs_, path_ + ": " + where));
  }

  void ring(const std::string& name, const json& c, const std::string& where) {
    std::vector<Point2> r = positions(c, where, 1);
    if (r.size() < 4)
      fail(where, "a polygon ring needs at least four positions, the first repeated at the end (got " +
                      std::to_string(r.size()) + ")");
    if (r.front() != r.back()) {
      std::ostringstream m;
      m.precision(10);
      m << "the polygon is not closed: its last position [" << r.back()[0] << ", " << r.back()[1]
        << "] differs from its first [" << r.front()[0] << ", " << r.front()[1]
        << "]; expected the first position repeated at the end";
      fail(where, m.str());
    }
    add(name, PlaceKind::polygon, std::move(r), where);
  }

  void geometry(const json& g, const std::string& name, const std::string& where) {
    const std::string type = type_of(g);
    if (!g.contains("coordinates")) fail(where, "geometry of type '" + type + "' without \"coordinates\"");
    const json& c = g["coordinates"];
    if (type == "Point") {
      add(name, PlaceKind::point, {position(c, where)}, where);
    } else if (type == "MultiPoint") {
      for (const Point2& p : positions(c, where, 1)) add(name, PlaceKind::point, {p}, where);
    } else if (type == "LineString") {
      add(name, PlaceKind::line, positions(c, where, 2), where);
    } else if (type == "MultiLineString") {
      if (!c.is_array()) fail(where, "expected an array of lines");
      for (const json& l : c) add(name, PlaceKind::line, positions(l, where, 2), where);
    } else if (type == "Polygon") {
      if (!c.is_array() || c.empty()) fail(where, "expected an array of rings");
      ring(name, c[0], where);
    } else if (type == "MultiPolygon") {
      if (!c.is_array()) fail(where, "expected an array of polygons");
      for (const json& poly : c) {
        if (!poly.is_array() || poly.empty()) fail(where, "expected an array of rings");
        ring(name, poly[0], where);
      }
    } else {
      fail(where, "unsupported geometry type '" + type +
                      "'; expected Point, MultiPoint, LineString, MultiLineString, Polygon or MultiPolygon");
    }
  }

  std::string path_, stem_, crs_;
  Coords coords_;
  std::vector<PlaceSettings> out_;
};

}  // namespace

PlaceSettings file_place(std::string name, PlaceKind kind, std::vector<Point2> points, Coords coords,
                         std::string crs, std::string where) {
  PlaceSettings p;
  p.name = std::move(name);
  p.kind = kind;
  // Coordinates in a named coordinate system are map coordinates in it.
  p.coords = crs.empty() ? coords : Coords::map;
  p.crs = std::move(crs);
  p.points = std::move(points);
  p.where = std::move(where);
  p.from_file = true;
  return p;
}

std::vector<PlaceSettings> read_places_geojson(const std::string& path, Coords coords) {
  // A device, a FIFO or a huge file would be read until memory runs out (or forever).
  constexpr std::uintmax_t kMaxBytes = 256u << 20;
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st))
    throw UserError(path, "is not a regular file; expected a GeoJSON file (flood.places_file)");
  if (!ec && std::filesystem::exists(st) && std::filesystem::file_size(path, ec) > kMaxBytes)
    throw UserError(path, "is larger than 256 MB; expected a GeoJSON file of places (flood.places_file)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UserError(path, "cannot open the places file (flood.places_file)");
  std::stringstream ss;
  ss << in.rdbuf();
  return GeoJsonReader(path, coords).read(ss.str());
}

}  // namespace rivulet
