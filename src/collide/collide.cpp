#include "rivulet/collide.h"

#include "neighbors/walk.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace rivulet {

namespace {

// The particle collisions' parts shared by their rows and their bins: the impulses
// are computed from the velocities before the pass into the pass scratch, then added.
struct Impulses {
  const float *px, *py, *pz, *pvx, *pvy, *pvz, *rad, *mass;
  float *dvx, *dvy, *dvz;
  uint8_t* flags;
  float e1, wake2;
  Impulses(const CollisionSettings& s, Particles& p)
      : px(p.x.data()), py(p.y.data()), pz(p.z.data()), pvx(p.vx.data()), pvy(p.vy.data()), pvz(p.vz.data()),
        rad(p.radius.data()), mass(p.mass.data()), dvx(detail::pass_scratch(3 * p.size())), dvy(dvx + p.size()),
        dvz(dvy + p.size()), flags(p.flags.data()), e1(1.0f + s.particle_restitution),
        wake2(s.frozen_speed * s.frozen_speed) {}
  // Adds the impulse i gains from the pair (i, j); returns whether they collide.
  // Branch-free: a pair that does not overlap, or separates, gets a zero impulse. With
  // d = x_j - x_i and vn = (v_j - v_i).d / |d| < 0 (approaching), i gains
  // (1 + e) m_j / (m_i + m_j) vn d / |d|, so momentum is conserved.
  bool pair(size_t i, uint32_t j, float& ax, float& ay, float& az) const {
    const float dx = px[j] - px[i], dy = py[j] - py[i], dz = pz[j] - pz[i];
    const float rr = rad[i] + rad[j];
    const float d2 = dx * dx + dy * dy + dz * dz;
    const float dvn = (pvx[j] - pvx[i]) * dx + (pvy[j] - pvy[i]) * dy + (pvz[j] - pvz[i]) * dz;  // vn |d|
    const bool on = (d2 < rr * rr) & (d2 > 1e-18f) & (dvn < 0.0f);
    // k d = (1 + e) m_j / (m_i + m_j) (dvn / d2) d
    const float k = on ? (e1 * mass[j]) * dvn / ((mass[i] + mass[j]) * d2) : 0.0f;
    ax += k * dx;
    ay += k * dy;
    az += k * dz;
    return on;
  }
  // Keeps i's impulse. A hit that changes the velocity by more than the frozen speed
  // wakes the particle; the gentle contacts of a resting stack do not.
  void store(size_t i, float ax, float ay, float az, size_t hits) const {
    dvx[i] = ax;
    dvy[i] = ay;
    dvz[i] = az;
    if (hits && ax * ax + ay * ay + az * az > wake2) flags[i] |= kHit;
  }
  void apply(Particles& p) const {
    const size_t n = p.size();
#pragma omp parallel for schedule(static, loop_chunk(n))
    for (size_t i = 0; i < n; ++i) {
      p.vx[i] += dvx[i];
      p.vy[i] += dvy[i];
      p.vz[i] += dvz[i];
    }
  }
};

}  // namespace

size_t collide_particles(const CollisionSettings& s, Particles& p, const NeighborList& nl) {
  const size_t n = p.size();
  const Impulses t(s, p);
  size_t contacts = 0;
#pragma omp parallel for schedule(static, loop_chunk(n)) reduction(+ : contacts)
  for (size_t i = 0; i < n; ++i) {
    float ax = 0, ay = 0, az = 0;
    size_t hits = 0;
    for (const uint32_t *q = nl.begin(i), *stop = nl.end(i); q != stop; ++q) hits += t.pair(i, *q, ax, ay, az);
    t.store(i, ax, ay, az, hits);
    contacts += hits;
  }
  t.apply(p);
  return contacts;
}

size_t collide_particles(const CollisionSettings& s, Particles& p, const NeighborBins& nb) {
  using detail::Float16;
  using detail::Int16;
  using detail::kLanes;
  using detail::lanes_of;
  using detail::pair_of;
  using detail::twice;
  const Impulses t(s, p);
  const float e1 = t.e1;
  const float *px = t.px, *py = t.py, *pz = t.pz, *pvx = t.pvx, *pvy = t.pvy, *pvz = t.pvz, *rad = t.rad,
              *mass = t.mass;
  // Contacts counted per thread (a cache line each), summed after.
  std::vector<size_t> hits_per_thread(8 * static_cast<size_t>(omp_get_max_threads()));
  auto finish = [&](size_t i, float ax, float ay, float az, uint32_t hits) {
    hits_per_thread[8 * static_cast<size_t>(omp_get_thread_num())] += hits;
    t.store(i, ax, ay, az, hits);
  };
  detail::walk_bins(
      nb,
      [&](size_t c, uint32_t g, uint32_t count) {
        const Float16 xi = twice(lanes_of(px, g, count)), yi = twice(lanes_of(py, g, count)),
                      zi = twice(lanes_of(pz, g, count));
        const Float16 vxi = twice(lanes_of(pvx, g, count)), vyi = twice(lanes_of(pvy, g, count)),
                      vzi = twice(lanes_of(pvz, g, count));
        const Float16 ri = twice(lanes_of(rad, g, count)), mi = twice(lanes_of(mass, g, count));
        Float16 ax{}, ay{}, az{};
        Int16 hits{};
        // The point itself is a candidate: d2 = 0, no contact.
        detail::for_candidate_pairs(nb, c, [&](uint32_t j0, uint32_t j1, auto both) {
          const Float16 dx = pair_of(px, j0, j1) - xi, dy = pair_of(py, j0, j1) - yi, dz = pair_of(pz, j0, j1) - zi;
          const Float16 rr = ri + pair_of(rad, j0, j1);
          const Float16 d2 = dx * dx + dy * dy + dz * dz;
          const Float16 dvn = (pair_of(pvx, j0, j1) - vxi) * dx + (pair_of(pvy, j0, j1) - vyi) * dy +
                              (pair_of(pvz, j0, j1) - vzi) * dz;
          Int16 on = (d2 < rr * rr) & (d2 > 1e-18f) & (dvn < 0.0f);
          if constexpr (!decltype(both)::value) on = detail::low_half(on);
          const Float16 mj = pair_of(mass, j0, j1);
          const Float16 k = on ? (e1 * mj) * dvn / ((mi + mj) * d2) : Float16{};
          ax += k * dx;
          ay += k * dy;
          az += k * dz;
          hits -= on;  // on is -1 in the lanes that hit
        });
        float sx[kLanes], sy[kLanes], sz[kLanes];
        uint32_t sh[kLanes];
        for (uint32_t l = 0; l < kLanes; ++l) {
          sx[l] = detail::folded(ax, l);
          sy[l] = detail::folded(ay, l);
          sz[l] = detail::folded(az, l);
          sh[l] = static_cast<uint32_t>(detail::folded(hits, l));
        }
        detail::for_partners(nb, c, g, count,
                             [&](uint32_t l, uint32_t j) { sh[l] += t.pair(g + l, j, sx[l], sy[l], sz[l]); });
        for (uint32_t l = 0; l < count; ++l) finish(g + l, sx[l], sy[l], sz[l], sh[l]);
      },
      [&](size_t i, const uint32_t* row, const uint32_t* stop) {
        float ax = 0, ay = 0, az = 0;
        uint32_t hits = 0;
        for (; row != stop; ++row) hits += t.pair(i, *row, ax, ay, az);
        finish(i, ax, ay, az, hits);
      });
  t.apply(p);
  size_t contacts = 0;
  for (size_t k = 0; k < hits_per_thread.size(); k += 8) contacts += hits_per_thread[k];
  return contacts;
}

bool collide_terrain(const CollisionSettings& s, const Heightfield& terrain, Particles& p,
                     size_t k, Vec3 start, float dt) {
  const float r = p.radius[k];
  Vec3 a = start;
  Vec3 b{p.x[k], p.y[k], p.z[k]};
  Vec3 v{p.vx[k], p.vy[k], p.vz[k]};
  float remaining = dt;  // time left in this step after the contacts so far (s)
  bool touched = false;
  bool clear_end = false;  // the last path checked ends clear of the surface
  // exp(-friction dt), needed only on contact, at most once per call.
  float drag = -1.0f;
  auto drag_factor = [&]() {
    if (drag < 0) drag = std::exp(-s.terrain_friction * dt);
    return drag;
  };
  for (int bounce = 0; bounce < s.max_bounces; ++bounce) {
    const float t = terrain.first_contact(a, b, r, s.bisection_iterations, s.contact_tolerance * r);
    if (t < 0) {
      clear_end = true;
      break;
    }
    const Vec3 c = a + t * (b - a);
    const Vec3 nrm = terrain.normal(c.x, c.y);
    // Bounce: the normal part reverses scaled by the restitution. Bed friction is a
    // drag rate on the tangential part, applied once per step in contact, so that
    // it does not depend on the step length: v_t *= exp(-friction * dt).
    const float vn = dot(v, nrm);
    const Vec3 vt = (touched ? 1.0f : drag_factor()) * (v - vn * nrm);
    v = vn < 0 ? vt - s.terrain_restitution * vn * nrm : vt + vn * nrm;
    touched = true;
    // The rest of the step is travelled at the new speed from the contact.
    remaining *= (1.0f - t);
    a = c;
    b = c + remaining * v;
  }
  // Whatever the bounces left, the particle ends above the surface and does not
  // move into it (a path found clear already ends above it).
  const float g = clear_end ? 0.0f : terrain.clearance(b, r);
  if (g < 0) {
    b.z -= g;
    const Vec3 nrm = terrain.normal(b.x, b.y);
    const float vn = dot(v, nrm);
    if (vn < 0) v = v - vn * nrm;
    if (!touched) v = v + (drag_factor() - 1.0f) * (v - dot(v, nrm) * nrm);
    touched = true;
  }
  if (!touched) return false;
  p.x[k] = b.x;
  p.y[k] = b.y;
  p.z[k] = b.z;
  p.vx[k] = v.x;
  p.vy[k] = v.y;
  p.vz[k] = v.z;
  p.flags[k] |= kTouched;
  return true;
}

void collide_terrain_all(const Model& m, Particles& p, const float* start_x, const float* start_y,
                         const float* start_z, float dt, Counters& c) {
  const size_t n = p.size();
  const Heightfield& t = m.terrain;
  const float v2 = m.collision.frozen ? m.collision.frozen_speed * m.collision.frozen_speed : 0.0f;
  uint64_t tests = 0, skipped = 0;
#pragma omp parallel for schedule(static, loop_chunk(n)) reduction(+ : tests, skipped)
  for (size_t k = 0; k < n; ++k) {
    const Vec3 a{start_x[k], start_y[k], start_z[k]};
    if (m.collision.frozen && (p.flags[k] & kFrozen)) {
      const float dx = p.x[k] - a.x, dy = p.y[k] - a.y, dz = p.z[k] - a.z;
      const float moved = std::sqrt(dx * dx + dy * dy + dz * dz);
      if (moved < p.budget[k]) {
        p.budget[k] -= moved;
        ++skipped;
        continue;
      }
    }
    ++tests;
    collide_terrain(m.collision, t, p, k, a, dt);
    // Budget: how far the particle may now travel with no terrain test. Within a
    // distance g of here (g = clearance) the surface is L-Lipschitz (L from the
    // tiles around), so after moving s < (g - margin) / (1 + L) the clearance is
    // still > margin: the path cannot have reached the surface. The margin of
    // 1e-4 m covers rounding in the clearance.
    // Only a slow particle can freeze (classify_frozen), so only it needs a budget.
    const Vec3 q{p.x[k], p.y[k], p.z[k]};
    const float sp2 = p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k];
    const float g = sp2 < v2 ? t.clearance(q, p.radius[k]) : 0.0f;
    if (g > 1e-4f) {
      const float L = t.slope_bound(q.x - g, q.y - g, q.x + g, q.y + g);
      p.budget[k] = (g - 1e-4f) / (1.0f + L);
    } else {
      p.budget[k] = 0.0f;
    }
  }
  c.terrain_tests += tests;
  c.terrain_skipped += skipped;
}

void classify_frozen(const CollisionSettings& s, Particles& p) {
  const size_t n = p.size();
  const float v2 = s.frozen_speed * s.frozen_speed;
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    const float sp2 = p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k];
    const bool frozen = s.frozen && sp2 < v2 && !(p.flags[k] & kHit) && p.budget[k] > 0.0f;
    p.flags[k] = frozen ? (p.flags[k] | kFrozen) : (p.flags[k] & ~kFrozen);
  }
}

}  // namespace rivulet
