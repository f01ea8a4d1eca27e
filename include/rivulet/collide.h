// rivulet collisions: particle-particle impulses and particle-terrain contacts by
// bisection of the motion path; frozen particles skip the terrain test.
#pragma once

#include <vector>

#include "rivulet/model.h"
#include "rivulet/neighborhood.h"
#include "rivulet/state.h"

namespace rivulet {

/// Particle-particle collisions for every listed pair that overlaps (|d| < r_i + r_j)
/// and approaches. Each pair exchanges the impulse of a collision with restitution
/// e (1 elastic, 0 perfectly inelastic), computed from the velocities before this
/// call, so momentum is conserved exactly and the result does not depend on order.
/// Sets kHit on a particle whose velocity changes by more than frozen_speed. Returns
/// the number of colliding pairs (each counted twice).
size_t collide_particles(const CollisionSettings& s, Particles& p, const Neighborhood& hood, PassScratch& scratch);

/// Resolves the motion of particle k from its start position (x0, y0, z0) to its
/// current position against the terrain: the first contact on the path is found by
/// bisection, the velocity is bounced (restitution, friction) and the rest of the
/// step is travelled at the new speed; up to max_bounces contacts. Returns true on
/// contact (kTouched set). dt is the step (s).
bool collide_terrain(const CollisionSettings& s, const Heightfield& terrain, Particles& p,
                     size_t k, Vec3 start, float dt);

/// The terrain pass over all particles, with the frozen-particle shortcut: a frozen
/// particle skips the test while the distance it has moved since its last test
/// stays below its budget, (clearance - 1e-4 m) / (1 + L) with L the terrain's local
/// slope bound around it; this proves the path cannot reach the surface, so the
/// shortcut never changes the result.
/// start_* hold the positions at the start of the step; status is scratch (a byte per
/// particle).
void collide_terrain_all(const Model& m, Particles& p, const float* start_x, const float* start_y,
                         const float* start_z, float dt, Counters& c, std::vector<uint8_t>& status);

/// Height of dam d's wall top at arc length `along` (m from its first vertex) at time
/// t (s): the crest, lowered inside the breach gap once the breach starts (to
/// breach.bottom, or below the terrain under the gap), linearly over its duration.
double dam_top(const DamSettings& d, double along, double t);

/// A straight piece of a dam's wall.
struct WallSegment {
  double ax, ay, ex, ey, len, along0;  ///< start, unit direction, length, arc length at the start (m)
  const DamSettings* dam;
  double dam_len;  ///< length of the whole wall (m)
  /// The wall's top at u metres along this piece at time t (dam_top).
  double top(double u, double t) const;
};
/// The straight pieces of every dam's wall, in the dams' order.
std::vector<WallSegment> wall_segments(const Model& m);

/// Keeps particles out of the dams' walls at time t (s): a particle whose sphere
/// overlaps a wall below its top, or whose path crossed it this step (from its start
/// position), is put back on the side it came from, touching the wall, and its
/// velocity into the wall is reflected with the terrain restitution. Closed edges of
/// the terrain keep particles inside in the same way. The pushes are repeated until
/// the straight path from the start crosses no wall below its top and the particle is
/// inside the closed edges; after four rounds it goes back to its start. A pushed
/// particle loses its frozen budget; a particle with a non-finite position is left
/// alone (the step removes it). Counts the contacts in c.dam_contacts.
void collide_walls(const Model& m, Particles& p, const float* start_x, const float* start_y, double t,
                   Counters& c);

/// Sets or clears kFrozen: slow (speed < frozen_speed), not hit this step and with
/// clearance left in its budget.
void classify_frozen(const CollisionSettings& s, Particles& p);

/// One particle's flags after classify_frozen(), for a squared speed sp2 (m^2/s^2),
/// its flags and its budget (m).
inline uint8_t frozen_flags(const CollisionSettings& s, float sp2, uint8_t flags, float budget) {
  const bool frozen = s.frozen && sp2 < s.frozen_speed * s.frozen_speed && !(flags & kHit) && budget > 0.0f;
  return frozen ? static_cast<uint8_t>(flags | kFrozen) : static_cast<uint8_t>(flags & ~kFrozen);
}

}  // namespace rivulet
