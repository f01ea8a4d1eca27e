#include "rivulet/run.h"

#include <nlohmann/json.hpp>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <vector>

#include "rivulet/carpet.h"
#include "rivulet/io.h"
#include "rivulet/plot.h"
#include "rivulet/render.h"

namespace rivulet {

namespace {

const char* integrator_name(Integrator i) {
  switch (i) {
    case Integrator::euler: return "euler";
    case Integrator::rk2: return "rk2";
    case Integrator::rk32: return "rk32";
  }
  return "?";
}

void draw_progress(double frac, const State& s, double steps_per_s, double eta_s) {
  const int width = 28;
  const int fill = static_cast<int>(std::clamp(frac, 0.0, 1.0) * width);
  std::string bar(fill, '=');
  if (fill < width) bar += '>' + std::string(width - fill - 1, ' ');
  std::fprintf(stderr, "\r[%s] %3d%%  t=%.2fs  step %lld  %zu particles  %.0f steps/s  ETA %.0fs ",
               bar.c_str(), static_cast<int>(frac * 100), s.time, static_cast<long long>(s.steps),
               s.p.size(), steps_per_s, eta_s);
  std::fflush(stderr);
}

}  // namespace

RunSummary run_simulation(const Model& m, const RunOptions& o, State* final_state) {
  namespace fs = std::filesystem;
  const bool files = !o.out_dir.empty();
  // The renderer first: without EGL the run stops here, before it writes anything.
  const bool render = files && o.render && m.output.render;
  std::unique_ptr<Renderer> renderer;
  if (render) {
    renderer = std::make_unique<Renderer>(m.terrain, render_settings(m.output));
  }
  // The first state before any directory: a reservoir that cannot be filled stops here.
  State s = make_state(m);
  if (files) {
    std::error_code ec;
    fs::create_directories(m.output.vtp ? fs::path(o.out_dir) / "particles" : fs::path(o.out_dir), ec);
    if (ec) throw UserError(o.out_dir, "cannot create the output directory: " + ec.message());
  }
  Workspace w;
  const double duration = o.duration >= 0 ? o.duration : m.duration;
  std::unique_ptr<FloodRecorder> flood;
  if (m.flood.enabled) {
    flood = std::make_unique<FloodRecorder>(m, duration);
    flood->sample(s.p, s.time);  // the reservoirs at rest
  }
  // The carpet, built every step (it falls and is pushed incrementally) and written
  // at each frame.
  const bool want_carpet = !m.output.carpet.empty() || render;
  const CarpetSettings cs = carpet_settings(m);
  const float spacing = cs.spacing;
  std::unique_ptr<Carpet> carpet;
  if (want_carpet) {
    carpet = std::make_unique<Carpet>(m.terrain, cs);
    if (files && !m.output.carpet.empty()) {
      std::error_code ec;
      fs::create_directories(fs::path(o.out_dir) / "carpet", ec);
      if (ec) throw UserError(o.out_dir, "cannot create the carpet directory: " + ec.message());
    }
  }
  if (render) {
    std::error_code ec;
    fs::create_directories(fs::path(o.out_dir) / "frames", ec);
    if (ec) throw UserError(o.out_dir, "cannot create the frames directory: " + ec.message());
  }
  int64_t frame_count = 0;
  double render_ms = 0, next_render = 0;
  std::vector<uint8_t> image, poster_image;
  size_t poster_quads = 0;
  auto render_frame = [&]() {
    Stopwatch rw;
    if (!m.dams.empty()) renderer->set_walls(m.dams, s.time);
    renderer->draw(carpet.get(), s.p, image, static_cast<float>(s.time));
    // The poster is the frame with the most water drawn (the last, on a tie).
    if (poster_image.empty() || renderer->last_quads() >= poster_quads) {
      poster_image = image;
      poster_quads = renderer->last_quads();
    }
    char name[32];
    std::snprintf(name, sizeof name, "%06lld.png", static_cast<long long>(frame_count++));
    write_png_rgb((fs::path(o.out_dir) / "frames" / name).string(), renderer->width(), renderer->height(),
                  image.data());
    render_ms += rw.ms();
  };
  double carpet_ms = 0;
  int64_t carpet_frames = 0;
  uint64_t carpet_quads = 0;
  std::vector<uint32_t> quads;
  const bool by_steps = o.steps >= 0;
  const bool tty = o.progress && ::isatty(2);
  std::vector<std::pair<double, std::string>> frames;
  auto write_frame = [&]() {
    if (files && carpet && !m.output.carpet.empty()) {
      carpet->traverse(quads);
      carpet_quads = quads.size();
      char stem[32];
      std::snprintf(stem, sizeof stem, "%06lld.", static_cast<long long>(s.steps));
      for (const std::string& f : m.output.carpet)
        write_carpet_mesh((fs::path(o.out_dir) / "carpet" / (stem + f)).string(), *carpet, quads);
      ++carpet_frames;
    }
    if (!files || !m.output.vtp) return;
    char name[32];
    std::snprintf(name, sizeof name, "%06lld.vtp", static_cast<long long>(s.steps));
    write_vtp((fs::path(o.out_dir) / "particles" / name).string(), s.p);
    frames.emplace_back(s.time, std::string("particles/") + name);
  };
  double next_frame = m.output.interval > 0 ? m.output.interval : 1e300;
  Stopwatch wall;
  double last_draw = -1;
  RunSummary r;
  while (by_steps ? s.steps < o.steps : s.time < duration - 1e-9) {
    if (o.stop && o.stop->load()) {
      r.interrupted = true;
      break;
    }
    step(m, s, w);
    if (flood) flood->after_step(s.p, s.time);
    if (carpet) {
      Stopwatch cw;
      carpet->update(s.p, static_cast<float>(s.last_taken));
      carpet_ms += cw.ms();
    }
    if (renderer && s.time >= next_render - 1e-9) {
      render_frame();
      while (next_render <= s.time + 1e-9) next_render += m.output.frame_interval;
    }
    if (s.time >= next_frame - 1e-9) {
      write_frame();
      while (next_frame <= s.time + 1e-9) next_frame += m.output.interval;
    }
    if (tty && wall.ms() - last_draw > 100) {
      last_draw = wall.ms();
      const double frac = by_steps ? double(s.steps) / std::max<int64_t>(o.steps, 1)
                                   : s.time / std::max(duration, 1e-12);
      const double sps = s.steps / std::max(wall.ms() * 1e-3, 1e-9);
      draw_progress(frac, s, sps, frac > 0 ? wall.ms() * 1e-3 * (1 - frac) / frac : 0);
    }
  }
  const double wall_s = wall.ms() * 1e-3;
  if (tty) {
    draw_progress(1.0, s, s.steps / std::max(wall_s, 1e-9), 0);
    std::fprintf(stderr, "\n");
  }
  if (frames.empty() || frames.back().first != s.time || (carpet && carpet_frames == 0)) write_frame();

  if (renderer) {
    // A last frame of the final state; the frames become the video.
    render_frame();
    const std::string poster = m.name + ".png", video = m.name + ".mp4";
    write_png_rgb((fs::path(o.out_dir) / poster).string(), renderer->width(), renderer->height(),
                  poster_image.data());
    encode_video((fs::path(o.out_dir) / "frames").string(), m.output.fps, (fs::path(o.out_dir) / video).string());
    r.rendered = true;
    r.frames = frame_count;
    r.render_ms = render_ms;
    r.poster = poster;
    r.video = video;
    r.gl_renderer = renderer->renderer();
  }
  if (flood) {
    flood->finish(s.p, s.time);
    r.flood = true;
    r.flood_report = files ? flood->write(o.out_dir) : flood->report();
    r.reservoir_volume_m3 = s.reservoir_volume;
    r.reservoir_geometric_m3 = s.reservoir_geometric_volume;
    for (size_t k = 0; k < m.hydrographs.size(); ++k)
      r.hydrograph_volumes.push_back(
          {m.hydrographs[k].name, {m.hydrographs[k].volume(0, s.time), s.hydrographs[k].volume}});
    for (const DamSettings& d : m.dams)
      if (d.breach) r.breaches.push_back({d.name, d.breach_time});
  }
  r.scene = m.name;
  r.seed = m.seed;
  r.threads = thread_count();
  r.steps = s.steps;
  r.sim_time_s = s.time;
  r.dt_s = m.integrator.scheme == Integrator::rk32 ? (s.steps ? s.time / s.steps : s.dt) : s.dt;
  r.wall_s = wall_s;
  r.steps_per_s = s.steps / std::max(wall_s, 1e-9);
  r.counters = s.counters;
  r.alive = s.p.size();
  r.diag = diagnose(m, s);
  r.timing_ms = s.timing_ms;
  r.peak_rss_mb = peak_rss_mb();
  r.integrator = integrator_name(m.integrator.scheme);
  r.carpet = want_carpet;
  r.carpet_spacing_m = spacing;
  r.carpet_ms = carpet_ms;
  r.carpet_frames = carpet_frames;
  r.carpet_quads = carpet_quads;
  if (files) {
    if (!frames.empty())
      write_atomic((fs::path(o.out_dir) / "particles.pvd").string(), [&](std::ostream& out) {
        out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n";
        for (const auto& [t, f] : frames)
          out << "    <DataSet timestep=\"" << t << "\" part=\"0\" file=\"" << f << "\"/>\n";
        out << "  </Collection>\n</VTKFile>\n";
      });
    write_atomic((fs::path(o.out_dir) / "summary.json").string(),
                 [&](std::ostream& out) { out << summary_json(r) << "\n"; });
  }
  if (final_state) *final_state = std::move(s);
  return r;
}

std::string summary_json(const RunSummary& s) {
  nlohmann::ordered_json j;
  j["version"] = RIVULET_VERSION;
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
  nlohmann::ordered_json t;
  for (size_t k = 0; k < s.timing_ms.size(); ++k) t[stage_name(static_cast<Stage>(k))] = s.timing_ms[k];
  j["timing_ms"] = t;
  j["peak_rss_mb"] = s.peak_rss_mb;
  j["integrator"] = s.integrator;
  j["interrupted"] = s.interrupted;
  j["terrain_tests"] = {{"run", s.counters.terrain_tests}, {"skipped_frozen", s.counters.terrain_skipped}, {"in_cell", s.counters.terrain_in_cell}};
  j["cfl_warning_steps"] = s.counters.cfl_warnings;
  j["rejected_steps"] = s.counters.rejected_steps;
  j["neighbor_list_rebuilds"] = s.counters.list_rebuilds;
  j["kinetic_energy_j"] = s.diag.kinetic_energy;
  if (s.rendered)
    j["render"] = {{"frames", s.frames},
                   {"video", s.video},
                   {"poster", s.poster},
                   {"ms_per_frame", s.frames ? s.render_ms / s.frames : 0.0},
                   {"renderer", s.gl_renderer}};
  if (s.carpet)
    j["carpet"] = {{"spacing_m", s.carpet_spacing_m},
                   {"frames", s.carpet_frames},
                   {"quads_last_frame", s.carpet_quads},
                   {"ms_per_step", s.steps ? s.carpet_ms / s.steps : 0.0}};
  if (s.flood) {
    const FloodReport& f = s.flood_report;
    auto num_or_null = [](double v) { return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(); };
    nlohmann::ordered_json places = nlohmann::ordered_json::array();
    for (const PlaceAnswer& a : f.places) {
      nlohmann::ordered_json p;
      p["name"] = a.name;
      p["kind"] = a.kind == PlaceKind::point ? "point" : a.kind == PlaceKind::line ? "line" : "polygon";
      p["reached"] = a.reached;
      p["first_arrival_s"] = num_or_null(a.first_arrival_s);
      p["max_depth_m"] = a.max_depth_m;
      p["wet_fraction"] = a.wet_fraction;
      if (a.kind == PlaceKind::line) p["length_m"] = a.size;
      if (a.kind == PlaceKind::polygon) p["area_m2"] = a.size;
      places.push_back(p);
    }
    nlohmann::ordered_json fl;
    fl["threshold_m"] = f.threshold_m;
    fl["samples"] = f.samples;
    fl["places"] = places;
    fl["volume_m3"] = {{"particles", f.particle_volume_m3},
                       {"grid", f.grid_volume_m3},
                       {"max_relative_difference", f.max_grid_volume_error},
                       {"reservoirs", s.reservoir_volume_m3},
                       {"reservoirs_geometric", s.reservoir_geometric_m3}};
    nlohmann::ordered_json hy = nlohmann::ordered_json::array();
    for (const auto& [name, v] : s.hydrograph_volumes)
      hy.push_back({{"name", name}, {"table_m3", v[0]}, {"delivered_m3", v[1]}});
    fl["hydrographs"] = hy;
    fl["outflow_m3"] = {{"west", s.counters.outflow_volume[0]},
                        {"east", s.counters.outflow_volume[1]},
                        {"south", s.counters.outflow_volume[2]},
                        {"north", s.counters.outflow_volume[3]}};
    nlohmann::ordered_json br = nlohmann::ordered_json::array();
    for (const auto& [name, t] : s.breaches) br.push_back({{"dam", name}, {"time_s", t}});
    fl["breaches"] = br;
    fl["dam_contacts"] = s.counters.dam_contacts;
    fl["max_wet_area_m2"] = f.max_wet_area_m2;
    fl["ever_wet_area_m2"] = f.ever_wet_area_m2;
    fl["gauges"] = f.gauges.size();
    fl["files"] = f.files;
    j["flood"] = fl;
  }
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
  std::snprintf(b, sizeof b, "  %-*s  %-7s  %-7s  %12s  %11s  %9s\n", static_cast<int>(w), "place", "kind", "reached",
                "first wet (s)", "max depth (m)", "wet share");
  out += b;
  for (const PlaceAnswer& a : f.places) {
    char t[32] = "-";
    if (a.reached) std::snprintf(t, sizeof t, "%.1f", a.first_arrival_s);
    std::snprintf(b, sizeof b, "  %-*s  %-7s  %-7s  %12s  %13.3f  %8.0f%%\n", static_cast<int>(w), a.name.c_str(),
                  a.kind == PlaceKind::point ? "point" : a.kind == PlaceKind::line ? "line" : "polygon",
                  a.reached ? "yes" : "no", t, a.max_depth_m, 100 * a.wet_fraction);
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
