#include "rivulet/neighborhood.h"

#include <cmath>

#include "rivulet/archive.h"

namespace rivulet {

NeighborBins& Neighborhood::use_bins() {
  form_ = Form::bins;
  if (rows_.rows() > 0) rows_ = NeighborList{};  // rows from a rebuild within a step: let them go
  return bins_;
}

NeighborList& Neighborhood::use_rows() {
  form_ = Form::rows;
  return rows_;
}

void Neighborhood::set_rows(NeighborList rows) {
  rows_ = std::move(rows);
  form_ = Form::rows;
}

size_t Neighborhood::bytes() const { return bins_.bytes() + neighbor_list_bytes(rows_); }

size_t PassScratch::bytes() const {
  size_t b = floats.capacity() * sizeof(float) + counts.capacity() * sizeof(uint64_t);
  for (const auto& k : kept) b += k.capacity() * sizeof(uint32_t);
  return b;
}

void VerletNeighbors::keep_build_positions(PointsView pos) {
  bx_.assign(pos.x, pos.x + pos.n);
  by_.assign(pos.y, pos.y + pos.n);
  bz_.assign(pos.z, pos.z + pos.n);
}

void VerletNeighbors::build_rows(const VerletSettings& vs, PointsView pos, float skin_cap) {
  build_neighbors(vs.method, pos, vs.radius, hood_.use_rows(), search_, skin_.data(), skin_cap);
  keep_build_positions(pos);
}

// Puts the particles in bin order for their positions and skins now, with the arrays
// in `follow`, and builds the bins (rows when that fails, which it cannot for
// particles in that order).
void VerletNeighbors::rebin(const VerletSettings& vs, State& s, std::initializer_list<std::vector<float>*> follow,
                            std::vector<float>& gather) {
  Particles& p = s.p;
  const size_t n = p.size();
  const float skin_cap = sorted_skin_cap(vs.radius, skin_.data(), n, search_);
  const std::vector<uint32_t>& perm =
      bin_order(PointsView{p.x.data(), p.y.data(), p.z.data(), n}, vs.radius, skin_.data(), skin_cap, search_);
  p.permute(perm, gather);
  permute_arrays({&skin_}, perm, gather);
  permute_arrays(follow, perm, gather);  // one parallel region for all of them
  const PointsView pos{p.x.data(), p.y.data(), p.z.data(), n};
  if (!build_bins_sorted(pos, vs.radius, skin_.data(), skin_cap, hood_.use_bins(), search_)) {
    build_rows(vs, pos, skin_cap);
    return;
  }
  keep_build_positions(pos);
}

void VerletNeighbors::prepare(const VerletSettings& vs, State& s, PassScratch& scratch) {
  StageTimer t(s, Stage::neighbors);
  Particles& p = s.p;
  const size_t n = p.size();
  // The sorted search reorders at each build, along its own bins; the others put the
  // particles in spatial order now and then, so that neighbours sit close in memory.
  const bool aligned = vs.method == NeighborMethod::sorted;
  const bool reorder = !aligned && (removed_ || ++steps_since_reorder_ >= kReorderEvery);
  if (reorder) {
    spatial_order(PointsView{p.x.data(), p.y.data(), p.z.data(), n}, vs.radius, perm_, search_);
    p.permute(perm_, scratch.floats);
    steps_since_reorder_ = 0;
  }
  // Kept for kListSteps steps, each particle's skin covering its own motion over that
  // span (1.2 dt |v| per step) and a floor of h/100 per step for one at rest (h/1000
  // made the canyon rebuild in every second step). New, removed or reordered
  // particles always rebuild: rows follow the indices, and removals and emissions in
  // between can leave the count as it was.
  const bool fresh = reorder || removed_ || hood_.size() != n || ++steps_since_build_ >= kListSteps ||
                     (aligned && hood_.form() != Neighborhood::Form::bins);
  if (!fresh) return;
  skin_.resize(n);
  const float span = static_cast<float>(kListSteps);
  const float floor_skin = 1e-2f * vs.radius * span;
  const float dt_skin = vs.dt_skin * span;
  float* skin = skin_.data();
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    const float v = std::sqrt(p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]);
    skin[k] = 1.2f * dt_skin * v + floor_skin;
  }
  if (aligned) rebin(vs, s, {}, scratch.floats);
  else build_rows(vs, PointsView{p.x.data(), p.y.data(), p.z.data(), n}, -1);
  steps_since_build_ = 0;
  removed_ = false;
}

void VerletNeighbors::ensure(const VerletSettings& vs, State& s, PointsView pos, bool own,
                             std::initializer_list<std::vector<float>*> follow, PassScratch& scratch) {
  // A pair closer than h now was closer than h + skin_i + skin_j at the build while
  // no particle has moved more than its skin since.
  int stale = 0;
  const size_t n = pos.n;
  const float *x = pos.x, *y = pos.y, *z = pos.z;
  const float *bx = bx_.data(), *by = by_.data(), *bz = bz_.data();
  float* skin = skin_.data();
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
  if (vs.method == NeighborMethod::sorted && own) rebin(vs, s, follow, scratch.floats);
  else build_rows(vs, pos, -1);
}

size_t VerletNeighbors::bytes() const {
  auto b = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  return hood_.bytes() + neighbor_scratch_bytes(search_) + b(bx_) + b(by_) + b(bz_) + b(skin_) + b(perm_);
}

void Neighborhood::save(ArchiveWriter& a) const {
  a.tag("neighborhood");
  a.pod(form_);
  if (form_ == Form::bins) {
    const NeighborBins& b = bins_;
    a.pod(b.radius), a.pod(b.n), a.pod(b.binned);
    a.vec(b.start), a.vec(b.range), a.vec(b.near_start), a.vec(b.near), a.vec(b.partner_start);
    std::vector<uint32_t> partners;
    for (const auto& [i, j] : b.partners) partners.push_back(i), partners.push_back(j);
    a.vec(partners);
    a.vec(b.wide_start), a.vec(b.wide_rows);
  } else if (form_ == Form::rows) {
    const NeighborList& r = rows_;
    a.pod(r.radius);
    a.pod<uint64_t>(r.parts.size());
    for (const NeighborRow& part : r.parts) {
      a.pod<uint64_t>(part.size());
      a.bytes(part.data(), part.size() * sizeof(uint32_t));
    }
    a.vec(r.offset), a.vec(r.count), a.vec(r.part);
  }
}

void Neighborhood::load(ArchiveReader& a) {
  a.tag("neighborhood");
  a.pod(form_);
  if (form_ == Form::bins) {
    NeighborBins& b = bins_;
    a.pod(b.radius), a.pod(b.n), a.pod(b.binned);
    a.vec(b.start), a.vec(b.range), a.vec(b.near_start), a.vec(b.near), a.vec(b.partner_start);
    std::vector<uint32_t> partners;
    a.vec(partners);
    if (partners.size() % 2) a.fail("an odd number of partner indices");
    b.partners.clear();
    for (size_t k = 0; k < partners.size(); k += 2) b.partners.emplace_back(partners[k], partners[k + 1]);
    a.vec(b.wide_start), a.vec(b.wide_rows);
    if (b.binned > b.n) a.fail("bins of more grouped points than points");
  } else if (form_ == Form::rows) {
    NeighborList& r = rows_;
    a.pod(r.radius);
    const uint64_t parts = a.get<uint64_t>();
    if (parts > 1u << 16) a.fail("more row parts than a list holds");
    r.parts.resize(parts);
    for (NeighborRow& part : r.parts) {
      const uint64_t n = a.get<uint64_t>();
      a.check_left(n, sizeof(uint32_t));
      part.resize(n);
      a.bytes(part.data(), n * sizeof(uint32_t));
    }
    a.vec(r.offset), a.vec(r.count), a.vec(r.part);
    const size_t n = r.count.size();
    if (r.offset.size() != n || r.part.size() != n) a.fail("rows of different lengths");
    for (size_t i = 0; i < n; ++i)
      if (r.part[i] >= r.parts.size() || uint64_t{r.offset[i]} + r.count[i] > r.parts[r.part[i]].size())
        a.fail("a row outside its part");
  } else if (form_ != Form::none) {
    a.fail("an unknown neighbourhood form");
  }
}

void VerletNeighbors::save(ArchiveWriter& a) const {
  a.tag("neighbors");
  hood_.save(a);
  fields(a, *this);
}

void VerletNeighbors::load(ArchiveReader& a) {
  a.tag("neighbors");
  hood_.load(a);
  fields(a, *this);
}

}  // namespace rivulet
