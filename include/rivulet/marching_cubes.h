// rivulet marching cubes: the baseline the paper compares its carpet with, a surface
// extracted from a smoothed particle density on a regular 3D grid.
#pragma once

#include <cstdint>
#include <vector>

#include "rivulet/carpet.h"
#include "rivulet/state.h"
#include "rivulet/terrain.h"

namespace rivulet {

/// A triangle mesh: positions (x, y, z per vertex) and vertex indices (3 per triangle).
struct TriangleMesh {
  std::vector<float> xyz;
  std::vector<uint32_t> tri;
  size_t vertices() const { return xyz.size() / 3; }
  size_t triangles() const { return tri.size() / 3; }
};

/// The field and grid of the extraction. The field is a normalised density,
/// phi(x) = sum_j (1 - |x - x_j|^2 / R^2)^3 over |x - x_j| < R with R = support * r_j;
/// the surface is phi = iso. With support 2 and iso 0.42 (= (3/4)^3) a lone particle
/// gives a sphere of its own radius.
struct MarchingCubesSettings {
  float cell = 0.5f;     ///< grid spacing (m): the surface's resolution
  float support = 2.0f;  ///< kernel support in particle radii
  float iso = 0.421875f; ///< iso-value of phi
};

/// Extracts the iso-surface over the particles' bounding box. The case table (256
/// corner configurations) is generated from the cube's faces: on each face the
/// iso-line separates the inside corners (a diagonal face keeps its two inside corners
/// apart, the same choice from both cubes that share it), and the segments of the six
/// faces close into loops that are fanned into triangles, so the mesh is watertight.
/// Vertices on a grid edge are shared between cubes.
TriangleMesh marching_cubes(const Particles& p, const MarchingCubesSettings& s);

/// Coverage of the wet terrain (as carpet_coverage) by a mesh: a wet cell is covered
/// when the mesh's topmost point over its centre is above the terrain.
Coverage mesh_coverage(const TriangleMesh& m, const Heightfield& t, const Particles& p, float wet_radius,
                       float cell);

/// Height error of a surface against the topmost particles: in each cell of edge
/// `cell` (horizontally) the particle with the highest top z + r, and the surface's
/// height over its centre. Where the surface has nothing over it, the point is missed.
struct HeightError {
  size_t points = 0, missed = 0;
  double mean_abs = 0, max_abs = 0;  ///< (m), over the points not missed
};
/// The topmost particle of each occupied cell, as indices.
std::vector<uint32_t> topmost_particles(const Particles& p, float cell);
HeightError carpet_height_error(const Carpet& c, const Particles& p, float cell);
HeightError mesh_height_error(const TriangleMesh& m, const Particles& p, float cell);

/// The loops of the generated case table for a configuration of inside corners (bit c
/// set: corner c = x + 2y + 4z is inside), each a list of cube edges; for tests.
std::vector<std::vector<int>> marching_cubes_case(int mask);

}  // namespace rivulet
