// Helpers the test files share: thread-count scopes, point clouds, sorted rows,
// scenes from TOML text, temporary directories.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "rivulet/core.h"
#include "rivulet/collide.h"
#include "rivulet/neighborhood.h"
#include "rivulet/neighbors.h"
#include "rivulet/sph.h"
#include "rivulet/scene.h"
#include "rivulet/synthetic.h"

namespace rivulet::test {

/// The model of a scene given as TOML text ("test.toml"), with --set overrides;
/// relative paths resolve against dir.
/// Expects two runs' particles to be the same, bit for bit and in the same order
/// (the thread-count tests).
inline void expect_same_particles(const Particles& a, const Particles& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a.id[k], b.id[k]) << k;
    ASSERT_EQ(a.x[k], b.x[k]) << k;
    ASSERT_EQ(a.y[k], b.y[k]) << k;
    ASSERT_EQ(a.z[k], b.z[k]) << k;
    ASSERT_EQ(a.vx[k], b.vx[k]) << k;
    ASSERT_EQ(a.vy[k], b.vy[k]) << k;
    ASSERT_EQ(a.vz[k], b.vz[k]) << k;
    ASSERT_EQ(a.density[k], b.density[k]) << k;
    ASSERT_EQ(a.pressure[k], b.pressure[k]) << k;
  }
}

inline Model model_from(const std::string& toml, const std::vector<std::string>& sets = {},
                        const std::string& dir = ".") {
  return build_model(parse_scene(toml, "test.toml", dir, sets));
}

/// A fresh directory under the system's temporary directory, removed with everything
/// in it when the object goes.
class TempDir {
 public:
  explicit TempDir(const std::string& tag) {
    static std::atomic<int> counter{0};
    path_ = std::filesystem::temp_directory_path() /
            ("rivulet_" + tag + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::string str() const { return path_.string(); }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }
  /// The path of a file in the directory, as a string.
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

/// Restores the thread count on scope exit; with threads > 0 sets it for the scope.
class ThreadScope {
 public:
  explicit ThreadScope(int threads = 0) : saved_(thread_count()) {
    if (threads > 0) set_thread_count(threads);
  }
  ~ThreadScope() { set_thread_count(saved_); }
  ThreadScope(const ThreadScope&) = delete;
  ThreadScope& operator=(const ThreadScope&) = delete;

 private:
  int saved_;
};

/// Points as three float arrays (m).
struct Cloud {
  std::vector<float> x, y, z;
  void add(double px, double py, double pz) {
    x.push_back(static_cast<float>(px));
    y.push_back(static_cast<float>(py));
    z.push_back(static_cast<float>(pz));
  }
  size_t size() const { return x.size(); }
  PointsView view() const { return {x.data(), y.data(), z.data(), x.size()}; }
};

/// Points with a per-particle skin (m).
struct SkinCloud : Cloud {
  std::vector<float> extra;
};

/// A river-like sheet, ~3 layers at spacing 0.5: `wide_share` of the points get a
/// skin up to `wide_skin` (m), the others up to 2 cm.
inline SkinCloud skin_sheet(size_t n, double wide_share, float wide_skin, unsigned seed) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<float> u(0, 1);
  SkinCloud c;
  const float side = std::sqrt(static_cast<float>(n) / 3.0f) * 0.5f;
  for (size_t i = 0; i < n; ++i) {
    const float x = side * u(g), y = side * u(g);
    c.add(x, y, 0.1f * x + 0.3f * std::sin(y) + 1.5f * u(g));
    c.extra.push_back(u(g) < wide_share ? wide_skin * u(g) : 0.02f * u(g));
  }
  return c;
}

/// The rows of a neighbour list as they are, in order: equal for two lists that hold
/// the same rows, wherever their parts keep them.
inline std::vector<std::vector<uint32_t>> rows_of(const NeighborList& l) {
  std::vector<std::vector<uint32_t>> rows(l.rows());
  for (size_t i = 0; i < l.rows(); ++i) rows[i].assign(l.begin(i), l.end(i));
  return rows;
}

/// A neighbour list holding the given rows, in one part.
inline NeighborList list_from_rows(const std::vector<std::vector<uint32_t>>& rows) {
  NeighborList l;
  l.parts.resize(1);
  for (const auto& r : rows) {
    l.offset.push_back(static_cast<uint32_t>(l.parts[0].size()));
    l.count.push_back(static_cast<uint32_t>(r.size()));
    l.part.push_back(0);
    l.parts[0].insert(l.parts[0].end(), r.begin(), r.end());
  }
  return l;
}

/// The rows of a neighbour list, each sorted: the neighbour sets.
inline std::vector<std::vector<uint32_t>> sorted_rows(const NeighborList& l) {
  std::vector<std::vector<uint32_t>> rows = rows_of(l);
  for (auto& r : rows) std::sort(r.begin(), r.end());
  return rows;
}

/// The synthetic river layer thinned to its bottom particles on every second metre
/// of x and y: a sparse single layer, one particle per 2 m, moving at 2 m/s along x.
inline Particles sparse_river_layer(const SyntheticScene& sc) {
  Particles sparse;
  const Particles& p = sc.state.p;
  for (size_t k = 0; k < p.size(); ++k) {
    const bool bottom = p.z[k] - sc.model.terrain.height(p.x[k], p.y[k]) < 1.0f;
    const int ix = static_cast<int>(std::lround(p.x[k])), iy = static_cast<int>(std::lround(p.y[k]));
    if (bottom && ix % 2 == 0 && iy % 2 == 0)
      sparse.push({p.x[k], p.y[k], p.z[k]}, {2, 0, 0}, p.radius[k], 1, static_cast<uint32_t>(k));
  }
  return sparse;
}

}  // namespace rivulet::test

// The passes over a list or bins of the tests' own: each wrapped as a Neighborhood,
// with fresh pass scratch.
namespace rivulet {

inline Neighborhood hood_of(const NeighborList& nl) {
  Neighborhood h;
  h.set_rows(nl);
  return h;
}
inline Neighborhood hood_of(const NeighborBins& b) {
  Neighborhood h;
  h.use_bins() = b;
  return h;
}
template <typename List>
size_t collide_particles(const CollisionSettings& s, Particles& p, const List& l) {
  PassScratch scratch;
  return collide_particles(s, p, hood_of(l), scratch);
}
template <typename List>
void compute_density(const SphSettings& s, KinematicView kin, const float* mass, const List& l, float* density,
                     float* pressure, size_t = 0) {
  PassScratch scratch;
  compute_density(s, kin, mass, hood_of(l), scratch, density, pressure);
}
template <typename List>
void compute_accelerations(const SphSettings& s, KinematicView kin, const float* mass, const float* density,
                           const float* pressure, const List& l, float* ax, float* ay, float* az, size_t = 0) {
  PassScratch scratch;
  compute_accelerations(s, kin, mass, density, pressure, hood_of(l), scratch, ax, ay, az);
}
inline void collide_terrain_all(const Model& m, Particles& p, const float* start_x, const float* start_y,
                                const float* start_z, float dt, Counters& c) {
  std::vector<uint8_t> status;
  collide_terrain_all(m, p, start_x, start_y, start_z, dt, c, status);
}

}  // namespace rivulet
