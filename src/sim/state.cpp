#include "rivulet/state.h"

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

// v[k] = old v[perm[k]], through `tmp` (n elements): the array keeps its storage,
// so pointers into it stay valid.
template <typename T>
static void permute_one(std::vector<T>& v, const std::vector<uint32_t>& perm, std::vector<T>& tmp) {
  const size_t n = perm.size();
  tmp.resize(n);
  T* t = tmp.data();
  T* a = v.data();
  const uint32_t* q = perm.data();
#pragma omp parallel
  {
#pragma omp for schedule(static)
    for (size_t k = 0; k < n; ++k) t[k] = a[q[k]];
#pragma omp for schedule(static)
    for (size_t k = 0; k < n; ++k) a[k] = t[k];
  }
}

void permute_arrays(std::initializer_list<std::vector<float>*> arrays, const std::vector<uint32_t>& perm) {
  std::vector<float> tmp;
  for (auto* v : arrays)
    if (v->size() == perm.size()) permute_one(*v, perm, tmp);
}

void Particles::permute(const std::vector<uint32_t>& perm) {
  std::vector<float> tmp;
  for (auto* v : {&x, &y, &z, &vx, &vy, &vz, &radius, &mass, &density, &pressure, &budget})
    permute_one(*v, perm, tmp);
  std::vector<uint8_t> tmp8;
  permute_one(flags, perm, tmp8);
  std::vector<uint32_t> tmp32;
  permute_one(id, perm, tmp32);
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
