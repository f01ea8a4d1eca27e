// rivulet output: VTK particle files and atomic file writing.
#pragma once

#include <functional>
#include <ostream>
#include <string>

#include <vector>

#include "rivulet/scenario.h"
#include "rivulet/state.h"
#include "rivulet/terrain.h"

namespace rivulet {

/// Writes a file atomically: `fill` writes to a temporary name beside `path`, which is
/// renamed over `path` only when everything was written. Throws UserError on failure.
void write_atomic(const std::string& path, const std::function<void(std::ostream&)>& fill,
                  bool binary = false);

/// VTK XML PolyData (.vtp) of the particles: points and the arrays velocity, radius,
/// density, pressure, flags (bit 0 frozen, bit 1 touched the terrain), id. With a
/// terrain, its georeference as field data (write_vtk_georef). Binary (appended raw
/// data, 4 bytes a float) unless `binary` is false, then ASCII (9 significant digits:
/// every float exactly).
void write_vtp(const std::string& path, const Particles& p, const Heightfield* georef = nullptr, bool binary = true);

/// A VTK XML <FieldData> element that places a file's local metres on the map: crs_wkt
/// (the terrain's coordinate system as WKT, one string; empty without one), crs_name,
/// map_origin (the map coordinates of the local origin, 2 values) and map_per_metre
/// (map units per local metre east and north: 1 in a projected system in metres), so
/// that map = map_origin + map_per_metre * local; heights are the terrain's (m).
void write_vtk_georef(std::ostream& o, const Heightfield& t);
/// The terrain's coordinate system read from its WKT: its name ("WGS 84", "" when it has
/// none) and authority code ("EPSG:4326", "" when it has none); false without a WKT or
/// with one OGR cannot read.
bool crs_name(const Heightfield& t, std::string& name, std::string& code);
/// The same as PLY header comments: "comment crs_name ...", "comment map_origin X Y",
/// "comment map_per_metre SX SY", one line each.
std::string ply_georef_comments(const Heightfield& t);

/// Reads places of interest from a GeoJSON file: a FeatureCollection (or one Feature or
/// geometry) of Point, MultiPoint, LineString, MultiLineString, Polygon and
/// MultiPolygon geometries (a polygon's outer ring); the name is properties.name, else
/// "<file stem> <feature index>". Coordinates are taken as `coords`. Throws UserError
/// naming the file and line on unreadable JSON, an unknown geometry, a ring that does
/// not close or a coordinate that is not a number pair.
std::vector<PlaceSettings> read_places_geojson(const std::string& path, Coords coords);

/// A place read from a file: its points in `crs` when that is set (map coordinates of
/// that coordinate system), else in `coords`; `where` ("FILE: feature K") for messages.
PlaceSettings file_place(std::string name, PlaceKind kind, std::vector<Point2> points, Coords coords,
                         std::string crs, std::string where);

/// Reads places of interest from any vector file OGR opens (GeoPackage, Shapefile, KML,
/// GML, ...): every feature of every layer with a point, line or polygon geometry (or
/// their multi-part forms; a polygon's outer ring), named by its "name" field (any
/// case), else "<file stem> <index>". A layer with a coordinate system gives its
/// points in it (PlaceSettings::crs, transformed to the terrain's when the model is
/// built); one without takes `coords`. Throws UserError naming the file, the layer and
/// the feature.
std::vector<PlaceSettings> read_places_vector(const std::string& path, Coords coords);

}  // namespace rivulet
