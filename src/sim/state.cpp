#include "rivulet/state.h"

namespace rivulet {

void Particles::resize(size_t n) {
  for (auto* v : {&x, &y, &z, &vx, &vy, &vz, &radius, &mass, &density, &pressure, &budget})
    v->resize(n);
  flags.resize(n);
  id.resize(n);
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

template <typename T>
static void permute_one(std::vector<T>& v, const std::vector<uint32_t>& perm) {
  std::vector<T> out(v.size());
  for (size_t k = 0; k < perm.size(); ++k) out[k] = v[perm[k]];
  v.swap(out);
}

void Particles::permute(const std::vector<uint32_t>& perm) {
  for (auto* v : {&x, &y, &z, &vx, &vy, &vz, &radius, &mass, &density, &pressure, &budget})
    permute_one(*v, perm);
  permute_one(flags, perm);
  permute_one(id, perm);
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

}  // namespace rivulet
