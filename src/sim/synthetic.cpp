#include "rivulet/synthetic.h"

#include <algorithm>
#include <cmath>

#include "rivulet/sim.h"

namespace rivulet {

namespace {

constexpr float kSpacing = 1.0f;   // particle spacing (m); radius = spacing / 2
constexpr float kJitter = 0.1f;    // uniform jitter of the lattice positions (m)

// River bed: a 2 % incline down +x with gentle waves (m).
float river_bed(double x, double y) {
  return static_cast<float>(-0.02 * x + 0.4 * std::sin(0.21 * x) * std::cos(0.17 * y));
}

// The river layer: columns on a jittered square lattice over a strip four times as
// long (x) as it is wide (y), each 1, 2 or 3 particles deep (mean 2).
struct RiverShape {
  int width = 1, length = 1;  // columns across and along
};

RiverShape river_shape(size_t n) {
  const double columns = std::max(1.0, double(n) / 2.0);
  RiverShape s;
  s.width = std::max(1, static_cast<int>(std::ceil(std::sqrt(columns / 4.0))));
  s.length = std::max(1, static_cast<int>(std::ceil(columns / s.width)));
  return s;
}

template <typename Add>
void river_points(size_t n, uint64_t seed, Add add) {
  const RiverShape sh = river_shape(n);
  Rng rng(seed);
  size_t made = 0;
  // Column depths come in a repeating 1, 2, 3 pattern shuffled per column, so the
  // mean depth is 2 and the layer covers the strip; the strip fills row by row and
  // grows past its planned length when the depths run short.
  for (int i = 0; made < n; ++i)
    for (int j = 0; j < sh.width && made < n; ++j) {
      const int depth = 1 + static_cast<int>(rng.next_u64() % 3);
      const double cx = i * kSpacing + rng.uniform(-kJitter, kJitter);
      const double cy = j * kSpacing + rng.uniform(-kJitter, kJitter);
      const float bed = river_bed(cx, cy);
      for (int l = 0; l < depth && made < n; ++l, ++made)
        add(cx, cy, bed + (l + 0.5) * kSpacing + 0.05 + rng.uniform(0.0, kJitter));
    }
}

constexpr int kDenseLayers = 12;  // the block is at most this many particles tall

template <typename Add>
void dense_points(size_t n, uint64_t seed, Add add) {
  // A cube up to kDenseLayers tall, then a wider slab: hydrostatic pressure grows
  // with the height, and a tall block would need a stiffer fluid and shorter steps.
  const double layers = std::min<double>(kDenseLayers, std::cbrt(double(n)));
  const int side = std::max(1, static_cast<int>(std::ceil(std::sqrt(double(n) / layers))));
  Rng rng(seed);
  size_t made = 0;
  for (int k = 0; made < n; ++k)
    for (int j = 0; j < side && made < n; ++j)
      for (int i = 0; i < side && made < n; ++i, ++made)
        add(i * kSpacing + rng.uniform(-kJitter, kJitter), j * kSpacing + rng.uniform(-kJitter, kJitter),
            (k + 0.5) * kSpacing + 0.05 + rng.uniform(0.0, kJitter));
}

}  // namespace

const char* synthetic_layout_name(SyntheticLayout l) {
  return l == SyntheticLayout::river ? "river" : "dense";
}

float synthetic_radius(SyntheticLayout l) { return l == SyntheticLayout::river ? 2.25f : 2.05f; }

void synthetic_points(SyntheticLayout l, size_t n, uint64_t seed, std::vector<float>& x,
                      std::vector<float>& y, std::vector<float>& z) {
  x.clear();
  y.clear();
  z.clear();
  auto add = [&](double px, double py, double pz) {
    x.push_back(static_cast<float>(px));
    y.push_back(static_cast<float>(py));
    z.push_back(static_cast<float>(pz));
  };
  if (l == SyntheticLayout::river) river_points(n, seed, add);
  else dense_points(n, seed, add);
}

SyntheticScene make_synthetic_scene(SyntheticLayout l, size_t n, uint64_t seed) {
  std::vector<float> px, py, pz;
  synthetic_points(l, n, seed, px, py, pz);
  float xmax = 0, ymax = 0;
  for (size_t k = 0; k < px.size(); ++k) {
    xmax = std::max(xmax, px[k]);
    ymax = std::max(ymax, py[k]);
  }
  // Terrain with 1 m cells and a margin around the water: 20 % of the length
  // downstream for the river, 10 m on every other side.
  const double margin = 10.0;
  const double x0 = -margin, y0 = -margin;
  const double x1 = xmax + margin + (l == SyntheticLayout::river ? 0.2 * xmax : 0.0), y1 = ymax + margin;
  const int nx = static_cast<int>(std::ceil(x1 - x0)) + 1, ny = static_cast<int>(std::ceil(y1 - y0)) + 1;
  // The block stands in a basin that fits it (the walls rise over one cell), whose walls
  // rise above its top, so that it stays a block of water while it is timed.
  float zmax = 0;
  for (float v : pz) zmax = std::max(zmax, v);
  const float wall = zmax + 3.0f;
  std::vector<float> h(static_cast<size_t>(nx) * ny);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const double x = x0 + i, y = y0 + j;
      const bool inside = x >= -1.0 && x <= xmax + 1.0 && y >= -1.0 && y <= ymax + 1.0;
      h[static_cast<size_t>(j) * nx + i] =
          l == SyntheticLayout::river ? river_bed(x, y) : inside ? 0.0f : wall;
    }
  SyntheticScene sc;
  Model& m = sc.model;
  m.name = std::string(synthetic_layout_name(l)) + "-" + std::to_string(px.size());
  m.terrain = Heightfield(nx, ny, 1.0, 1.0, x0, y0, std::move(h));
  m.sph.h = synthetic_radius(l);
  // Stiff enough that the hydrostatic pressure of the layer (3 m) or the block
  // (12 m) compresses the water by about 3 %; steps well inside the CFL limit.
  const bool river = l == SyntheticLayout::river;
  m.sph.stiffness = river ? 1000.0f : 4000.0f;
  m.sph.viscosity = 20.0f;
  m.collision.terrain_friction = 0.2f;
  m.integrator.dt = river ? 0.01 : 0.005;
  m.duration = 1e9;
  m.seed = seed;
  m.max_radius = 0.5f * kSpacing;
  sc.state = make_state(m);
  State& s = sc.state;
  const float r = 0.5f * kSpacing;
  const float mass = m.sph.rest_density * particle_volume(r);
  const Vec3 v = l == SyntheticLayout::river ? Vec3{2.0f, 0.0f, 0.0f} : Vec3{0.0f, 0.0f, 0.0f};
  s.p.reserve(px.size());
  for (size_t k = 0; k < px.size(); ++k) {
    // Every particle clears the bed under it by at least 1 cm.
    const float z = std::max(pz[k], m.terrain.height(px[k], py[k]) + r + 0.01f);
    s.p.push({px[k], py[k], z}, v, r, mass, s.next_id++);
    s.p.density.back() = m.sph.rest_density;
    s.counters.volume_emitted += particle_volume(r);
  }
  s.counters.emitted = px.size();
  s.counters.max_alive = px.size();
  return sc;
}

bool parse_synthetic_name(const std::string& name, SyntheticLayout& l, size_t& n) {
  const size_t dash = name.find('-');
  if (dash == std::string::npos) return false;
  const std::string kind = name.substr(0, dash), count = name.substr(dash + 1);
  if (kind == "river") l = SyntheticLayout::river;
  else if (kind == "dense") l = SyntheticLayout::dense;
  else return false;
  if (count.empty() || count.size() > 12) return false;
  size_t digits = 0;
  while (digits < count.size() && std::isdigit(static_cast<unsigned char>(count[digits]))) ++digits;
  if (digits == 0) return false;
  const std::string suffix = count.substr(digits);
  size_t scale = 1;
  if (suffix == "k") scale = 1000;
  else if (suffix == "m") scale = 1000000;
  else if (!suffix.empty()) return false;
  const size_t v = std::stoull(count.substr(0, digits)) * scale;
  if (v == 0 || v > 100000000) return false;
  n = v;
  return true;
}

}  // namespace rivulet
