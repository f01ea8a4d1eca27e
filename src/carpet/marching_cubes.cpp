#include "rivulet/marching_cubes.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "carpet/wet_cells.h"

namespace rivulet {

namespace {

// Cube corners c = x + 2y + 4z; the 12 edges by their corner pairs.
constexpr int kEdge[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7},   // along x
                              {0, 2}, {1, 3}, {4, 6}, {5, 7},   // along y
                              {0, 4}, {1, 5}, {2, 6}, {3, 7}};  // along z
// The six faces, corners counter-clockwise seen from outside the cube.
constexpr int kFace[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};

int edge_of(int a, int b) {
  for (int e = 0; e < 12; ++e)
    if ((kEdge[e][0] == a && kEdge[e][1] == b) || (kEdge[e][0] == b && kEdge[e][1] == a)) return e;
  return -1;
}

using Case = std::vector<std::vector<int>>;

Case make_case(int mask) {
  auto in = [mask](int c) { return (mask >> c) & 1; };
  // On each face, each run of inside corners (in the counter-clockwise order) is cut
  // off by one segment, from the edge where the walk enters it to the edge where it
  // leaves. A cube edge is left on one of its faces and entered on the other, so
  // every intersected edge has exactly one successor.
  int next[12];
  std::fill(std::begin(next), std::end(next), -1);
  for (const auto& f : kFace) {
    for (int k = 0; k < 4; ++k) {
      const int prev = f[(k + 3) % 4], cur = f[k];
      if (in(prev) || !in(cur)) continue;  // k starts a run of inside corners
      int last = k;
      while (in(f[(last + 1) % 4])) last = (last + 1) % 4;
      const int entry = edge_of(prev, cur), exit = edge_of(f[last], f[(last + 1) % 4]);
      next[entry] = exit;
    }
  }
  Case loops;
  bool used[12] = {false};
  for (int e = 0; e < 12; ++e) {
    if (next[e] < 0 || used[e]) continue;
    std::vector<int> loop;
    for (int x = e; !used[x]; x = next[x]) {
      used[x] = true;
      loop.push_back(x);
    }
    loops.push_back(loop);
  }
  return loops;
}

const std::array<Case, 256>& table() {
  static const std::array<Case, 256> t = [] {
    std::array<Case, 256> a;
    for (int m = 0; m < 256; ++m) a[m] = make_case(m);
    return a;
  }();
  return t;
}

}  // namespace

std::vector<std::vector<int>> marching_cubes_case(int mask) { return table()[static_cast<size_t>(mask & 255)]; }

TriangleMesh marching_cubes(const Particles& p, const MarchingCubesSettings& s) {
  TriangleMesh mesh;
  if (p.size() == 0 || !(s.cell > 0)) return mesh;
  float rmax = 0;
  float lo[3] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::max(), std::numeric_limits<float>::max()};
  float hi[3] = {-lo[0], -lo[0], -lo[0]};
  for (size_t k = 0; k < p.size(); ++k) {
    const float q[3] = {p.x[k], p.y[k], p.z[k]};
    if (!(std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2]))) continue;
    rmax = std::max(rmax, p.radius[k]);
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], q[a]);
      hi[a] = std::max(hi[a], q[a]);
    }
  }
  if (!(rmax > 0)) return mesh;
  const float R = s.support * rmax, c = s.cell;
  int n[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] -= R + c;
    n[a] = static_cast<int>(std::ceil((hi[a] + R + c - lo[a]) / c)) + 1;
  }
  const size_t nodes = static_cast<size_t>(n[0]) * n[1] * n[2];
  if (nodes > 400000000) throw UserError("marching cubes", "the grid would exceed 4e8 nodes; use a larger cell");
  auto node = [&](int i, int j, int k) { return (static_cast<size_t>(k) * n[1] + j) * n[0] + i; };
  // The field at the grid nodes, particle by particle.
  std::vector<float> phi(nodes, 0.0f);
  for (size_t q = 0; q < p.size(); ++q) {
    const float px = p.x[q], py = p.y[q], pz = p.z[q], Rq = s.support * p.radius[q];
    if (!(std::isfinite(px) && std::isfinite(py) && std::isfinite(pz)) || !(Rq > 0)) continue;
    const float inv = 1.0f / (Rq * Rq);
    const int i0 = std::max(0, static_cast<int>(std::ceil((px - Rq - lo[0]) / c)));
    const int i1 = std::min(n[0] - 1, static_cast<int>(std::floor((px + Rq - lo[0]) / c)));
    const int j0 = std::max(0, static_cast<int>(std::ceil((py - Rq - lo[1]) / c)));
    const int j1 = std::min(n[1] - 1, static_cast<int>(std::floor((py + Rq - lo[1]) / c)));
    const int k0 = std::max(0, static_cast<int>(std::ceil((pz - Rq - lo[2]) / c)));
    const int k1 = std::min(n[2] - 1, static_cast<int>(std::floor((pz + Rq - lo[2]) / c)));
    for (int k = k0; k <= k1; ++k)
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) {
          const float dx = lo[0] + i * c - px, dy = lo[1] + j * c - py, dz = lo[2] + k * c - pz;
          const float u = 1.0f - (dx * dx + dy * dy + dz * dz) * inv;
          if (u > 0) phi[node(i, j, k)] += u * u * u;
        }
  }
  // One vertex per intersected grid edge, shared by the cubes around it; keyed by
  // (lower node, axis).
  std::unordered_map<uint64_t, uint32_t> vertex;
  auto edge_vertex = [&](int i, int j, int k, int axis) {
    const uint64_t key = uint64_t(node(i, j, k)) * 3 + axis;
    auto [it, fresh] = vertex.emplace(key, static_cast<uint32_t>(mesh.xyz.size() / 3));
    if (fresh) {
      const int di = axis == 0, dj = axis == 1, dk = axis == 2;
      const float a = phi[node(i, j, k)], b = phi[node(i + di, j + dj, k + dk)];
      const float t = std::clamp((s.iso - a) / (b - a), 0.0f, 1.0f);
      mesh.xyz.insert(mesh.xyz.end(), {lo[0] + (i + t * di) * c, lo[1] + (j + t * dj) * c, lo[2] + (k + t * dk) * c});
    }
    return it->second;
  };
  const auto& tab = table();
  for (int k = 0; k + 1 < n[2]; ++k)
    for (int j = 0; j + 1 < n[1]; ++j)
      for (int i = 0; i + 1 < n[0]; ++i) {
        int mask = 0;
        for (int corner = 0; corner < 8; ++corner)
          mask |= (phi[node(i + (corner & 1), j + ((corner >> 1) & 1), k + ((corner >> 2) & 1))] > s.iso) << corner;
        if (mask == 0 || mask == 255) continue;
        for (const auto& loop : tab[static_cast<size_t>(mask)]) {
          uint32_t ids[12];
          for (size_t q = 0; q < loop.size(); ++q) {
            const int e = loop[q], a = kEdge[e][0];
            const int axis = e < 4 ? 0 : e < 8 ? 1 : 2;
            ids[q] = edge_vertex(i + (a & 1), j + ((a >> 1) & 1), k + ((a >> 2) & 1), axis);
          }
          for (size_t q = 1; q + 1 < loop.size(); ++q) mesh.tri.insert(mesh.tri.end(), {ids[0], ids[q], ids[q + 1]});
        }
      }
  return mesh;
}

std::vector<uint32_t> topmost_particles(const Particles& p, float cell) {
  std::unordered_map<uint64_t, uint32_t> best;
  for (size_t k = 0; k < p.size(); ++k) {
    if (!(std::isfinite(p.x[k]) && std::isfinite(p.y[k]) && std::isfinite(p.z[k]))) continue;
    const int64_t i = static_cast<int64_t>(std::floor(p.x[k] / cell)), j = static_cast<int64_t>(std::floor(p.y[k] / cell));
    const uint64_t key = (uint64_t(i) << 32) ^ uint64_t(uint32_t(j));
    auto [it, fresh] = best.emplace(key, static_cast<uint32_t>(k));
    if (!fresh && p.z[k] + p.radius[k] > p.z[it->second] + p.radius[it->second]) it->second = static_cast<uint32_t>(k);
  }
  std::vector<uint32_t> out;
  out.reserve(best.size());
  for (const auto& kv : best) out.push_back(kv.second);
  std::sort(out.begin(), out.end());
  return out;
}

namespace {

void add_error(HeightError& e, bool hit, double surface, double top) {
  ++e.points;
  if (!hit) {
    ++e.missed;
    return;
  }
  const double d = std::abs(surface - top);
  e.mean_abs += d;
  e.max_abs = std::max(e.max_abs, d);
}

void finish(HeightError& e) {
  const size_t n = e.points - e.missed;
  if (n) e.mean_abs /= double(n);
}

}  // namespace

HeightError carpet_height_error(const Carpet& c, const Particles& p, float cell) {
  std::vector<uint32_t> quads;
  c.traverse(quads);
  std::vector<uint8_t> drawn(static_cast<size_t>(c.vertices_x()) * c.vertices_x(), 0);
  for (uint32_t q : quads) drawn[q] = 1;
  HeightError e;
  for (uint32_t k : topmost_particles(p, cell)) {
    const int i = std::clamp(static_cast<int>((p.x[k] - c.x0()) / c.spacing()), 0, c.quads_x() - 1);
    const int j = std::clamp(static_cast<int>((p.y[k] - c.y0()) / c.spacing()), 0, c.quads_x() - 1);
    const bool hit = drawn[static_cast<size_t>(j) * c.vertices_x() + i] != 0;
    add_error(e, hit, c.surface(p.x[k], p.y[k]), p.z[k] + p.radius[k]);
  }
  finish(e);
  return e;
}

namespace {

// The mesh's topmost height over each point (x[q], y[q]), -infinity where nothing is
// over it: the points binned by `cell`, each triangle's projection tested against
// the points of the bins it touches.
std::vector<float> mesh_top(const TriangleMesh& m, const std::vector<float>& x, const std::vector<float>& y,
                            float cell) {
  std::unordered_map<uint64_t, std::vector<uint32_t>> bins;
  auto key = [](int64_t i, int64_t j) { return (uint64_t(i) << 32) ^ uint64_t(uint32_t(j)); };
  for (uint32_t q = 0; q < x.size(); ++q)
    bins[key(static_cast<int64_t>(std::floor(x[q] / cell)), static_cast<int64_t>(std::floor(y[q] / cell)))].push_back(q);
  std::vector<float> top(x.size(), -std::numeric_limits<float>::infinity());
  for (size_t t = 0; t + 2 < m.tri.size(); t += 3) {
    const float* a = &m.xyz[3 * m.tri[t]];
    const float* b = &m.xyz[3 * m.tri[t + 1]];
    const float* c = &m.xyz[3 * m.tri[t + 2]];
    const float det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
    if (std::abs(det) < 1e-12f) continue;  // seen edge-on from above
    const int64_t i0 = static_cast<int64_t>(std::floor(std::min({a[0], b[0], c[0]}) / cell));
    const int64_t i1 = static_cast<int64_t>(std::floor(std::max({a[0], b[0], c[0]}) / cell));
    const int64_t j0 = static_cast<int64_t>(std::floor(std::min({a[1], b[1], c[1]}) / cell));
    const int64_t j1 = static_cast<int64_t>(std::floor(std::max({a[1], b[1], c[1]}) / cell));
    for (int64_t j = j0; j <= j1; ++j)
      for (int64_t i = i0; i <= i1; ++i) {
        auto it = bins.find(key(i, j));
        if (it == bins.end()) continue;
        for (uint32_t q : it->second) {
          const float u = ((x[q] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (y[q] - a[1])) / det;
          const float v = ((b[0] - a[0]) * (y[q] - a[1]) - (x[q] - a[0]) * (b[1] - a[1])) / det;
          if (u < 0 || v < 0 || u + v > 1) continue;
          top[q] = std::max(top[q], a[2] + u * (b[2] - a[2]) + v * (c[2] - a[2]));
        }
      }
  }
  return top;
}

}  // namespace

Coverage mesh_coverage(const TriangleMesh& m, const Heightfield& t, const Particles& p, float wet_radius,
                       float cell) {
  std::vector<float> x, y;
  detail::for_wet_cells(t, p, wet_radius, cell, [&](float cx, float cy, const detail::ParticleBins&) {
    x.push_back(cx);
    y.push_back(cy);
  });
  const std::vector<float> top = mesh_top(m, x, y, cell);
  Coverage cov;
  cov.wet = x.size();
  for (size_t q = 0; q < x.size(); ++q) cov.covered += top[q] > t.height(x[q], y[q]);
  return cov;
}

HeightError mesh_height_error(const TriangleMesh& m, const Particles& p, float cell) {
  const std::vector<uint32_t> pts = topmost_particles(p, cell);
  std::vector<float> x, y;
  for (uint32_t k : pts) {
    x.push_back(p.x[k]);
    y.push_back(p.y[k]);
  }
  const std::vector<float> top = mesh_top(m, x, y, cell);
  HeightError e;
  for (size_t q = 0; q < pts.size(); ++q)
    add_error(e, std::isfinite(top[q]), top[q], p.z[pts[q]] + p.radius[pts[q]]);
  finish(e);
  return e;
}

}  // namespace rivulet
