// rivulet carpet meshes: the carpet's drawn quads as files other tools read.
#pragma once

#include <string>
#include <vector>

#include "rivulet/carpet.h"

namespace rivulet {

/// Writes the drawn quads as a triangle mesh (two triangles per quad) with per-vertex
/// normals, by the extension of `path` (one of kCarpetMeshFormats): PLY (binary
/// little endian, with the vertex class), OBJ, VTK PolyData (.vtp, with the vertex
/// class and surface velocity as point arrays) or glTF 2.0 binary (.glb). Atomic.
/// Throws UserError for another extension.
/// With a terrain, a .vtp carries its georeference as field data (write_vtk_georef);
/// it is binary (appended raw data) unless `binary` is false.
void write_carpet_mesh(const std::string& path, const Carpet& c, const std::vector<uint32_t>& quads,
                       const Heightfield* georef = nullptr, bool binary = true);

}  // namespace rivulet
