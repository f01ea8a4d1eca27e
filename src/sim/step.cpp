#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "rivulet/collide.h"
#include "rivulet/sim.h"
#include "rivulet/sources.h"

namespace rivulet {

namespace {

// Mean of (2r)^3 for r uniform in [a, b] (m^3).
double mean_volume(float a, float b) {
  if (b - a < 1e-9f) return particle_volume(a);
  const double a4 = double(a) * a * a * a, b4 = double(b) * b * b * b;
  return 8.0 * (b4 - a4) / (4.0 * (double(b) - a));
}

// Emits what each spring owes for `span` seconds (the fixed step; with rk32 the
// step taken last, since the coming one is not known until it is accepted).
void emit(const Model& m, State& s, double span) {
  // wcsph and dfsph place a particle only where it overlaps none (EmissionSpace, as
  // the hydrographs); what finds no room is carried to the next step.
  const bool spaced = m.sph.model != SphModel::paper;
  for (size_t k = 0; k < m.springs.size(); ++k) {
    const SpringSettings& sp = m.springs[k];
    SpringState& ss = s.springs[k];
    if (s.time < sp.start || s.time >= sp.stop) continue;
    const double rate = sp.flow > 0 ? sp.flow / mean_volume(sp.r_min, sp.r_max) : sp.rate;
    ss.carry += rate * span;
    auto count = static_cast<int64_t>(std::floor(ss.carry));
    ss.carry -= static_cast<double>(count);
    if (sp.max_particles >= 0) count = std::min(count, sp.max_particles - ss.emitted);
    std::unique_ptr<EmissionSpace> space;
    if (spaced && count > 0)
      space = std::make_unique<EmissionSpace>(s.p, sp.position.x - sp.spread, sp.position.y - sp.spread,
                                              sp.position.x + sp.spread, sp.position.y + sp.spread, 2 * sp.r_max);
    int64_t placed = 0;
    for (; placed < count; ++placed) {
      float r = 0;
      Vec3 pos{};
      bool ok = false;
      for (int attempt = 0; attempt < (spaced ? EmissionSpace::kAttempts : 1) && !ok; ++attempt) {
        r = static_cast<float>(ss.rng.uniform(sp.r_min, sp.r_max));
        const double rho = sp.spread * std::sqrt(ss.rng.uniform());
        const double th = 2.0 * 3.14159265358979323846 * ss.rng.uniform();
        pos = {sp.position.x + static_cast<float>(rho * std::cos(th)),
               sp.position.y + static_cast<float>(rho * std::sin(th)), sp.position.z};
        ok = !spaced || space->free(pos, r);
      }
      if (!ok) break;
      if (spaced) space->add(pos, r);
      const float vol = particle_volume(r);
      s.p.push(pos, sp.velocity, r, m.sph.rest_density * vol, s.next_id++);
      s.p.density.back() = m.sph.rest_density;
      s.counters.volume_emitted += vol;
      ++s.counters.emitted;
    }
    ss.carry += static_cast<double>(count - placed);  // no room: owed to the next step
    ss.emitted += placed;
  }
  emit_hydrographs(m, s, span);
}

// How the neighbourhood is kept: the skins cover two steps of the fixed step, or of
// the largest adaptive one.
// wcsph and dfsph choose their step from the state: the skins cover the last one.
VerletSettings verlet_settings(const Model& m, const State& s) {
  const bool rk32 = m.integrator.scheme == Integrator::rk32 && m.sph.model == SphModel::paper;
  return {m.neighbors, m.sph.h, rk32 ? static_cast<float>(m.integrator.dt_max) : static_cast<float>(s.dt)};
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
    if (r == 1) {
      s.nonfinite_first_id = s.nonfinite == 0 ? p.id[k] : std::min(s.nonfinite_first_id, p.id[k]);
      ++s.nonfinite;
      ++s.counters.nan_removed;
    }
    if (r == 3) ++s.counters.absorbed;
    else ++s.counters.left_domain;
    if (r == 3) {
      s.counters.volume_absorbed += particle_volume(p.radius[k]);
    } else if (r == 2 && !m.terrain.contains(p.x[k], p.y[k])) {
      // Out through an edge: west, east, south, north (the first that applies).
      const Heightfield& t = m.terrain;
      const int edge = p.x[k] < t.x0() ? 0 : p.x[k] > t.x1() ? 1 : p.y[k] < t.y0() ? 2 : 3;
      s.counters.outflow_volume[edge] += particle_volume(p.radius[k]);
    } else {
      s.counters.volume_removed += particle_volume(p.radius[k]);
    }
    why[k] = 0;
    ++removed;
  }
  if (s.nonfinite) ++s.counters.nonfinite_steps;
  if (removed) {
    p.compact(w.keep);
    w.neighbors.particles_removed();  // indices changed: reorder and rebuild on the next step
  }
}

// Fixed steps count time as steps * dt, so that long runs do not drift by rounding;
// adaptive steps sum what they took.
void advance_clock(const Model& m, State& s, double taken) {
  ++s.steps;
  s.last_taken = taken;
  if (adaptive_step(m)) s.time += taken;
  else s.time = static_cast<double>(s.steps) * m.integrator.dt;
}

// Lets the reservoirs of a fluid model come to rest before the run: the solver steps
// them for sph.settle seconds of a model without sources or breaches, and every
// step's velocities are zeroed (a damped relaxation). Then the clock, the counters
// and the random streams are as at the start, and every velocity is zero.
void settle(const Model& m, State& s) {
  Model quiet = m;
  quiet.springs.clear();
  quiet.hydrographs.clear();
  quiet.sinks.clear();
  for (DamSettings& d : quiet.dams) d.breach = false;
  State t;
  t.p = std::move(s.p);
  t.dt = s.dt;
  t.next_id = s.next_id;
  Workspace w;
  while (t.time < m.sph.settle - 1e-9 && t.p.size() > 0) {
    step(quiet, t, w);
    for (auto* v : {&t.p.vx, &t.p.vy, &t.p.vz}) std::fill(v->begin(), v->end(), 0.0f);
  }
  // Kept: the particles where they came to rest, with their densities and pressures
  // (the density solve's warm start), and their flags cleared.
  s.p = std::move(t.p);
  std::fill(s.p.flags.begin(), s.p.flags.end(), uint8_t{0});
  std::fill(s.p.budget.begin(), s.p.budget.end(), 0.0f);
  s.counters.left_domain += t.counters.left_domain + t.counters.absorbed + t.counters.nan_removed;
  s.settle_steps = t.steps;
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
  if (m.sph.settle > 0 && s.p.size() > 0) settle(m, s);
  return s;
}

Workspace::Workspace() = default;
Workspace::~Workspace() = default;
Workspace::Workspace(Workspace&&) noexcept = default;
Workspace& Workspace::operator=(Workspace&&) noexcept = default;

size_t Workspace::bytes() const {
  auto b = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  return neighbors.bytes() + scratch.bytes() + (solver ? solver->bytes() : 0) + b(x0) + b(y0) + b(z0) + b(keep) +
         b(terrain_status);
}

void step(const Model& m, State& s, Workspace& w) {
  Particles& p = s.p;
  s.nonfinite = 0;
  {
    StageTimer t(s, Stage::emit);
    emit(m, s, adaptive_step(m) ? s.last_taken : s.dt);
  }
  if (p.size() == 0) {
    advance_clock(m, s, s.dt);
    return;
  }
  if (!w.solver) w.solver = make_solver(m);
  const VerletSettings vs = verlet_settings(m, s);
  w.neighbors.prepare(vs, s, w.scratch);
  SolverContext ctx{m, s, w.neighbors, vs, w.scratch, w.x0, w.y0, w.z0};
  const double taken = w.solver->advance(ctx);
  {
    StageTimer t(s, Stage::collide);
    for (auto& f : p.flags) f &= kFrozen;
    collide_terrain_all(m, p, w.x0.data(), w.y0.data(), w.z0.data(), static_cast<float>(taken), s.counters,
                        w.terrain_status);
    collide_walls(m, p, w.x0.data(), w.y0.data(), s.time + taken, s.counters);
  }
  if (m.collision.particles) {
    w.neighbors.ensure(vs, s, PointsView{p.x.data(), p.y.data(), p.z.data(), p.size()}, true, {}, w.scratch);
    StageTimer t(s, Stage::collide);
    collide_particles(m.collision, p, w.neighbors.hood(), w.scratch);
  }
  // The frozen test's pass also finds the particles that leave and the largest speed
  // (timed as frozen); their removal and the counters are the diagnostics.
  finish_particles(m, s, w);
  {
    StageTimer t(s, Stage::diagnostics);
    s.counters.max_alive = std::max<uint64_t>(s.counters.max_alive, p.size());
    if (m.sph.model == SphModel::paper) {
      const float c = std::sqrt(m.sph.stiffness);
      if (taken * std::max(s.max_speed, c) > m.integrator.cfl * m.sph.h) ++s.counters.cfl_warnings;
    } else if (!adaptive_step(m)) {
      // A fixed step past the Courant number the solver would have kept (on hs = h / 2):
      // at the speed of sound (wcsph) or of the flow (dfsph).
      const double c = m.sph.model == SphModel::wcsph ? m.sph.sound_speed : 0.0;
      if (taken * (s.max_speed + c) > m.integrator.cfl * 0.5 * m.sph.h) ++s.counters.cfl_warnings;
    }
  }
  advance_clock(m, s, taken);
}

size_t memory_bytes(const State& s, const Workspace& w) { return s.p.bytes() + w.bytes(); }

void save_workspace(ArchiveWriter& a, const Workspace& w) {
  w.neighbors.save(a);
  a.tag("solver");
  a.str(w.solver ? w.solver->name() : "");
  if (w.solver) w.solver->save(a);
}

void load_workspace(ArchiveReader& a, const Model& m, Workspace& w) {
  w.neighbors.load(a);
  a.tag("solver");
  const std::string name = a.str();
  if (!w.solver) w.solver = make_solver(m);
  if (!name.empty() && name != w.solver->name())
    a.fail("written by the solver '" + name + "', the scene's is '" + w.solver->name() + "'");
  if (!name.empty()) w.solver->load(a);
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
