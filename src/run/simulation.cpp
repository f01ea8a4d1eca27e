// rivulet's embedding API (include/rivulet/simulation.h).
#include "rivulet/simulation.h"

#include <cmath>
#include <utility>

#include "rivulet/io.h"
#include "rivulet/scene.h"
#include "rivulet/sources.h"

namespace rivulet {

Simulation::Simulation(std::string text, std::string source, std::string dir, std::vector<std::string> overrides)
    : text_(std::move(text)), source_(std::move(source)), dir_(std::move(dir)) {
  rebuild(std::move(overrides));
}

Simulation::Simulation(Simulation&&) noexcept = default;
Simulation& Simulation::operator=(Simulation&&) noexcept = default;
Simulation::~Simulation() = default;

Simulation Simulation::load(const std::string& name_or_path, const std::vector<std::string>& overrides) {
  SceneSource src = read_scene_source(name_or_path);
  return Simulation(src.text, src.source, src.dir, overrides);
}

Simulation Simulation::from_toml(const std::string& text, const std::string& dir, const std::vector<std::string>& overrides) {
  return Simulation(text, "scene.toml", dir, overrides);
}

void Simulation::rebuild(std::vector<std::string> overrides) {
  // Parse first: a bad key leaves the simulation as it was.
  Model m = model_of_scene(parse_scene(text_, source_, dir_, overrides));
  overrides_ = std::move(overrides);
  model_ = std::move(m);
  state_ = make_state(model_);
  work_ = std::make_unique<Workspace>();
  work_->solver = make_solver(model_);
}

void Simulation::set(const std::string& key, const std::string& value) {
  if (state_.steps > 0)
    throw UserError(key, "the simulation has run " + std::to_string(state_.steps) +
                             " step(s); keys are set before the first step (springs and wind change any time)");
  std::vector<std::string> next = overrides_;
  next.push_back(key + "=" + value);
  rebuild(std::move(next));
}

void Simulation::step(int64_t n) {
  for (int64_t k = 0; k < n; ++k) rivulet::step(model_, state_, *work_);
}

RunSummary Simulation::run(const std::string& out_dir, int64_t steps, bool render) const {
  RunOptions o;
  o.out_dir = out_dir;
  o.steps = steps;
  o.render = render;
  o.overwrite = true;
  return run_simulation(model_, o);
}

size_t Simulation::add_spring(const SpringSettings& s) {
  SpringSettings sp = s;
  if (!model_.terrain.contains(sp.position.x, sp.position.y))
    throw UserError("add_spring", "the spring's centre lies off the terrain");
  if (std::isnan(sp.position.z))
    sp.position.z = model_.terrain.height(sp.position.x, sp.position.y) + sp.r_max + sp.above_terrain;
  if (!(sp.r_min > 0) || sp.r_max < sp.r_min)
    throw UserError("add_spring", "expected radii with 0 < r_min <= r_max");
  if (sp.name.empty()) sp.name = "spring" + std::to_string(model_.springs.size());
  model_.springs.push_back(sp);
  model_.max_radius = std::max(model_.max_radius, sp.r_max);
  state_.springs.push_back({0.0, 0, Rng(mix_seed(model_.seed, model_.springs.size() - 1))});
  return model_.springs.size() - 1;
}

void Simulation::move_spring(size_t k, double x, double y, double z) {
  if (k >= model_.springs.size())
    throw UserError("move_spring", "no spring " + std::to_string(k) + " (there are " +
                                       std::to_string(model_.springs.size()) + ")");
  const float fx = static_cast<float>(x), fy = static_cast<float>(y);
  if (!model_.terrain.contains(fx, fy)) throw UserError("move_spring", "the point lies off the terrain");
  SpringSettings& sp = model_.springs[k];
  sp.position = {fx, fy, std::isnan(z) ? model_.terrain.height(fx, fy) + sp.r_max + sp.above_terrain : static_cast<float>(z)};
}

void Simulation::set_wind(double vx, double vy, double vz, double drag) {
  if (!(drag >= 0) || !std::isfinite(vx) || !std::isfinite(vy) || !std::isfinite(vz))
    throw UserError("set_wind", "expected a finite wind and a drag rate >= 0 (1/s)");
  model_.sph.wind = {static_cast<float>(vx), static_cast<float>(vy), static_cast<float>(vz)};
  model_.sph.wind_drag = static_cast<float>(drag);
}

void Simulation::write_particles(const std::string& path, bool ascii) const {
  write_vtp(path, state_.p, &model_.terrain, !ascii);
}

std::string Simulation::summary_json() const {
  RunSummary r;
  fill_summary(model_, state_, *work_, 0.0, r);
  return rivulet::summary_json(r);
}

}  // namespace rivulet
