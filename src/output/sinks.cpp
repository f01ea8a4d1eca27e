#include "rivulet/sinks.h"

#include <cstdio>
#include <filesystem>

#include "rivulet/carpet.h"
#include "rivulet/carpet_mesh.h"
#include "rivulet/flood.h"
#include "rivulet/io.h"
#include "rivulet/plot.h"
#include "rivulet/render.h"

namespace rivulet {

namespace {

namespace fs = std::filesystem;

// Makes dir/sub; a failure names the output directory.
void make_dir(const std::string& dir, const char* sub, const char* what) {
  std::error_code ec;
  fs::create_directories(fs::path(dir) / sub, ec);
  if (ec) throw UserError(dir, std::string("cannot create the ") + what + ": " + ec.message());
}

std::string numbered(long long k, const char* suffix) {
  char name[40];
  std::snprintf(name, sizeof name, "%06lld%s", k, suffix);
  return name;
}

// The flood answers (flood.enabled): depth sampled over the run, the places' answers,
// rasters and the depth map at the end.
class FloodSink final : public OutputSink {
 public:
  FloodSink(const Model& m, double duration) : rec_(m, duration) {}
  const char* name() const override { return "flood"; }
  const char* writes() const override {
    return "flood/{max_depth,arrival_time,max_depth_time,wet_duration,max_speed}.{tif,png}, flood/map.png";
  }
  const FloodRecorder& recorder() const { return rec_; }
  void save(ArchiveWriter& a) const override { rec_.save(a); }
  void load(ArchiveReader& a) override { rec_.load(a); }
  void begin(const SinkContext& c) override { rec_.sample(c.s.p, c.s.time); }  // the reservoirs at rest
  void after_step(const SinkContext& c) override { rec_.after_step(c.s.p, c.s.time); }
  void end(const SinkContext& c, RunSummary& r) override {
    const Model& m = c.m;
    const State& s = c.s;
    rec_.finish(s.p, s.time);
    r.flood = true;
    r.flood_report = rec_.report();
    if (c.files()) rec_.write_rasters(c.dir, r.flood_report);
    r.reservoir_volume_m3 = s.reservoir_volume;
    r.reservoir_geometric_m3 = s.reservoir_geometric_volume;
    for (size_t k = 0; k < m.hydrographs.size(); ++k)
      r.hydrograph_volumes.push_back(
          {m.hydrographs[k].name, {m.hydrographs[k].volume(0, s.time), s.hydrographs[k].volume}});
    for (const DamSettings& d : m.dams)
      if (d.breach) r.breaches.push_back({d.name, d.breach_time});
  }

 private:
  FloodRecorder rec_;
};

// The gauges of the flood (its point places): depth, level and speed over time, as
// a table and a plot, from the flood sink's samples.
class GaugeSink final : public OutputSink {
 public:
  explicit GaugeSink(const FloodSink& flood) : flood_(flood) {}
  const char* name() const override { return "gauges"; }
  const char* writes() const override { return "flood/gauges.csv, flood/gauges.png (point places)"; }
  void end(const SinkContext& c, RunSummary& r) override { flood_.recorder().write_gauges(c.dir, r.flood_report); }

 private:
  const FloodSink& flood_;
};

// The discharge through the [[gauges]] lines and the volume balance over time
// (DischargeRecorder): flood/discharge.{csv,png}, flood/volume_balance.{csv,png}.
class DischargeSink final : public OutputSink {
 public:
  DischargeSink(const Model& m, double duration) : rec_(m, duration) {}
  const char* name() const override { return "discharge"; }
  const char* writes() const override {
    return "flood/volume_balance.{csv,png}, flood/discharge.{csv,png} ([[gauges]])";
  }
  void save(ArchiveWriter& a) const override { rec_.save(a); }
  void load(ArchiveReader& a) override { rec_.load(a); }
  void begin(const SinkContext& c) override { rec_.after_step(c.s); }
  void after_step(const SinkContext& c) override { rec_.after_step(c.s); }
  void end(const SinkContext& c, RunSummary& r) override {
    rec_.finish(c.s);
    if (c.files()) rec_.write(c.dir, r.flood_report.files);
  }
  const DischargeRecorder& recorder() const { return rec_; }

 private:
  DischargeRecorder rec_;
};

// The flood's vector layers (FloodRecorder::write_vectors), after the flood and the
// discharge sinks have finished: flood/flood.gpkg and its GeoJSON.
class VectorSink final : public OutputSink {
 public:
  VectorSink(const FloodSink& flood, const DischargeSink& discharge) : flood_(flood), discharge_(discharge) {}
  const char* name() const override { return "vectors"; }
  const char* writes() const override {
    return "flood/flood.gpkg, flood/{max_extent,places}.geojson, flood/discharge_gauges.geojson ([[gauges]])";
  }
  void end(const SinkContext& c, RunSummary& r) override {
    if (c.files()) flood_.recorder().write_vectors(c.dir, c.s.time, r.flood_report, &discharge_.recorder());
  }

 private:
  const FloodSink& flood_;
  const DischargeSink& discharge_;
};

// The carpet, built after every step (it falls and is pushed incrementally) and, with
// output.carpet, written at each frame as carpet/NNNNNN.{ply,obj,vtp,glb}.
class CarpetSink final : public OutputSink {
 public:
  explicit CarpetSink(const Model& m) : settings_(carpet_settings(m)), carpet_(m.terrain, settings_) {}
  const char* name() const override { return "carpet"; }
  const char* writes() const override { return "carpet/NNNNNN.{ply,obj,vtp,glb} (output.carpet)"; }
  const Carpet& carpet() const { return carpet_; }
  void save(ArchiveWriter& a) const override {
    carpet_.save(a);
    a.pod(ms_), a.pod(frames_), a.pod(last_step_), a.pod(last_quads_);
  }
  void load(ArchiveReader& a) override {
    carpet_.load(a);
    a.pod(ms_), a.pod(frames_), a.pod(last_step_), a.pod(last_quads_);
  }
  void begin(const SinkContext& c) override {
    if (writing(c)) make_dir(c.dir, "carpet", "carpet directory");
  }
  void after_step(const SinkContext& c) override {
    Stopwatch cw;
    carpet_.update(c.s.p, static_cast<float>(c.s.last_taken));
    ms_ += cw.ms();
  }
  void on_frame(const SinkContext& c) override {
    if (!writing(c)) return;
    carpet_.traverse(quads_);
    last_quads_ = quads_.size();
    const std::string stem = numbered(static_cast<long long>(c.s.steps), ".");
    for (const std::string& f : c.m.output.carpet)
      write_carpet_mesh((fs::path(c.dir) / "carpet" / (stem + f)).string(), carpet_, quads_, &c.m.terrain,
                          c.m.output.vtk_binary);
    ++frames_;
    last_step_ = c.s.steps;
  }
  void end(const SinkContext& c, RunSummary& r) override {
    if (frames_ == 0 || last_step_ != c.s.steps) on_frame(c);  // the final state
    r.carpet = true;
    r.carpet_spacing_m = settings_.spacing;
    r.carpet_ms = ms_;
    r.carpet_frames = frames_;
    r.carpet_quads = last_quads_;
  }

 private:
  static bool writing(const SinkContext& c) { return c.files() && !c.m.output.carpet.empty(); }
  CarpetSettings settings_;
  Carpet carpet_;
  std::vector<uint32_t> quads_;
  double ms_ = 0;
  int64_t frames_ = 0, last_step_ = -1;
  uint64_t last_quads_ = 0;
};

// Rendered frames (frames/NNNNNN.png every output.frame_interval), the poster (the
// frame with the most water drawn) and the video of the frames. The renderer is made
// and ffmpeg found first, so that a run without EGL or ffmpeg stops before it writes
// anything.
class FrameSink final : public OutputSink {
 public:
  FrameSink(const Model& m, const CarpetSink* carpet)
      : renderer_(m.terrain, render_settings(m.output)), ffmpeg_(require_ffmpeg()), carpet_(carpet) {
    renderer_.set_places(m.places);
  }
  const char* name() const override { return "frames"; }
  const char* writes() const override {
    return "frames/NNNNNN.png, NAME.png (poster), NAME.mp4, frames/mask_NNNNNN.png (render.water_mask)";
  }
  void begin(const SinkContext& c) override { make_dir(c.dir, "frames", "frames directory"); }
  void save(ArchiveWriter& a) const override {
    a.pod(frames_), a.pod(next_), a.pod(ms_), a.pod(poster_quads_), a.vec(poster_image_);
    a.pod(poster_sprites_), a.pod(poster_mask_);
  }
  void load(ArchiveReader& a) override {
    a.pod(frames_), a.pod(next_), a.pod(ms_), a.pod(poster_quads_), a.vec(poster_image_);
    a.pod(poster_sprites_), a.pod(poster_mask_);
  }
  void after_step(const SinkContext& c) override {
    if (c.s.time < next_ - 1e-9) return;
    draw(c);
    next_ = next_due(next_, c.m.output.frame_interval, c.s.time);
  }
  void end(const SinkContext& c, RunSummary& r) override {
    draw(c);  // the final state; the frames become the video
    const std::string poster = c.m.name + ".png", video = c.m.name + ".mp4";
    write_png_rgb((fs::path(c.dir) / poster).string(), renderer_.width(), renderer_.height(), poster_image_.data());
    r.rendered = true;
    r.frames = frames_;
    r.render_ms = ms_;
    r.poster = poster;
    r.gl_renderer = renderer_.renderer();
    r.poster_sprites = poster_sprites_;
    r.water_mask = c.m.output.water_mask;
    r.poster_mask = poster_mask_;
    // An interrupted run keeps its frames but is not held up by their encoding.
    if (c.stopping()) return;
    if (encode_video(ffmpeg_, (fs::path(c.dir) / "frames").string(), c.m.output.fps,
                     (fs::path(c.dir) / video).string(), c.stop))
      r.video = video;
  }

 private:
  void draw(const SinkContext& c) {
    Stopwatch rw;
    if (!c.m.dams.empty()) renderer_.set_walls(c.m.dams, c.s.time);
    const bool masked = c.m.output.water_mask;
    renderer_.draw(carpet_ ? &carpet_->carpet() : nullptr, c.s.p, image_, static_cast<float>(c.s.time),
                   masked ? &mask_ : nullptr);
    MaskStats figures;
    if (masked) {
      figures = mask_stats(mask_, renderer_.width(), renderer_.height());
      std::vector<uint8_t> grey(mask_.size() * 3);
      for (size_t k = 0; k < mask_.size(); ++k) grey[3 * k] = grey[3 * k + 1] = grey[3 * k + 2] = mask_[k];
      write_png_rgb((fs::path(c.dir) / "frames" / ("mask_" + numbered(frames_, ".png"))).string(), renderer_.width(),
                    renderer_.height(), grey.data());
    }
    // The poster is the frame with the most water drawn (the last, on a tie).
    if (poster_image_.empty() || renderer_.last_quads() >= poster_quads_) {
      poster_image_ = image_;
      poster_quads_ = renderer_.last_quads();
      poster_sprites_ = renderer_.last_sprites();
      poster_mask_ = figures;
    }
    // The frames are the video's input: written fast (zlib level 2), not small.
    write_png_rgb((fs::path(c.dir) / "frames" / numbered(frames_++, ".png")).string(), renderer_.width(),
                  renderer_.height(), image_.data(), 2);
    ms_ += rw.ms();
  }
  Renderer renderer_;
  std::string ffmpeg_;  ///< its path
  const CarpetSink* carpet_;
  std::vector<uint8_t> image_, poster_image_, mask_;
  size_t poster_quads_ = 0;
  uint64_t poster_sprites_ = 0;
  MaskStats poster_mask_;
  int64_t frames_ = 0;
  double ms_ = 0, next_ = 0;
};

// The particles: particles/NNNNNN.vtp at each frame and at the end, and
// particles.pvd, the time series for ParaView.
class ParticleSink final : public OutputSink {
 public:
  const char* name() const override { return "particles"; }
  const char* writes() const override { return "particles/NNNNNN.vtp, particles.pvd"; }
  void begin(const SinkContext& c) override { make_dir(c.dir, "particles", "output directory"); }
  void save(ArchiveWriter& a) const override {
    a.pod<uint64_t>(frames_.size());
    for (const auto& [t, f] : frames_) a.pod(t), a.str(f);
  }
  void load(ArchiveReader& a) override {
    frames_.clear();
    for (uint64_t k = 0, n = a.get<uint64_t>(); k < n; ++k) {  // a damaged count fails at the bytes' end
      const double t = a.get<double>();
      frames_.emplace_back(t, a.str());
    }
  }
  // The index is rewritten (atomically) after every file, so that a run stopped
  // any way, SIGKILL included, leaves one that lists the files written (all but the
  // last, when the kill falls between that file and its index).
  void on_frame(const SinkContext& c) override {
    const std::string name = numbered(static_cast<long long>(c.s.steps), ".vtp");
    write_vtp((fs::path(c.dir) / "particles" / name).string(), c.s.p, &c.m.terrain, c.m.output.vtk_binary);
    frames_.emplace_back(c.s.time, "particles/" + name);
    write_index(c);
  }
  void end(const SinkContext& c, RunSummary&) override {
    if (frames_.empty() || frames_.back().first != c.s.time) on_frame(c);
  }

 private:
  void write_index(const SinkContext& c) const {
    write_atomic((fs::path(c.dir) / "particles.pvd").string(), [&](std::ostream& out) {
      out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n";
      for (const auto& [t, f] : frames_) out << "    <DataSet timestep=\"" << t << "\" part=\"0\" file=\"" << f << "\"/>\n";
      out << "  </Collection>\n</VTKFile>\n";
    });
  }

  std::vector<std::pair<double, std::string>> frames_;  // (time, file)
};

// The terrain as simulated (crop, stride, height scale and nodata walls applied), at
// the start: terrain.tif on the input's grid and georeference (holes as nodata), and
// terrain.ply, a mesh of its samples in world metres (two triangles a cell), which
// lines up with the particle and carpet files in ParaView.
class TerrainSink final : public OutputSink {
 public:
  const char* name() const override { return "terrain"; }
  const char* writes() const override { return "terrain.tif, terrain.ply"; }
  void begin(const SinkContext& c) override {
    if (!c.files()) return;
    const Heightfield& t = c.m.terrain;
    std::vector<float> h = t.heights();
    for (float& v : h)
      if (v == t.hole_height()) v = NAN;
    const std::filesystem::path dir(c.dir);
    write_geotiff((dir / "terrain.tif").string(), t, h, -9999, "terrain height as simulated", "m");
    const int nx = t.nx(), ny = t.ny();
    write_atomic((dir / "terrain.ply").string(), [&](std::ostream& out) {
      out << "ply\nformat binary_little_endian 1.0\ncomment rivulet terrain, world metres\n" << ply_georef_comments(t)
          << "element vertex "
          << size_t(nx) * ny << "\nproperty float x\nproperty float y\nproperty float z\nelement face "
          << 2 * size_t(nx - 1) * (ny - 1) << "\nproperty list uchar uint vertex_indices\nend_header\n";
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          const float v[3] = {static_cast<float>(t.x0() + i * t.dx()), static_cast<float>(t.y0() + j * t.dy()),
                              t.at(i, j)};
          out.write(reinterpret_cast<const char*>(v), sizeof v);
        }
      for (int j = 0; j + 1 < ny; ++j)
        for (int i = 0; i + 1 < nx; ++i) {
          const uint32_t a = uint32_t(j * nx + i), b = a + 1, d = a + uint32_t(nx), e = d + 1;
          const uint8_t three = 3;
          const uint32_t f[2][3] = {{a, b, e}, {a, e, d}};  // counter-clockwise seen from above
          for (const auto& tri : f) {
            out.write(reinterpret_cast<const char*>(&three), 1);
            out.write(reinterpret_cast<const char*>(tri), sizeof tri);
          }
        }
    });
  }
};

// summary.json, last: every other sink has added its part.
class SummarySink final : public OutputSink {
 public:
  const char* name() const override { return "summary"; }
  const char* writes() const override { return "summary.json"; }
  void end(const SinkContext& c, RunSummary& r) override {
    write_atomic((fs::path(c.dir) / "summary.json").string(), [&](std::ostream& out) { out << summary_json(r) << "\n"; });
  }
};

}  // namespace

std::vector<std::unique_ptr<OutputSink>> make_sinks(const Model& m, const SinkOptions& o) {
  std::vector<std::unique_ptr<OutputSink>> sinks;
  if (o.files) sinks.push_back(std::make_unique<TerrainSink>());
  const bool frames = o.files && o.render && m.output.render;
  // The renderer first: without EGL the run stops here, before it writes anything.
  std::unique_ptr<OutputSink> frame_sink;
  std::unique_ptr<CarpetSink> carpet;
  if (!m.output.carpet.empty() || frames) carpet = std::make_unique<CarpetSink>(m);
  if (frames) frame_sink = std::make_unique<FrameSink>(m, carpet.get());
  if (m.flood.enabled) {
    auto flood = std::make_unique<FloodSink>(m, o.duration);
    const FloodSink& f = *flood;
    sinks.push_back(std::move(flood));
    if (o.files) sinks.push_back(std::make_unique<GaugeSink>(f));
    if (o.files) {
      auto discharge = std::make_unique<DischargeSink>(m, o.duration);
      const DischargeSink& d = *discharge;
      sinks.push_back(std::move(discharge));
      sinks.push_back(std::make_unique<VectorSink>(f, d));
    }
  }
  if (carpet) sinks.push_back(std::move(carpet));
  if (frame_sink) sinks.push_back(std::move(frame_sink));
  if (o.files && m.output.vtp) sinks.push_back(std::make_unique<ParticleSink>());
  if (o.files) sinks.push_back(std::make_unique<SummarySink>());
  return sinks;
}

}  // namespace rivulet
