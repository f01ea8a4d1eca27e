#include <algorithm>
#include <cmath>
#include <limits>

#include "rivulet/collide.h"
#include "rivulet/sim.h"
#include "rivulet/sources.h"
#include "rivulet/sph.h"

namespace rivulet {

namespace {

constexpr int kReorderEvery = 16;  // steps between spatial reorders of the particle arrays
constexpr int kListSteps = 2;      // steps a neighbour list is kept (its skin covers them)

class StageTimer {
 public:
  StageTimer(State& s, Stage st) : s_(s), st_(st) {}
  ~StageTimer() { s_.timing_ms[static_cast<size_t>(st_)] += sw_.ms(); }

 private:
  State& s_;
  Stage st_;
  Stopwatch sw_;
};

// Mean of (2r)^3 for r uniform in [a, b] (m^3).
double mean_volume(float a, float b) {
  if (b - a < 1e-9f) return particle_volume(a);
  const double a4 = double(a) * a * a * a, b4 = double(b) * b * b * b;
  return 8.0 * (b4 - a4) / (4.0 * (double(b) - a));
}

// Emits what each spring owes for `span` seconds (the fixed step; with rk32 the
// step taken last, since the coming one is not known until it is accepted).
void emit(const Model& m, State& s, double span) {
  for (size_t k = 0; k < m.springs.size(); ++k) {
    const SpringSettings& sp = m.springs[k];
    SpringState& ss = s.springs[k];
    if (s.time < sp.start || s.time >= sp.stop) continue;
    const double rate = sp.flow > 0 ? sp.flow / mean_volume(sp.r_min, sp.r_max) : sp.rate;
    ss.carry += rate * span;
    auto count = static_cast<int64_t>(std::floor(ss.carry));
    ss.carry -= static_cast<double>(count);
    if (sp.max_particles >= 0) count = std::min(count, sp.max_particles - ss.emitted);
    for (int64_t q = 0; q < count; ++q) {
      const float r = static_cast<float>(ss.rng.uniform(sp.r_min, sp.r_max));
      const double rho = sp.spread * std::sqrt(ss.rng.uniform());
      const double th = 2.0 * 3.14159265358979323846 * ss.rng.uniform();
      const Vec3 pos{sp.position.x + static_cast<float>(rho * std::cos(th)),
                     sp.position.y + static_cast<float>(rho * std::sin(th)), sp.position.z};
      const float vol = particle_volume(r);
      s.p.push(pos, sp.velocity, r, m.sph.rest_density * vol, s.next_id++);
      s.p.density.back() = m.sph.rest_density;
      s.counters.volume_emitted += vol;
      ++s.counters.emitted;
    }
    ss.emitted += count;
  }
  emit_hydrographs(m, s, span);
}

void keep_build_positions(Workspace& w, const float* x, const float* y, const float* z, size_t n) {
  w.bx.assign(x, x + n);
  w.by.assign(y, y + n);
  w.bz.assign(z, z + n);
}

void build_list(const Model& m, Workspace& w, const float* x, const float* y, const float* z, size_t n,
                float skin_cap = -1) {
  build_neighbors(m.neighbors, PointsView{x, y, z, n}, m.sph.h, w.nl, w.scratch, w.skin.data(), skin_cap);
  w.use_bins = false;
  keep_build_positions(w, x, y, z, n);
}

// The bins of the sorted search, for particles just put in bin_order(); rows when
// that fails (it cannot for particles in that order).
void build_bins_or_list(const Model& m, Workspace& w, const float* x, const float* y, const float* z, size_t n,
                        float skin_cap) {
  if (!build_bins_sorted(PointsView{x, y, z, n}, m.sph.h, w.skin.data(), skin_cap, w.bins, w.scratch)) {
    build_list(m, w, x, y, z, n, skin_cap);
    return;
  }
  w.use_bins = true;
  if (w.nl.rows() > 0) w.nl = NeighborList{};  // rows from a rebuild within a step: let them go
  keep_build_positions(w, x, y, z, n);
}

// Puts the particles in bin order for their positions and skins now, and builds the
// bins. Within a step (mid_step) the start positions and velocities it keeps in the
// workspace are reordered with them.
void rebin(const Model& m, State& s, Workspace& w, bool mid_step) {
  Particles& p = s.p;
  const size_t n = p.size();
  const float skin_cap = sorted_skin_cap(m.sph.h, w.skin.data(), n, w.scratch);
  const std::vector<uint32_t>& perm =
      bin_order(PointsView{p.x.data(), p.y.data(), p.z.data(), n}, m.sph.h, w.skin.data(), skin_cap, w.scratch);
  p.permute(perm);
  permute_arrays({&w.skin}, perm);
  if (mid_step) permute_arrays({&w.x0, &w.y0, &w.z0, &w.vxs, &w.vys, &w.vzs}, perm);
  build_bins_or_list(m, w, p.x.data(), p.y.data(), p.z.data(), n, skin_cap);
}

// Keeps the list exact for positions (x, y, z): a pair closer than h now was
// closer than h + skin_i + skin_j at the build while no particle has moved more
// than its skin since; otherwise the skins of the movers grow and the list is rebuilt.
// With the sorted search and the particles' own positions, the particles are put in
// bin order again and get bins; other positions (rk32's stages) get rows.
void ensure_list(const Model& m, State& s, Workspace& w, const float* x, const float* y,
                 const float* z, size_t n) {
  int stale = 0;
  const float* bx = w.bx.data();
  const float* by = w.by.data();
  const float* bz = w.bz.data();
  float* skin = w.skin.data();
#pragma omp parallel for reduction(+ : stale) schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    const float dx = x[k] - bx[k], dy = y[k] - by[k], dz = z[k] - bz[k];
    const float d2 = dx * dx + dy * dy + dz * dz;
    if (d2 > skin[k] * skin[k]) {
      skin[k] = 2.0f * std::sqrt(d2);
      ++stale;
    }
  }
  if (stale == 0) return;
  ++s.counters.list_rebuilds;
  StageTimer t(s, Stage::neighbors);
  if (m.neighbors == NeighborMethod::sorted && x == s.p.x.data()) rebin(m, s, w, true);
  else build_list(m, w, x, y, z, n);
}

KinematicView view_of(const Particles& p) {
  return {p.x.data(), p.y.data(), p.z.data(), p.vx.data(), p.vy.data(), p.vz.data()};
}

// Evaluates the SPH acceleration at the given state into ax, ay, az.
void evaluate(const Model& m, State& s, Workspace& w, KinematicView kin, size_t n) {
  ensure_list(m, s, w, kin.x, kin.y, kin.z, n);  // a reorder keeps the arrays' storage
  {
    StageTimer t(s, Stage::density);
    if (w.use_bins)
      compute_density(m.sph, kin, s.p.mass.data(), w.bins, s.p.density.data(), s.p.pressure.data());
    else
      compute_density(m.sph, kin, s.p.mass.data(), w.nl, s.p.density.data(), s.p.pressure.data(), n);
  }
  StageTimer t(s, Stage::forces);
  if (w.use_bins)
    compute_accelerations(m.sph, kin, s.p.mass.data(), s.p.density.data(), s.p.pressure.data(), w.bins,
                          w.ax.data(), w.ay.data(), w.az.data());
  else
    compute_accelerations(m.sph, kin, s.p.mass.data(), s.p.density.data(), s.p.pressure.data(), w.nl,
                          w.ax.data(), w.ay.data(), w.az.data(), n);
}

void save_start(const Particles& p, Workspace& w) {
  const size_t n = p.size();
  for (auto* v : {&w.x0, &w.y0, &w.z0}) v->resize(n);
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    w.x0[k] = p.x[k];
    w.y0[k] = p.y[k];
    w.z0[k] = p.z[k];
  }
}

void integrate_euler(const Model& m, State& s, Workspace& w, float dt) {
  Particles& p = s.p;
  const size_t n = p.size();
  save_start(p, w);
  evaluate(m, s, w, view_of(p), n);
  StageTimer t(s, Stage::integrate);
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    p.vx[k] += dt * w.ax[k];
    p.vy[k] += dt * w.ay[k];
    p.vz[k] += dt * w.az[k];
    p.x[k] += dt * p.vx[k];
    p.y[k] += dt * p.vy[k];
    p.z[k] += dt * p.vz[k];
  }
}

// The arrays RK2's updates read and write: the particles' state, the start state in
// the workspace (x0 .. z0, vxs .. vzs) and the last evaluation's accelerations.
struct Rk2Arrays {
  float *x, *y, *z, *vx, *vy, *vz;
  const float *x0, *y0, *z0, *vx0, *vy0, *vz0, *ax, *ay, *az;
  Rk2Arrays(Particles& p, const Workspace& w)
      : x(p.x.data()), y(p.y.data()), z(p.z.data()), vx(p.vx.data()), vy(p.vy.data()), vz(p.vz.data()),
        x0(w.x0.data()), y0(w.y0.data()), z0(w.z0.data()), vx0(w.vxs.data()), vy0(w.vys.data()),
        vz0(w.vzs.data()), ax(w.ax.data()), ay(w.ay.data()), az(w.az.data()) {}
};

// One RK2 update from the start state over `span`: positions advance at the start
// velocities (kAtStart) or the particles' current ones (each read before it is
// overwritten), velocities at the last evaluation's accelerations.
template <bool kAtStart>
void rk2_advance(const Rk2Arrays& a, size_t n, float span) {
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    a.x[k] = a.x0[k] + span * (kAtStart ? a.vx0[k] : a.vx[k]);
    a.y[k] = a.y0[k] + span * (kAtStart ? a.vy0[k] : a.vy[k]);
    a.z[k] = a.z0[k] + span * (kAtStart ? a.vz0[k] : a.vz[k]);
    a.vx[k] = a.vx0[k] + span * a.ax[k];
    a.vy[k] = a.vy0[k] + span * a.ay[k];
    a.vz[k] = a.vz0[k] + span * a.az[k];
  }
}

// Explicit midpoint RK2: k1 = f(y); y_mid = y + dt/2 k1; y' = y + dt f(y_mid).
void integrate_rk2(const Model& m, State& s, Workspace& w, float dt) {
  // The start state moves into the workspace (positions to x0, y0, z0, velocities to
  // vxs, vys, vzs) by swapping storage, and the midpoint state is written into the
  // particles' arrays: one pass that reads 9 arrays and writes 6, the same arithmetic
  // as updating a copy in place, and no extra stage arrays.
  Particles& p = s.p;
  const size_t n = p.size();
  evaluate(m, s, w, view_of(p), n);
  const float h = 0.5f * dt;
  {
    StageTimer t(s, Stage::integrate);
    for (auto* v : {&w.x0, &w.y0, &w.z0, &w.vxs, &w.vys, &w.vzs}) v->resize(n);
    std::swap(p.x, w.x0);
    std::swap(p.y, w.y0);
    std::swap(p.z, w.z0);
    std::swap(p.vx, w.vxs);
    std::swap(p.vy, w.vys);
    std::swap(p.vz, w.vzs);
    const Rk2Arrays a(p, w);
    rk2_advance<true>(a, n, h);  // to the midpoint, at the start velocities
  }
  evaluate(m, s, w, view_of(p), n);
  StageTimer t(s, Stage::integrate);
  const Rk2Arrays a(p, w);
  rk2_advance<false>(a, n, dt);  // the whole step, at the midpoint's velocities and accelerations
}

// Bogacki-Shampine 3(2) with step control on the position error. Returns the step
// taken (s); s.dt becomes the proposal for the next step.
double integrate_rk32(const Model& m, State& s, Workspace& w) {
  Particles& p = s.p;
  const size_t n = p.size();
  const IntegratorSettings& is = m.integrator;
  save_start(p, w);
  for (auto* arr : {&w.k1, &w.k2, &w.k3, &w.k4})
    for (auto& v : *arr) v.resize(n);
  for (auto* v : {&w.xs, &w.ys, &w.zs, &w.vxs, &w.vys, &w.vzs}) v->resize(n);
  auto eval_into = [&](std::vector<float>* k) {
    evaluate(m, s, w,
             {w.xs.data(), w.ys.data(), w.zs.data(), w.vxs.data(), w.vys.data(), w.vzs.data()}, n);
    k[0] = w.vxs;
    k[1] = w.vys;
    k[2] = w.vzs;
    k[3] = w.ax;
    k[4] = w.ay;
    k[5] = w.az;
  };
  // Stage state y + dt * sum_q c_q k_q, written to the stage arrays.
  auto stage = [&](double dt, std::initializer_list<std::pair<double, std::vector<float>*>> terms) {
    StageTimer t(s, Stage::integrate);
    std::vector<float>* out[6] = {&w.xs, &w.ys, &w.zs, &w.vxs, &w.vys, &w.vzs};
    const std::vector<float>* base[6] = {&p.x, &p.y, &p.z, &p.vx, &p.vy, &p.vz};
    for (int c = 0; c < 6; ++c) {
      float* o = out[c]->data();
      const float* b = base[c]->data();
#pragma omp parallel for schedule(static, loop_chunk(n))
      for (size_t k = 0; k < n; ++k) {
        double acc = 0;
        for (const auto& [coef, kk] : terms) acc += coef * kk[c][k];
        o[k] = static_cast<float>(b[k] + dt * acc);
      }
    }
  };
  for (;;) {
    const double dt = s.dt;
    stage(0.0, {});
    eval_into(w.k1);
    stage(dt, {{0.5, w.k1}});
    eval_into(w.k2);
    stage(dt, {{0.75, w.k2}});
    eval_into(w.k3);
    stage(dt, {{2.0 / 9, w.k1}, {1.0 / 3, w.k2}, {4.0 / 9, w.k3}});
    eval_into(w.k4);  // w.xs.. now hold the third-order solution
    // Embedded error: y3 - y2 with y2 = y + dt (7/24 k1 + 1/4 k2 + 1/3 k3 + 1/8 k4).
    double err = 0;
    {
      StageTimer t(s, Stage::integrate);
      const double e1 = 2.0 / 9 - 7.0 / 24, e2 = 1.0 / 3 - 1.0 / 4, e3 = 4.0 / 9 - 1.0 / 3,
                   e4 = -1.0 / 8;
#pragma omp parallel for reduction(max : err) schedule(static, loop_chunk(n))
      for (size_t k = 0; k < n; ++k) {
        double q = 0;
        for (int c = 0; c < 3; ++c) {
          const double d = dt * (e1 * w.k1[c][k] + e2 * w.k2[c][k] + e3 * w.k3[c][k] + e4 * w.k4[c][k]);
          q += d * d;
        }
        err = std::max(err, std::sqrt(q));
      }
    }
    const double ratio = err > 0 ? is.tolerance / err : 1e9;
    const double grow = std::clamp(0.9 * std::cbrt(ratio), 0.2, 2.0);
    if (err <= is.tolerance || dt <= is.dt_min * (1 + 1e-12)) {
      p.x = w.xs;
      p.y = w.ys;
      p.z = w.zs;
      p.vx = w.vxs;
      p.vy = w.vys;
      p.vz = w.vzs;
      s.dt = std::clamp(dt * grow, is.dt_min, is.dt_max);
      return dt;
    }
    ++s.counters.rejected_steps;
    s.dt = std::clamp(dt * grow, is.dt_min, is.dt_max);
  }
}

// The step's last pass over the particles, in one loop: the frozen test
// (frozen_flags, as classify_frozen), which particles leave the terrain's extent,
// fall into a hole, reach a sink or become NaN (removed and counted after), and the
// largest speed of those that stay.
void finish_particles(const Model& m, State& s, Workspace& w) {
  Particles& p = s.p;
  const size_t n = p.size();
  // Classify in parallel (0 keep, 1 NaN, 2 left the domain, 3 absorbed), count after.
  w.keep.resize(n);
  uint8_t* why = w.keep.data();
  const float floor_z = m.terrain.hole_height() + 1.0f;
  size_t leaving = 0;
  float v2 = 0;
  {
    StageTimer t(s, Stage::frozen);  // the frozen test's pass, which does the rest too
#pragma omp parallel for schedule(static, loop_chunk(n)) reduction(+ : leaving) reduction(max : v2)
    for (size_t k = 0; k < n; ++k) {
      const float x = p.x[k], y = p.y[k], z = p.z[k];
      const float sp2 = p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k];
      p.flags[k] = frozen_flags(m.collision, sp2, p.flags[k], p.budget[k]);
      const bool finite = std::isfinite(x) && std::isfinite(y) && std::isfinite(z) &&
                          std::isfinite(p.vx[k]) && std::isfinite(p.vy[k]) && std::isfinite(p.vz[k]);
      uint8_t r = 0;
      if (!finite) {
        r = 1;
      } else if (!m.terrain.contains(x, y) || z < floor_z) {
        r = 2;
      } else {
        for (const SinkSettings& sk : m.sinks) {
          bool absorbed;
          if (sk.radius > 0) {
            const float dx = x - sk.center[0], dy = y - sk.center[1];
            absorbed = dx * dx + dy * dy < sk.radius * sk.radius;
          } else {
            absorbed = x >= sk.box[0] && y >= sk.box[1] && x <= sk.box[2] && y <= sk.box[3];
          }
          if (absorbed) {
            r = 3;
            break;
          }
        }
      }
      why[k] = r;
      leaving += r != 0;
      v2 = r == 0 ? std::max(v2, sp2) : v2;
    }
  }
  s.max_speed = std::sqrt(v2);
  StageTimer t(s, Stage::diagnostics);
  if (leaving == 0) return;  // the common step: nothing to count or move
  size_t removed = 0;
  for (size_t k = 0; k < n; ++k) {
    const uint8_t r = why[k];
    if (r == 0) {
      why[k] = 1;  // keep
      continue;
    }
    if (r == 1) ++s.counters.nan_removed;
    if (r == 3) ++s.counters.absorbed;
    else ++s.counters.left_domain;
    if (r == 2 && !m.terrain.contains(p.x[k], p.y[k])) {
      // Out through an edge: west, east, south, north (the first that applies).
      const Heightfield& t = m.terrain;
      const int edge = p.x[k] < t.x0() ? 0 : p.x[k] > t.x1() ? 1 : p.y[k] < t.y0() ? 2 : 3;
      s.counters.outflow_volume[edge] += particle_volume(p.radius[k]);
    }
    why[k] = 0;
    ++removed;
  }
  if (removed) {
    p.compact(w.keep);
    w.removed = true;  // indices changed: reorder and rebuild on the next step
  }
}

// Fixed steps count time as steps * dt, so that long runs do not drift by rounding;
// adaptive steps sum what they took.
void advance_clock(const Model& m, State& s, double taken) {
  ++s.steps;
  s.last_taken = taken;
  if (m.integrator.scheme == Integrator::rk32) s.time += taken;
  else s.time = static_cast<double>(s.steps) * m.integrator.dt;
}

}  // namespace

State make_state(const Model& m) {
  State s;
  s.dt = m.integrator.dt;
  for (size_t k = 0; k < m.springs.size(); ++k) s.springs.push_back({0.0, 0, Rng(mix_seed(m.seed, k))});
  for (size_t k = 0; k < m.hydrographs.size(); ++k) {
    HydrographState h;
    h.rng = Rng(mix_seed(m.seed, 1000 + k));
    s.hydrographs.push_back(h);
  }
  for (const DamSettings& d : m.dams)
    if (!std::isnan(d.water_level)) {
      const ReservoirFill f = fill_reservoir(m, d, s);
      s.reservoir_volume += f.particle_volume;
      s.reservoir_geometric_volume += f.geometric_volume;
    }
  s.counters.max_alive = s.p.size();
  return s;
}

void step(const Model& m, State& s, Workspace& w) {
  Particles& p = s.p;
  {
    StageTimer t(s, Stage::emit);
    emit(m, s, m.integrator.scheme == Integrator::rk32 ? s.last_taken : s.dt);
  }
  const size_t n = p.size();
  if (n == 0) {
    advance_clock(m, s, s.dt);
    return;
  }
  for (auto* v : {&w.ax, &w.ay, &w.az}) v->resize(n);
  const bool adaptive = m.integrator.scheme == Integrator::rk32;
  const float dt_f = static_cast<float>(s.dt);
  {
    // Reorder the particle arrays along the bin order now and then, so that
    // neighbours sit close in memory; then build the list with a skin that covers
    // the midpoint evaluation (every particle moves at most dt/2 * vmax there).
    StageTimer t(s, Stage::neighbors);
    // The exact sorted search reorders at each build instead, along its own bins.
    const bool aligned = m.neighbors == NeighborMethod::sorted;
    const bool reorder = !aligned && (w.removed || ++w.steps_since_reorder >= kReorderEvery);
    if (reorder) {
      spatial_order(PointsView{p.x.data(), p.y.data(), p.z.data(), n}, m.sph.h, w.perm, w.scratch);
      p.permute(w.perm);
      w.steps_since_reorder = 0;
    }
    // The list is kept for kListSteps steps (a Verlet list). Each particle's skin
    // covers its own motion over that span (1.2 dt |v| per step), so the list stays
    // valid through the evaluations and the particle collisions unless a particle
    // accelerates a lot: then ensure_list sees it outrun its skin and rebuilds.
    // The floor of h/100 per step covers what a particle at rest gains (a floor of
    // h/1000 made the canyon rebuild its list in every second step). New, removed or
    // reordered particles always rebuild: the rows follow the indices.
    const size_t listed = w.use_bins ? w.bins.n : w.nl.rows();
    // Removals and emissions in between can leave the count as it was.
    const bool fresh = reorder || w.removed || listed != n || ++w.steps_since_build >= kListSteps || (aligned && !w.use_bins);
    if (fresh) {
      w.skin.resize(n);
      const float span = static_cast<float>(kListSteps);
      const float floor_skin = 1e-2f * m.sph.h * span;
      const float dt_skin = (adaptive ? static_cast<float>(m.integrator.dt_max) : dt_f) * span;
#pragma omp parallel for schedule(static, loop_chunk(n))
      for (size_t k = 0; k < n; ++k) {
        const float v = std::sqrt(p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]);
        w.skin[k] = 1.2f * dt_skin * v + floor_skin;
      }
      // The sorted search puts the particles in their bin order, so that a bin's
      // candidates are nine ranges of indices; the others keep rows.
      if (aligned) rebin(m, s, w, false);
      else build_list(m, w, p.x.data(), p.y.data(), p.z.data(), n);
      w.steps_since_build = 0;
      w.removed = false;
    }
  }
  double taken = s.dt;
  switch (m.integrator.scheme) {
    case Integrator::euler: integrate_euler(m, s, w, dt_f); break;
    case Integrator::rk2: integrate_rk2(m, s, w, dt_f); break;
    case Integrator::rk32: taken = integrate_rk32(m, s, w); break;
  }
  {
    StageTimer t(s, Stage::collide);
    for (auto& f : p.flags) f &= kFrozen;
    collide_terrain_all(m, p, w.x0.data(), w.y0.data(), w.z0.data(), static_cast<float>(taken),
                        s.counters);
    collide_walls(m, p, w.x0.data(), w.y0.data(), s.time + taken, s.counters);
  }
  if (m.collision.particles) {
    ensure_list(m, s, w, p.x.data(), p.y.data(), p.z.data(), n);
    StageTimer t(s, Stage::collide);
    if (w.use_bins) collide_particles(m.collision, p, w.bins);
    else collide_particles(m.collision, p, w.nl);
  }
  // The frozen test's pass also finds the particles that leave and the largest speed
  // (timed as frozen); their removal and the counters are the diagnostics.
  finish_particles(m, s, w);
  {
    StageTimer t(s, Stage::diagnostics);
    s.counters.max_alive = std::max<uint64_t>(s.counters.max_alive, p.size());
    const float c = std::sqrt(m.sph.stiffness);
    if (taken * std::max(s.max_speed, c) > m.integrator.cfl * m.sph.h) ++s.counters.cfl_warnings;
  }
  advance_clock(m, s, taken);
}

size_t memory_bytes(const State& s, const Workspace& w) {
  auto b = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  const Particles& p = s.p;
  size_t t = b(p.x) + b(p.y) + b(p.z) + b(p.vx) + b(p.vy) + b(p.vz) + b(p.radius) + b(p.mass) +
             b(p.density) + b(p.pressure) + b(p.budget) + b(p.flags) + b(p.id);
  t += b(w.bx) + b(w.by) + b(w.bz) + b(w.skin) + b(w.x0) + b(w.y0) + b(w.z0) + b(w.xs) + b(w.ys) + b(w.zs) +
       b(w.vxs) + b(w.vys) + b(w.vzs) + b(w.ax) + b(w.ay) + b(w.az) + b(w.perm) + b(w.keep);
  for (int c = 0; c < 6; ++c) t += b(w.k1[c]) + b(w.k2[c]) + b(w.k3[c]) + b(w.k4[c]);
  t += neighbor_bytes(w.nl, w.scratch) + w.bins.bytes();
  // The SPH force pass keeps two floats per particle and the particle collisions
  // three, in one scratch buffer (they run one after the other).
  t += 3 * sizeof(float) * p.size();
  return t;
}

Diagnostics diagnose(const Model& m, const State& s) {
  Diagnostics d;
  const Particles& p = s.p;
  for (size_t k = 0; k < p.size(); ++k) {
    const bool finite = std::isfinite(p.x[k]) && std::isfinite(p.y[k]) && std::isfinite(p.z[k]) &&
                        std::isfinite(p.vx[k]) && std::isfinite(p.vy[k]) && std::isfinite(p.vz[k]);
    if (!finite) {
      ++d.nan_particles;
      continue;
    }
    if (p.z[k] < m.terrain.height(p.x[k], p.y[k])) ++d.below_terrain;
    d.volume_alive += particle_volume(p.radius[k]);
    d.kinetic_energy += 0.5 * p.mass[k] *
                        (double(p.vx[k]) * p.vx[k] + double(p.vy[k]) * p.vy[k] + double(p.vz[k]) * p.vz[k]);
    if (p.flags[k] & kFrozen) ++d.frozen;
  }
  return d;
}

}  // namespace rivulet
