#include "rivulet/summary.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>

namespace rivulet {
namespace {

using Json = nlohmann::ordered_json;

// The run as a whole: scene, steps, particles, volumes, stage times and counters.
void add_run(Json& j, const RunSummary& s) {
  j["version"] = RIVULET_VERSION;
  j["commit"] = s.run.commit;
  j["scene"] = s.scene;
  j["seed"] = s.seed;
  j["threads"] = s.threads;
  j["steps"] = s.steps;
  j["sim_time_s"] = s.sim_time_s;
  j["dt_s"] = s.dt_s;
  j["wall_s"] = s.wall_s;
  j["steps_per_s"] = s.steps_per_s;
  j["particles"] = {{"emitted", s.counters.emitted},         {"alive", s.alive},
                    {"absorbed", s.counters.absorbed},       {"left_domain", s.counters.left_domain},
                    {"frozen", s.diag.frozen},               {"max_alive", s.counters.max_alive}};
  j["volume_m3"] = {{"emitted", s.counters.volume_emitted}, {"alive", s.diag.volume_alive}};
  j["below_terrain"] = s.diag.below_terrain;
  j["nan_particles"] = s.diag.nan_particles + s.counters.nan_removed;
  Json t;
  for (size_t k = 0; k < s.timing_ms.size(); ++k) t[stage_name(static_cast<Stage>(k))] = s.timing_ms[k];
  j["timing_ms"] = t;
  j["peak_rss_mb"] = s.peak_rss_mb;
  j["integrator"] = s.integrator;
  nlohmann::ordered_json solver;
  solver["model"] = s.solver;
  for (const auto& [name, value] : s.solver_stats) solver[name] = value;
  j["solver"] = solver;
  j["interrupted"] = s.status == RunStatus::interrupted;
  j["status"] = run_status_name(s.status);
  j["run"] = {{"command_line", s.run.command_line},
              {"version", s.run.version},
              {"commit", s.run.commit},
              {"started_utc", s.run.started_utc},
              {"machine", {{"hostname", s.run.hostname}, {"cpu", s.run.cpu}, {"cores", s.run.cores}, {"os", s.run.os}}},
              {"threads", s.run.threads},
              {"scene_file", s.run.scene_file}};
  if (s.status != RunStatus::ok) j["reason"] = s.reason;
  if (s.checkpoint_interval_s > 0 || s.resumed_at_step >= 0)
    j["checkpoint"] = {{"interval_s", s.checkpoint_interval_s},
                       {"written", s.checkpoints},
                       {"resumed_at_step", s.resumed_at_step >= 0 ? Json(s.resumed_at_step) : Json()}};
  j["nonfinite_steps"] = s.counters.nonfinite_steps;
  j["terrain_tests"] = {{"run", s.counters.terrain_tests}, {"skipped_frozen", s.counters.terrain_skipped}, {"in_cell", s.counters.terrain_in_cell}};
  j["cfl_warning_steps"] = s.counters.cfl_warnings;
  j["rejected_steps"] = s.counters.rejected_steps;
  j["neighbor_list_rebuilds"] = s.counters.list_rebuilds;
  j["kinetic_energy_j"] = s.diag.kinetic_energy;
}

// One place's answer; its length or area as its kind has one.
Json place_json(const PlaceAnswer& a) {
  auto num_or_null = [](double v) { return std::isfinite(v) ? Json(v) : Json(); };
  Json p;
  p["name"] = a.name;
  p["kind"] = a.kind == PlaceKind::point ? "point" : a.kind == PlaceKind::line ? "line" : "polygon";
  p["reached"] = a.reached;
  p["first_arrival_s"] = num_or_null(a.first_arrival_s);
  p["max_depth_m"] = a.max_depth_m;
  p["wet_fraction"] = a.wet_fraction;
  p["wet_duration_s"] = a.wet_duration_s;
  if (a.kind == PlaceKind::line) p["length_m"] = a.size;
  if (a.kind == PlaceKind::polygon) p["area_m2"] = a.size;
  return p;
}

// The flood answers: places, volumes, inflows, outflows, breaches, areas and files.
Json flood_json(const RunSummary& s) {
  const FloodReport& f = s.flood_report;
  Json places = Json::array();
  for (const PlaceAnswer& a : f.places) places.push_back(place_json(a));
  Json fl;
  fl["threshold_m"] = f.threshold_m;
  fl["samples"] = f.samples;
  fl["places"] = places;
  fl["volume_m3"] = {{"particles", f.particle_volume_m3},
                     {"grid", f.grid_volume_m3},
                     {"max_relative_difference", f.max_grid_volume_error},
                     {"reservoirs", s.reservoir_volume_m3},
                     {"reservoirs_geometric", s.reservoir_geometric_m3}};
  Json hy = Json::array();
  for (const auto& [name, v] : s.hydrograph_volumes)
    hy.push_back({{"name", name}, {"table_m3", v[0]}, {"delivered_m3", v[1]}});
  fl["hydrographs"] = hy;
  fl["outflow_m3"] = {{"west", s.counters.outflow_volume[0]},
                      {"east", s.counters.outflow_volume[1]},
                      {"south", s.counters.outflow_volume[2]},
                      {"north", s.counters.outflow_volume[3]}};
  Json br = Json::array();
  for (const auto& [name, t] : s.breaches) br.push_back({{"dam", name}, {"time_s", t}});
  fl["breaches"] = br;
  fl["dam_contacts"] = s.counters.dam_contacts;
  fl["max_wet_area_m2"] = f.max_wet_area_m2;
  fl["ever_wet_area_m2"] = f.ever_wet_area_m2;
  fl["gauges"] = f.gauges.size();
  fl["files"] = f.files;
  return fl;
}

}  // namespace

const char* run_status_name(RunStatus s) {
  switch (s) {
    case RunStatus::ok: return "ok";
    case RunStatus::interrupted: return "interrupted";
    case RunStatus::failed: return "failed";
  }
  return "?";
}

std::string summary_json(const RunSummary& s) {
  Json j;
  add_run(j, s);
  if (s.rendered) {
    j["render"] = {{"frames", s.frames},
                   {"video", s.video.empty() ? Json() : Json(s.video)},  // null: interrupted or failed
                   {"poster", s.poster},
                   {"ms_per_frame", s.frames ? s.render_ms / s.frames : 0.0},
                   {"renderer", s.gl_renderer},
                   {"poster_spray_sprites", s.poster_sprites}};
    if (s.water_mask) {
      j["render"]["poster_water_pixels"] = s.poster_mask.water_pixels;
      j["render"]["poster_water_regions"] = s.poster_mask.regions;
      j["render"]["poster_largest_region_share"] = s.poster_mask.largest_share;
    }
  }
  if (s.carpet)
    j["carpet"] = {{"spacing_m", s.carpet_spacing_m},
                   {"frames", s.carpet_frames},
                   {"quads_last_frame", s.carpet_quads},
                   {"ms_per_step", s.steps ? s.carpet_ms / s.steps : 0.0}};
  if (s.flood) j["flood"] = flood_json(s);
  return j.dump(2);
}

std::string flood_text(const RunSummary& s) {
  if (!s.flood) return "";
  const FloodReport& f = s.flood_report;
  std::string out;
  char b[256];
  std::snprintf(b, sizeof b, "flood (wet: depth > %.3g m):\n", f.threshold_m);
  out += b;
  size_t w = 5;
  for (const PlaceAnswer& a : f.places) w = std::max(w, a.name.size());
  std::snprintf(b, sizeof b, "  %-*s  %-7s  %-7s  %12s  %11s  %9s  %11s\n", static_cast<int>(w), "place", "kind", "reached",
                "first wet (s)", "max depth (m)", "wet share", "wet for (s)");
  out += b;
  for (const PlaceAnswer& a : f.places) {
    char t[32] = "-";
    if (a.reached) std::snprintf(t, sizeof t, "%.1f", a.first_arrival_s);
    std::snprintf(b, sizeof b, "  %-*s  %-7s  %-7s  %12s  %13.3f  %8.0f%%  %11.1f\n", static_cast<int>(w), a.name.c_str(),
                  a.kind == PlaceKind::point ? "point" : a.kind == PlaceKind::line ? "line" : "polygon",
                  a.reached ? "yes" : "no", t, a.max_depth_m, 100 * a.wet_fraction, a.wet_duration_s);
    out += b;
  }
  std::snprintf(b, sizeof b,
                "  water on the grid %.6g m^3, in the particles %.6g m^3 (largest difference %.2g); "
                "wet area at most %.4g km^2, ever %.4g km^2\n",
                f.grid_volume_m3, f.particle_volume_m3, f.max_grid_volume_error, f.max_wet_area_m2 * 1e-6,
                f.ever_wet_area_m2 * 1e-6);
  out += b;
  for (const auto& [name, v] : s.hydrograph_volumes) {
    std::snprintf(b, sizeof b, "  hydrograph %s: %.6g m^3 in the table so far, %.6g m^3 delivered\n", name.c_str(), v[0],
                  v[1]);
    out += b;
  }
  if (!f.files.empty()) {
    out += "  files:";
    for (const std::string& fn : f.files) out += " " + fn;
    out += "\n";
  }
  return out;
}

}  // namespace rivulet
