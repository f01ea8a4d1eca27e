#include <cstdio>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "rivulet/io.h"

#include "io/vtk_appended.h"

#include <ogr_spatialref.h>

namespace rivulet {

void write_atomic(const std::string& path, const std::function<void(std::ostream&)>& fill,
                  bool binary) {
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, binary ? std::ios::binary : std::ios::out);
    if (!out) throw UserError(path, "cannot create the file (is the directory writable?)");
    try {
      fill(out);
    } catch (...) {
      out.close();
      std::filesystem::remove(tmp);
      throw;
    }
    out.flush();
    if (!out) {
      out.close();
      std::filesystem::remove(tmp);
      throw UserError(path, "writing failed (disk full?)");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp);
    throw UserError(path, "cannot rename the finished file into place: " + ec.message());
  }
}

namespace {

template <typename F>
void ascii_array(std::ostream& o, const char* type, const char* name, int comps, size_t n, F value) {
  o << "        <DataArray type=\"" << type << "\" Name=\"" << name
    << "\" NumberOfComponents=\"" << comps << "\" format=\"ascii\">\n          ";
  for (size_t k = 0; k < n; ++k) {
    value(o, k);
    o << ((k + 1) % 8 == 0 ? "\n          " : " ");
  }
  o << "\n        </DataArray>\n";
}

}  // namespace

bool crs_name(const Heightfield& t, std::string& name, std::string& code) {
  name.clear(), code.clear();
  if (t.projection_wkt.empty()) return false;
  OGRSpatialReference srs;
  if (srs.importFromWkt(t.projection_wkt.c_str()) != OGRERR_NONE) return false;
  if (srs.GetName()) name = srs.GetName();
  const char* auth = srs.GetAuthorityName(nullptr);
  const char* c = srs.GetAuthorityCode(nullptr);
  if (auth && c) code = std::string(auth) + ":" + c;
  return true;
}

namespace {

// The coordinate system's name, "" without one.
std::string crs_name(const Heightfield& t) {
  std::string name, code;
  crs_name(t, name, code);
  return name;
}

}  // namespace

std::string ply_georef_comments(const Heightfield& t) {
  char b[160];
  std::snprintf(b, sizeof b, "comment map_origin %.17g %.17g\ncomment map_per_metre %.17g %.17g\n", t.map_x(0), t.map_y(0),
                t.map_x(1) - t.map_x(0), t.map_y(1) - t.map_y(0));
  std::string name = crs_name(t);
  for (char& ch : name)
    if (ch == '\n' || ch == '\r') ch = ' ';
  return "comment crs_name " + (name.empty() ? std::string("none") : name) + "\n" + b;
}

void write_vtk_georef(std::ostream& o, const Heightfield& t) {
  const std::string name = crs_name(t);
  // A VTK string array in ASCII: each character's code, each string ended by a 0.
  auto string_array = [&](const char* array, const std::string& v) {
    o << "      <DataArray type=\"String\" Name=\"" << array << "\" NumberOfTuples=\"1\" format=\"ascii\">\n        ";
    for (unsigned char ch : v) o << int(ch) << ' ';
    o << "0\n      </DataArray>\n";
  };
  const auto saved = o.precision(17);
  o << "    <FieldData>\n";
  string_array("crs_wkt", t.projection_wkt);
  string_array("crs_name", name);
  o << "      <DataArray type=\"Float64\" Name=\"map_origin\" NumberOfTuples=\"2\" format=\"ascii\">"
    << t.map_x(0) << ' ' << t.map_y(0) << "</DataArray>\n"
    << "      <DataArray type=\"Float64\" Name=\"map_per_metre\" NumberOfTuples=\"2\" format=\"ascii\">"
    << (t.map_x(1) - t.map_x(0)) << ' ' << (t.map_y(1) - t.map_y(0)) << "</DataArray>\n"
    << "    </FieldData>\n";
  o.precision(saved);
}

void write_vtp(const std::string& path, const Particles& p, const Heightfield* georef, bool binary) {
  const size_t n = p.size();
  const char* header = "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
                       "header_type=\"UInt64\">\n  <PolyData>\n";
  auto piece = [&](std::ostream& o) {
    if (georef) write_vtk_georef(o, *georef);
    o << "    <Piece NumberOfPoints=\"" << n << "\" NumberOfVerts=\"" << n
      << "\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n"
      << "      <PointData Scalars=\"density\" Vectors=\"velocity\">\n";
  };
  if (binary) {
    write_atomic(
        path,
        [&](std::ostream& o) {
          detail::VtkAppended a;
          std::vector<float> v3(3 * n);
          auto triple = [&](const std::vector<float>& x, const std::vector<float>& y, const std::vector<float>& z) {
            for (size_t k = 0; k < n; ++k) v3[3 * k] = x[k], v3[3 * k + 1] = y[k], v3[3 * k + 2] = z[k];
            return v3;
          };
          o << header;
          piece(o);
          a.array(o, "Float32", "velocity", 3, triple(p.vx, p.vy, p.vz));
          a.array(o, "Float32", "radius", 1, p.radius);
          a.array(o, "Float32", "density", 1, p.density);
          a.array(o, "Float32", "pressure", 1, p.pressure);
          std::vector<uint8_t> flags(n);
          for (size_t k = 0; k < n; ++k) flags[k] = p.flags[k] & (kFrozen | kTouched);
          a.array(o, "UInt8", "flags", 1, flags);
          a.array(o, "UInt32", "id", 1, p.id);
          o << "      </PointData>\n      <Points>\n";
          a.array(o, "Float32", "position", 3, triple(p.x, p.y, p.z));
          o << "      </Points>\n      <Verts>\n";
          // Int32 cell indices (4 bytes each, not 8): particle counts stay far below 2^31.
          std::vector<int32_t> idx(n);
          for (size_t k = 0; k < n; ++k) idx[k] = static_cast<int32_t>(k);
          a.array(o, "Int32", "connectivity", 1, idx);
          for (size_t k = 0; k < n; ++k) idx[k] = static_cast<int32_t>(k + 1);
          a.array(o, "Int32", "offsets", 1, idx);
          o << "      </Verts>\n    </Piece>\n  </PolyData>\n";
          a.finish(o);
          o << "</VTKFile>\n";
        },
        true);
    return;
  }
  write_atomic(path, [&](std::ostream& o) {
    o.precision(9);  // every float exactly
    o << header;
    piece(o);
    ascii_array(o, "Float32", "velocity", 3, n,
                [&](std::ostream& s, size_t k) { s << p.vx[k] << ' ' << p.vy[k] << ' ' << p.vz[k]; });
    ascii_array(o, "Float32", "radius", 1, n, [&](std::ostream& s, size_t k) { s << p.radius[k]; });
    ascii_array(o, "Float32", "density", 1, n, [&](std::ostream& s, size_t k) { s << p.density[k]; });
    ascii_array(o, "Float32", "pressure", 1, n, [&](std::ostream& s, size_t k) { s << p.pressure[k]; });
    ascii_array(o, "UInt8", "flags", 1, n,
                [&](std::ostream& s, size_t k) { s << int(p.flags[k] & (kFrozen | kTouched)); });
    ascii_array(o, "UInt32", "id", 1, n, [&](std::ostream& s, size_t k) { s << p.id[k]; });
    o << "      </PointData>\n      <Points>\n";
    ascii_array(o, "Float32", "position", 3, n,
                [&](std::ostream& s, size_t k) { s << p.x[k] << ' ' << p.y[k] << ' ' << p.z[k]; });
    o << "      </Points>\n      <Verts>\n";
    ascii_array(o, "Int64", "connectivity", 1, n, [&](std::ostream& s, size_t k) { s << k; });
    ascii_array(o, "Int64", "offsets", 1, n, [&](std::ostream& s, size_t k) { s << k + 1; });
    o << "      </Verts>\n    </Piece>\n  </PolyData>\n</VTKFile>\n";
  });
}

}  // namespace rivulet
