#include "solvers/fluid.h"

#include "rivulet/model.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>

namespace rivulet {

void FluidArrays::sample(const FluidBoundary& b, const Particles& p, double t) {
  const size_t n = p.size();
  for (auto* v : {&gamma, &gx, &gy, &gz, &bnx, &bny, &bnz, &bd}) v->resize(n);
  for (int q = 0; q < 6; ++q) {
    ma[q].resize(n);
    mb[q].resize(n);
  }
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    const BoundarySample s = b.at(p.x[k], p.y[k], p.z[k], t);
    gamma[k] = s.gamma;
    gx[k] = s.gx;
    gy[k] = s.gy;
    gz[k] = s.gz;
    for (int q = 0; q < 6; ++q) {
      ma[q][k] = s.ma[q];
      mb[q][k] = s.mb[q];
    }
    bnx[k] = s.bed_nx;
    bny[k] = s.bed_ny;
    bnz[k] = s.bed_nz;
    bd[k] = s.bed_d;
  }
}

size_t FluidArrays::bytes() const {
  size_t t = 0;
  for (const auto* v : {&gamma, &gx, &gy, &gz, &bnx, &bny, &bnz, &bd}) t += v->capacity() * sizeof(float);
  for (int q = 0; q < 6; ++q) t += (ma[q].capacity() + mb[q].capacity()) * sizeof(float);
  return t;
}

void DepthGrid::build(const Particles& p, const FluidArrays& a, float cell) {
  const size_t n = p.size();
  float xl = 1e30f, yl = 1e30f, xh = -1e30f, yh = -1e30f;
#pragma omp parallel for schedule(static, loop_chunk(n)) reduction(min : xl, yl) reduction(max : xh, yh)
  for (size_t k = 0; k < n; ++k) {
    xl = std::min(xl, p.x[k]);
    xh = std::max(xh, p.x[k]);
    yl = std::min(yl, p.y[k]);
    yh = std::max(yh, p.y[k]);
  }
  if (n == 0) xl = yl = xh = yh = 0;
  // Cells of a kernel radius, fewer (wider) where the water spreads over more than
  // four million of them.
  double size = cell;
  const double cells = (double(xh - xl) / size + 1) * (double(yh - yl) / size + 1);
  if (cells > 4e6) size *= std::sqrt(cells / 4e6);
  x0 = xl;
  y0 = yl;
  inv = 1.0 / size;
  nx = static_cast<int>((xh - xl) * inv) + 1;
  ny = static_cast<int>((yh - yl) * inv) + 1;
  top.assign(static_cast<size_t>(nx) * ny, 0u);
  uint32_t* cellv = top.data();
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    const int i = std::clamp(static_cast<int>((p.x[k] - x0) * inv), 0, nx - 1);
    const int j = std::clamp(static_cast<int>((p.y[k] - y0) * inv), 0, ny - 1);
    // The particle's top above the terrain, vertically.
    const float d = std::max(a.bd[k] / a.bnz[k] + p.radius[k], 0.0f);
    const uint32_t bits = std::bit_cast<uint32_t>(d);  // non-negative floats order as their bits
    std::atomic_ref<uint32_t> slot(cellv[static_cast<size_t>(j) * nx + i]);
    uint32_t old = slot.load(std::memory_order_relaxed);
    while (old < bits && !slot.compare_exchange_weak(old, bits, std::memory_order_relaxed)) {
    }
  }
}

float DepthGrid::at(float x, float y) const {
  const int i = std::clamp(static_cast<int>((x - x0) * inv), 0, nx - 1);
  const int j = std::clamp(static_cast<int>((y - y0) * inv), 0, ny - 1);
  return std::bit_cast<float>(top[static_cast<size_t>(j) * nx + i]);
}

BedFriction::BedFriction(const Model& m)
    : g(length(m.sph.gravity)), n(m.sph.manning), map(m.manning_map.nx() > 0 ? &m.manning_map : nullptr) {}

void save_start(const Particles& p, std::vector<float>& x0, std::vector<float>& y0, std::vector<float>& z0) {
  const size_t n = p.size();
  for (auto* v : {&x0, &y0, &z0}) v->resize(n);
  float *a = x0.data(), *b = y0.data(), *c = z0.data();
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    a[k] = p.x[k];
    b[k] = p.y[k];
    c[k] = p.z[k];
  }
}

float max_speed(const Particles& p) {
  const size_t n = p.size();
  float v2 = 0;
#pragma omp parallel for schedule(static, loop_chunk(n)) reduction(max : v2)
  for (size_t k = 0; k < n; ++k) v2 = std::max(v2, p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]);
  return std::sqrt(v2);
}

void StepLog::record(double dt, double mach, double mean_err, double max_err, double c0) {
  dt_min_ = steps_ == 0 ? dt : std::min(dt_min_, dt);
  dt_max_ = std::max(dt_max_, dt);
  ++steps_;
  dt_sum_ += dt;
  mach_max_ = std::max(mach_max_, mach);
  mach_over_ += mach > 0.1;
  mean_err_ = mean_err;
  max_err_ = max_err;
  worst_mean_err_ = std::max(worst_mean_err_, mean_err);
  c0_ = c0;
}

std::vector<std::pair<std::string, double>> StepLog::stats() const {
  const double steps = static_cast<double>(std::max<uint64_t>(steps_, 1));
  std::vector<std::pair<std::string, double>> s = {
      {"sound_speed", c0_},
      {"steps", static_cast<double>(steps_)},
      {"dt_mean", dt_sum_ / steps},
      {"dt_min", dt_min_},
      {"dt_max", dt_max_},
      {"max_mach", mach_max_},
      {"steps_over_mach_0_1", static_cast<double>(mach_over_)},
      {"density_error_mean", mean_err_},
      {"density_error_max", max_err_},
      {"density_error_mean_worst", worst_mean_err_},
  };
  return s;
}

}  // namespace rivulet
