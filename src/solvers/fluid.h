// Internal: what the solvers share: the step's start positions (every solver), and
// for the weakly compressible one the solid's per-particle samples, the water depth
// for the bed friction and the log the summary reports.
#pragma once

#include <cmath>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "rivulet/boundary.h"
#include "rivulet/state.h"
#include "rivulet/terrain.h"

namespace rivulet {

class Solver;
struct Model;
/// The weakly compressible solver (wcsph.cpp).
std::unique_ptr<Solver> make_wcsph_solver(const Model& m);
/// The divergence-free solver (dfsph.cpp).
std::unique_ptr<Solver> make_dfsph_solver(const Model& m);

/// The boundary under each particle (FluidBoundary::at), as arrays.
struct FluidArrays {
  std::vector<float> gamma;       ///< the solid's volume fraction Gamma
  std::vector<float> gx, gy, gz;  ///< the gradient of the solid's volume fraction (1/m)
  std::vector<float> ma[6], mb[6];  ///< BoundarySample::ma, mb: the solid's pressure extrapolation along and across its faces
  std::vector<float> bnx, bny, bnz, bd;  ///< the terrain's normal and the distance to its plane (m)
  void sample(const FluidBoundary& b, const Particles& p, double t);
  size_t bytes() const;
};

/// The water's depth over the terrain on a grid of cells about a kernel radius wide:
/// per cell, the highest top (centre + radius) of its particles above the terrain.
struct DepthGrid {
  double x0 = 0, y0 = 0, inv = 1;
  int nx = 0, ny = 0;
  std::vector<uint32_t> top;  // float bits of the depth (m), >= 0
  /// From the particles and their distance to the terrain (FluidArrays::bd, bnz).
  void build(const Particles& p, const FluidArrays& a, float cell);
  /// The depth at (x, y) (m).
  float at(float x, float y) const;
  size_t bytes() const { return top.capacity() * sizeof(uint32_t); }
};

/// Manning's n over the bed: the scene's, or its raster's (Model::manning_map).
struct BedFriction {
  float g = 0;                       ///< |g| (m/s^2)
  float n = 0;                       ///< sph.manning
  const Heightfield* map = nullptr;  ///< null: n everywhere
  BedFriction(const Model& m);
  bool on() const { return n > 0 || map != nullptr; }
  /// |g| n^2 at (x, y), for manning_drag.
  float fric(float x, float y) const {
    const float k = map ? map->height(x, y) : n;
    return g * k * k;
  }
};

/// Manning's bed stress on velocity (ux, uy, uz) over step dt (s): the acceleration
/// -g n^2 |u_t| u_t / d^(4/3) on the part u_t along the bed of normal (nx, ny, nz),
/// over the whole water column of depth d (m), taken implicitly in |u_t|. fric is
/// |g| n^2.
inline void manning_drag(float fric, float dt, float d, float nx, float ny, float nz, float& ux, float& uy, float& uz) {
  const float un = ux * nx + uy * ny + uz * nz;
  const float tx = ux - un * nx, ty = uy - un * ny, tz = uz - un * nz;
  const float kf = fric * std::sqrt(tx * tx + ty * ty + tz * tz) / (d * std::cbrt(d));
  const float f = 1.0f / (1.0f + dt * kf);
  ux = un * nx + f * tx;
  uy = un * ny + f * ty;
  uz = un * nz + f * tz;
}

/// Copies the particles' positions into x0, y0, z0.
void save_start(const Particles& p, std::vector<float>& x0, std::vector<float>& y0, std::vector<float>& z0);

/// The largest speed over the particles (m/s).
float max_speed(const Particles& p);

/// The steps of a run, for summary.json's "solver".
class StepLog {
 public:
  void record(double dt, double mach, double mean_density_error, double max_density_error, double sound_speed);
  std::vector<std::pair<std::string, double>> stats() const;

 private:
  uint64_t steps_ = 0;
  double dt_sum_ = 0, dt_min_ = 0, dt_max_ = 0, mach_max_ = 0, c0_ = 0;
  uint64_t mach_over_ = 0;
  double mean_err_ = 0, max_err_ = 0, worst_mean_err_ = 0;
};

}  // namespace rivulet
