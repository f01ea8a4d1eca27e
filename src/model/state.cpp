#include "rivulet/state.h"

#include <algorithm>
#include <cstring>
#include <type_traits>

#include "rivulet/archive.h"

namespace rivulet {

void Particles::resize(size_t n) {
  for (auto* v : {&x, &y, &z, &vx, &vy, &vz, &radius, &mass, &density, &pressure, &budget})
    v->resize(n);
  flags.resize(n);
  id.resize(n);
}

void Particles::reserve(size_t n) {
  for (auto* v : {&x, &y, &z, &vx, &vy, &vz, &radius, &mass, &density, &pressure, &budget})
    v->reserve(n);
  flags.reserve(n);
  id.reserve(n);
}

template <typename T>
static void compact_one(std::vector<T>& v, const std::vector<uint8_t>& keep) {
  size_t w = 0;
  for (size_t r = 0; r < v.size(); ++r)
    if (keep[r]) v[w++] = v[r];
  v.resize(w);
}

void Particles::compact(const std::vector<uint8_t>& keep) {
  for (auto* v : {&x, &y, &z, &vx, &vy, &vz, &radius, &mass, &density, &pressure, &budget})
    compact_one(*v, keep);
  compact_one(flags, keep);
  compact_one(id, keep);
}

// Each array v becomes v[k] = old v[perm[k]]: gathered into the caller's scratch (no
// allocation after the first, no page to fault in), then copied back, in one parallel
// region for all the arrays. The arrays keep their storage.
template <typename T>
static void permute_all(std::initializer_list<std::vector<T>*> arrays, const std::vector<uint32_t>& perm,
                        std::vector<float>& scratch) {
  static_assert(std::is_trivially_copyable_v<T> && sizeof(T) <= sizeof(float));
  const size_t n = perm.size();
  if (scratch.size() < n) scratch.resize(n);
  unsigned char* const t = reinterpret_cast<unsigned char*>(scratch.data());
  const uint32_t* q = perm.data();
#pragma omp parallel
  for (auto* v : arrays) {
    if (v->size() != n) continue;  // the same test on every thread
    T* a = v->data();
#pragma omp for schedule(static)
    for (size_t k = 0; k < n; ++k) std::memcpy(t + k * sizeof(T), a + q[k], sizeof(T));
#pragma omp for schedule(static)
    for (size_t k = 0; k < n; ++k) std::memcpy(a + k, t + k * sizeof(T), sizeof(T));
  }
}

void permute_arrays(std::initializer_list<std::vector<float>*> arrays, const std::vector<uint32_t>& perm,
                    std::vector<float>& scratch) {
  permute_all(arrays, perm, scratch);
}

void Particles::permute(const std::vector<uint32_t>& perm, std::vector<float>& scratch) {
  permute_all({&x, &y, &z, &vx, &vy, &vz, &radius, &mass, &density, &pressure, &budget}, perm, scratch);
  permute_all({&flags}, perm, scratch);
  permute_all({&id}, perm, scratch);
}

void Particles::permute(const std::vector<uint32_t>& perm) {
  std::vector<float> scratch;
  permute(perm, scratch);
}

void Particles::push(Vec3 p, Vec3 v, float r, float m, uint32_t ident) {
  x.push_back(p.x);
  y.push_back(p.y);
  z.push_back(p.z);
  vx.push_back(v.x);
  vy.push_back(v.y);
  vz.push_back(v.z);
  radius.push_back(r);
  mass.push_back(m);
  density.push_back(0);
  pressure.push_back(0);
  budget.push_back(0);
  flags.push_back(0);
  id.push_back(ident);
}

const char* stage_name(Stage s) {
  switch (s) {
    case Stage::emit: return "emit";
    case Stage::neighbors: return "neighbors";
    case Stage::density: return "density";
    case Stage::forces: return "forces";
    case Stage::integrate: return "integrate";
    case Stage::collide: return "collide";
    case Stage::frozen: return "frozen";
    case Stage::diagnostics: return "diagnostics";
    case Stage::count: break;
  }
  return "?";
}

namespace {

// The state's plain fields after the particles, in one list for writing and reading
// (ArchiveWriter and ArchiveReader share pod() and vec()).
template <typename Archive, typename S>
void state_fields(Archive& a, S& s) {
  a.tag("state");
  a.pod(s.time), a.pod(s.steps), a.pod(s.dt), a.pod(s.last_taken), a.pod(s.next_id), a.pod(s.counters);
  a.vec(s.springs), a.vec(s.hydrographs);
  a.pod(s.reservoir_volume), a.pod(s.reservoir_geometric_volume), a.pod(s.timing_ms), a.pod(s.max_speed);
  a.pod(s.nonfinite), a.pod(s.nonfinite_first_id), a.pod(s.settle_steps);
}

}  // namespace

void save_state(ArchiveWriter& a, const State& s) {
  a.tag("particles");
  s.p.each_field([&a](const auto& v) { a.vec(v); });
  state_fields(a, s);
}

void load_state(ArchiveReader& a, State& s) {
  a.tag("particles");
  s.p.each_field([&a](auto& v) { a.vec(v); });
  const size_t n = s.p.size();
  s.p.each_field([&](const auto& v) {
    if (v.size() != n) a.fail("particle fields of different lengths");
  });
  state_fields(a, s);
}

}  // namespace rivulet
