// Carpet meshes as files other tools read: binary PLY, Wavefront OBJ, VTK PolyData and
// glTF 2.0 binary, each written atomically (a temporary name, then a rename).
#include "rivulet/carpet_mesh.h"

#include <algorithm>
#include <array>
#include <sstream>
#include <unordered_map>

#include "io/vtk_appended.h"
#include "rivulet/io.h"

namespace rivulet {

namespace {

// One mesh vertex: position, normal, class and surface velocity.
struct V {
  float x, y, z;
  Vec3 n;
  uint8_t cls;
  std::array<float, 2> u;
};

// The drawn quads as vertices (numbered in order of first use) and triangles.
struct Mesh {
  std::vector<V> vs;
  std::vector<uint32_t> tris;
};

Mesh mesh_of(const Carpet& c, const std::vector<uint32_t>& quads) {
  const int nv1 = c.vertices_x();
  std::unordered_map<uint32_t, uint32_t> number;
  std::vector<uint32_t> verts;
  Mesh m;
  auto use = [&](uint32_t v) {
    auto [it, fresh] = number.emplace(v, static_cast<uint32_t>(verts.size()));
    if (fresh) verts.push_back(v);
    return it->second;
  };
  for (uint32_t q : quads) {
    const uint32_t a = use(q), b = use(q + 1), cc = use(q + nv1 + 1), d = use(q + nv1);
    m.tris.insert(m.tris.end(), {a, b, cc, a, cc, d});
  }
  m.vs.reserve(verts.size());
  for (uint32_t v : verts) {
    const int i = static_cast<int>(v % nv1), j = static_cast<int>(v / nv1);
    m.vs.push_back({c.vertex_x(i), c.vertex_y(j), c.height(i, j), c.normal(i, j),
                    static_cast<uint8_t>(c.vertex_class(i, j)), c.velocity(i, j)});
  }
  return m;
}

void write_ply(const std::string& path, const std::vector<V>& vs, const std::vector<uint32_t>& tris) {
  write_atomic(path, [&](std::ostream& out) {
    out << "ply\nformat binary_little_endian 1.0\ncomment rivulet carpet\n"
        << "element vertex " << vs.size() << "\nproperty float x\nproperty float y\nproperty float z\n"
        << "property float nx\nproperty float ny\nproperty float nz\nproperty uchar class\n"
        << "element face " << tris.size() / 3 << "\nproperty list uchar int vertex_indices\nend_header\n";
    for (const V& v : vs) {
      const float f[6] = {v.x, v.y, v.z, v.n.x, v.n.y, v.n.z};
      out.write(reinterpret_cast<const char*>(f), sizeof(f));
      out.put(static_cast<char>(v.cls));
    }
    for (size_t t = 0; t < tris.size(); t += 3) {
      out.put(3);
      const int32_t ix[3] = {int32_t(tris[t]), int32_t(tris[t + 1]), int32_t(tris[t + 2])};
      out.write(reinterpret_cast<const char*>(ix), sizeof(ix));
    }
  }, true);
}

void write_obj(const std::string& path, const std::vector<V>& vs, const std::vector<uint32_t>& tris) {
  write_atomic(path, [&](std::ostream& out) {
    out << "# rivulet carpet: " << vs.size() << " vertices, " << tris.size() / 3 << " triangles\n";
    for (const V& v : vs) out << "v " << v.x << ' ' << v.y << ' ' << v.z << '\n';
    for (const V& v : vs) out << "vn " << v.n.x << ' ' << v.n.y << ' ' << v.n.z << '\n';
    for (size_t t = 0; t < tris.size(); t += 3)
      out << "f " << tris[t] + 1 << "//" << tris[t] + 1 << ' ' << tris[t + 1] + 1 << "//" << tris[t + 1] + 1 << ' '
          << tris[t + 2] + 1 << "//" << tris[t + 2] + 1 << '\n';
  });
}

void write_mesh_vtp(const std::string& path, const std::vector<V>& vs, const std::vector<uint32_t>& tris,
                    const Heightfield* georef, bool binary) {
  const size_t nt = tris.size() / 3;
  auto head = [&](std::ostream& out) {
    out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
           "header_type=\"UInt64\">\n<PolyData>\n";
    if (georef) write_vtk_georef(out, *georef);
    out << "<Piece NumberOfPoints=\"" << vs.size() << "\" NumberOfPolys=\"" << nt << "\">\n";
  };
  if (binary) {
    write_atomic(
        path,
        [&](std::ostream& out) {
          detail::VtkAppended a;
          std::vector<float> f3(3 * vs.size()), f2(2 * vs.size());
          std::vector<uint8_t> cls(vs.size());
          head(out);
          for (size_t k = 0; k < vs.size(); ++k) f3[3 * k] = vs[k].x, f3[3 * k + 1] = vs[k].y, f3[3 * k + 2] = vs[k].z;
          out << "<Points>\n";
          a.array(out, "Float32", "position", 3, f3, "");
          out << "</Points>\n<PointData Normals=\"normal\">\n";
          for (size_t k = 0; k < vs.size(); ++k) f3[3 * k] = vs[k].n.x, f3[3 * k + 1] = vs[k].n.y, f3[3 * k + 2] = vs[k].n.z;
          a.array(out, "Float32", "normal", 3, f3, "");
          for (size_t k = 0; k < vs.size(); ++k) cls[k] = vs[k].cls;
          a.array(out, "UInt8", "class", 1, cls, "");
          for (size_t k = 0; k < vs.size(); ++k) f2[2 * k] = vs[k].u[0], f2[2 * k + 1] = vs[k].u[1];
          a.array(out, "Float32", "velocity", 2, f2, "");
          out << "</PointData>\n<Polys>\n";
          std::vector<int32_t> conn(tris.begin(), tris.end()), offs(nt);
          for (size_t t = 0; t < nt; ++t) offs[t] = static_cast<int32_t>(3 * (t + 1));
          a.array(out, "Int32", "connectivity", 1, conn, "");
          a.array(out, "Int32", "offsets", 1, offs, "");
          out << "</Polys>\n</Piece>\n</PolyData>\n";
          a.finish(out);
          out << "</VTKFile>\n";
        },
        true);
    return;
  }
  write_atomic(path, [&](std::ostream& out) {
    out.precision(9);  // every float exactly
    head(out);
    out << "<Points><DataArray type=\"Float32\" Name=\"position\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (const V& v : vs) out << v.x << ' ' << v.y << ' ' << v.z << '\n';
    out << "</DataArray></Points>\n<PointData Normals=\"normal\">\n"
        << "<DataArray type=\"Float32\" Name=\"normal\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (const V& v : vs) out << v.n.x << ' ' << v.n.y << ' ' << v.n.z << '\n';
    out << "</DataArray>\n<DataArray type=\"UInt8\" Name=\"class\" format=\"ascii\">\n";
    for (const V& v : vs) out << int(v.cls) << '\n';
    out << "</DataArray>\n<DataArray type=\"Float32\" Name=\"velocity\" NumberOfComponents=\"2\" format=\"ascii\">\n";
    for (const V& v : vs) out << v.u[0] << ' ' << v.u[1] << '\n';
    out << "</DataArray>\n</PointData>\n<Polys><DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">\n";
    for (size_t t = 0; t < tris.size(); t += 3) out << tris[t] << ' ' << tris[t + 1] << ' ' << tris[t + 2] << '\n';
    out << "</DataArray>\n<DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">\n";
    for (size_t t = 3; t <= tris.size(); t += 3) out << t << '\n';
    out << "</DataArray></Polys>\n</Piece></PolyData>\n</VTKFile>\n";
  });
}

void write_glb(const std::string& path, const std::vector<V>& vs, const std::vector<uint32_t>& tris) {
  // glTF 2.0 binary: a JSON chunk describing one indexed triangle mesh and a BIN
  // chunk with the positions, normals and indices. glTF is y-up, so the node
  // turns rivulet's z-up world by -90 degrees about x.
  std::string bin;
  auto put = [&bin](const void* p, size_t n) { bin.append(static_cast<const char*>(p), n); };
  float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  for (size_t k = 0; k < vs.size(); ++k) {
    const float q[3] = {vs[k].x, vs[k].y, vs[k].z};
    for (int a = 0; a < 3; ++a) {
      lo[a] = k ? std::min(lo[a], q[a]) : q[a];
      hi[a] = k ? std::max(hi[a], q[a]) : q[a];
    }
    put(q, sizeof q);
  }
  const size_t normals_at = bin.size();
  for (const V& v : vs) {
    const float q[3] = {v.n.x, v.n.y, v.n.z};
    put(q, sizeof q);
  }
  const size_t indices_at = bin.size();
  put(tris.data(), tris.size() * sizeof(uint32_t));
  while (bin.size() % 4) bin.push_back('\0');
  std::ostringstream js;
  js.precision(9);  // min/max must bound the stored floats exactly
  js << "{\"asset\":{\"version\":\"2.0\",\"generator\":\"rivulet\"},\"scene\":0,\"scenes\":[{\"nodes\":[0]}],"
     << "\"nodes\":[{\"mesh\":0,\"rotation\":[-0.70710678,0,0,0.70710678]}],"
     << "\"meshes\":[{\"name\":\"carpet\",\"primitives\":[{\"attributes\":{\"POSITION\":0,\"NORMAL\":1},"
     << "\"indices\":2,\"mode\":4}]}],\"buffers\":[{\"byteLength\":" << bin.size() << "}],"
     << "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":0,\"byteLength\":" << normals_at << ",\"target\":34962},"
     << "{\"buffer\":0,\"byteOffset\":" << normals_at << ",\"byteLength\":" << indices_at - normals_at
     << ",\"target\":34962},{\"buffer\":0,\"byteOffset\":" << indices_at
     << ",\"byteLength\":" << tris.size() * sizeof(uint32_t) << ",\"target\":34963}],"
     << "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":" << vs.size()
     << ",\"type\":\"VEC3\",\"min\":[" << lo[0] << ',' << lo[1] << ',' << lo[2] << "],\"max\":[" << hi[0] << ','
     << hi[1] << ',' << hi[2] << "]},{\"bufferView\":1,\"componentType\":5126,\"count\":" << vs.size()
     << ",\"type\":\"VEC3\"},{\"bufferView\":2,\"componentType\":5125,\"count\":" << tris.size()
     << ",\"type\":\"SCALAR\"}]}";
  std::string json = js.str();
  while (json.size() % 4) json.push_back(' ');
  write_atomic(path, [&](std::ostream& out) {
    auto u32 = [&out](uint32_t v) {
      const unsigned char b[4] = {static_cast<unsigned char>(v), static_cast<unsigned char>(v >> 8),
                                  static_cast<unsigned char>(v >> 16), static_cast<unsigned char>(v >> 24)};
      out.write(reinterpret_cast<const char*>(b), 4);
    };
    u32(0x46546C67u);  // "glTF"
    u32(2);
    u32(static_cast<uint32_t>(12 + 8 + json.size() + 8 + bin.size()));
    u32(static_cast<uint32_t>(json.size()));
    u32(0x4E4F534Au);  // "JSON"
    out << json;
    u32(static_cast<uint32_t>(bin.size()));
    u32(0x004E4942u);  // "BIN"
    out.write(bin.data(), static_cast<std::streamsize>(bin.size()));
  }, true);
}

}  // namespace

void write_carpet_mesh(const std::string& path, const Carpet& c, const std::vector<uint32_t>& quads,
                       const Heightfield* georef, bool binary) {
  // By extension, in the order of kCarpetMeshFormats; only .vtp holds a georeference
  // and has a binary and an ASCII form.
  using Writer = void (*)(const std::string&, const Mesh&, const Heightfield*, bool);
  static constexpr Writer kWriters[] = {
      [](const std::string& p, const Mesh& m, const Heightfield*, bool) { write_ply(p, m.vs, m.tris); },
      [](const std::string& p, const Mesh& m, const Heightfield*, bool) { write_obj(p, m.vs, m.tris); },
      [](const std::string& p, const Mesh& m, const Heightfield* g, bool b) { write_mesh_vtp(p, m.vs, m.tris, g, b); },
      [](const std::string& p, const Mesh& m, const Heightfield*, bool) { write_glb(p, m.vs, m.tris); }};
  static_assert(std::size(kWriters) == std::size(kCarpetMeshFormats));
  const size_t dot = path.rfind('.');
  const std::string ext = dot == std::string::npos ? "" : path.substr(dot + 1);
  for (size_t k = 0; k < std::size(kCarpetMeshFormats); ++k)
    if (ext == kCarpetMeshFormats[k]) {
      kWriters[k](path, mesh_of(c, quads), georef, binary);
      return;
    }
  throw UserError(path, "unknown carpet mesh format (expected the extension " + carpet_mesh_format_list() + ")");
}

}  // namespace rivulet
