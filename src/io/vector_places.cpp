// Places from any vector file OGR reads (GeoPackage, Shapefile, KML, ...): every
// feature of every layer, named by its "name" field, in its layer's coordinate system.
#include <gdal_priv.h>
#include <ogr_spatialref.h>
#include <ogrsf_frmts.h>

#include <cctype>
#include <filesystem>

#include "core/gdal_support.h"
#include "rivulet/io.h"

namespace rivulet {

namespace {

// The index of the field called "name" in any case; -1 when there is none.
int name_field(OGRFeatureDefn* d) {
  for (int k = 0; k < d->GetFieldCount(); ++k) {
    std::string n = d->GetFieldDefn(k)->GetNameRef();
    for (char& c : n) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (n == "name") return k;
  }
  return -1;
}

std::vector<Point2> points_of(const OGRLineString& l) {
  std::vector<Point2> v;
  for (int k = 0; k < l.getNumPoints(); ++k) v.push_back({l.getX(k), l.getY(k)});
  return v;
}

}  // namespace

std::vector<PlaceSettings> read_places_vector(const std::string& path, Coords coords) {
  detail::register_gdal();
  detail::QuietGdal quiet;
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st) && !std::filesystem::is_directory(st))
    throw UserError(path, "is not a regular file; expected a vector file of places (flood.places_file)");
  detail::DatasetPtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_VECTOR | GDAL_OF_READONLY));
  if (!ds)
    throw UserError(path, "cannot open it as a vector file (GeoJSON, GeoPackage, Shapefile, KML, ...)" +
                              detail::gdal_suffix());
  const std::string stem = std::filesystem::path(path).stem().string();
  std::vector<PlaceSettings> out;
  for (int li = 0; li < ds->GetLayerCount(); ++li) {
    OGRLayer* layer = ds->GetLayer(li);
    std::string crs;
    if (const OGRSpatialReference* srs = layer->GetSpatialRef()) {
      char* wkt = nullptr;
      if (srs->exportToWkt(&wkt) == OGRERR_NONE && wkt) crs = wkt;
      CPLFree(wkt);
    }
    const int nf = name_field(layer->GetLayerDefn());
    layer->ResetReading();
    size_t k = 0;
    while (OGRFeature* raw = layer->GetNextFeature()) {
      std::unique_ptr<OGRFeature> f(raw);
      const std::string where = std::string("layer '") + layer->GetName() + "', feature " + std::to_string(k);
      std::string name = stem + " " + std::to_string(k++);
      if (nf >= 0 && f->IsFieldSetAndNotNull(nf)) name = f->GetFieldAsString(nf);
      const OGRGeometry* g = f->GetGeometryRef();
      if (!g) continue;  // a feature without a geometry places nothing
      auto add = [&](PlaceKind kind, std::vector<Point2> pts) {
        for (const Point2& p : pts)
          if (!std::isfinite(p[0]) || !std::isfinite(p[1]))
            throw UserError(path, where + ": expected finite coordinates");
        out.push_back(file_place(name, kind, std::move(pts), coords, crs, path + ": " + where + " ('" + name + "')"));
      };
      auto ring = [&](const OGRPolygon& poly) {
        const OGRLinearRing* r = poly.getExteriorRing();
        if (!r || r->getNumPoints() < 4) throw UserError(path, where + ": a polygon needs a ring of at least four points");
        add(PlaceKind::polygon, points_of(*r));
      };
      switch (wkbFlatten(g->getGeometryType())) {
        case wkbPoint: add(PlaceKind::point, {{g->toPoint()->getX(), g->toPoint()->getY()}}); break;
        case wkbMultiPoint:
          for (const OGRPoint* p : *g->toMultiPoint()) add(PlaceKind::point, {{p->getX(), p->getY()}});
          break;
        case wkbLineString: {
          const OGRLineString* l = g->toLineString();
          if (l->getNumPoints() < 2) throw UserError(path, where + ": a line needs at least two points");
          add(PlaceKind::line, points_of(*l));
          break;
        }
        case wkbMultiLineString:
          for (const OGRLineString* l : *g->toMultiLineString()) {
            if (l->getNumPoints() < 2) throw UserError(path, where + ": a line needs at least two points");
            add(PlaceKind::line, points_of(*l));
          }
          break;
        case wkbPolygon: ring(*g->toPolygon()); break;
        case wkbMultiPolygon:
          for (const OGRPolygon* p : *g->toMultiPolygon()) ring(*p);
          break;
        default:
          throw UserError(path, where + ": unsupported geometry " + std::string(g->getGeometryName()) +
                                    "; expected points, lines or polygons");
      }
    }
  }
  if (out.empty()) throw UserError(path, "no places in the file; expected at least one feature with a geometry");
  return out;
}

}  // namespace rivulet
