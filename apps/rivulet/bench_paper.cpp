#include "bench_paper.h"

#include <cstdio>
#include <sstream>
#include <thread>

#include "bench_common.h"
#include "rivulet/carpet.h"
#include "rivulet/io.h"
#include "rivulet/render.h"

namespace {

// The paper's frame rates with every particle released (Figures 11, 12, 13; an Athlon64
// 2.2 GHz with a GeForce 6800 GT, GPU carpet).
double paper_fps(const std::string& full_name) {
  const std::string scene = full_name.substr(0, full_name.find('@'));  // NAME@MODEL
  if (scene == "cascade") return 68.0;
  if (scene == "canyon") return 26.0;
  if (scene == "flood") return 12.7;
  return 0;
}

}  // namespace

int bench_paper(const BenchPaperOptions& o) {
  using namespace rivulet;
  if (o.frames < o.repeats || o.repeats < 1)
    throw UserError("bench paper", "expected --steps (frames) >= --repeats >= 1");
  std::printf("machine: %s, %u hardware threads; simulation on %d thread(s); frame = step + carpet + "
              "rendered image (no file written)\n",
              bench::cpu_model().c_str(), std::thread::hardware_concurrency(), thread_count());
  std::printf("%-8s %9s %7s %9s %9s %9s %9s %9s %9s %8s\n", "scene", "particles", "size", "step_ms", "carpet_ms",
              "render_ms", "frame_ms", "fps", "paper_fps", "ratio");
  std::ostringstream csv;
  csv << "scene,particles,width,height,step_ms,carpet_ms,render_ms,frame_ms,fps,paper_fps,ratio,renderer\n";
  for (const std::string& name : o.scenes) {
    Model m;
    State s;
    Workspace w;
    bench::warm_scene(name, m, s, w);
    // A breach is timed while its water runs: warm up to the end of the breach.
    for (const DamSettings& d : m.dams)
      if (d.breach)
        while (s.time < std::min(d.breach_time + std::max(d.breach_duration, 10.0), m.duration)) step(m, s, w);
    const RenderSettings rs = render_settings(m.output);
    Renderer renderer(m.terrain, rs);
    const CarpetSettings cs = carpet_settings(m);
    Carpet carpet(m.terrain, cs);
    // The carpet starts from the warmed state, as it would have grown with it.
    for (int k = 0; k < 20; ++k) carpet.update(s.p, static_cast<float>(s.dt));
    std::vector<uint8_t> image;
    std::vector<double> fps, st, ct, rt;
    const int chunk = o.frames / o.repeats;
    for (int rep = 0; rep < o.repeats; ++rep) {
      double step_ms = 0, carpet_ms = 0, render_ms = 0;
      Stopwatch all;
      for (int f = 0; f < chunk; ++f) {
        Stopwatch a;
        step(m, s, w);
        step_ms += a.ms();
        Stopwatch b;
        carpet.update(s.p, static_cast<float>(s.last_taken));
        carpet_ms += b.ms();
        Stopwatch c;
        if (!m.dams.empty()) renderer.set_walls(m.dams, s.time);
        renderer.draw(&carpet, s.p, image, static_cast<float>(s.time));
        render_ms += c.ms();
      }
      fps.push_back(chunk / (all.ms() * 1e-3));
      st.push_back(step_ms / chunk);
      ct.push_back(carpet_ms / chunk);
      rt.push_back(render_ms / chunk);
    }
    const double f = bench::median(fps), sm = bench::median(st), cm = bench::median(ct), rm = bench::median(rt);
    const double paper = paper_fps(name);
    const std::string size = std::to_string(rs.width) + "x" + std::to_string(rs.height);
    std::printf("%-8s %9zu %7s %9.2f %9.2f %9.2f %9.2f %9.1f %9s %7s\n", name.c_str(), s.p.size(), size.c_str(), sm, cm,
                rm, 1000.0 / f, f, paper > 0 ? std::to_string(paper).substr(0, 4).c_str() : "-",
                paper > 0 ? (std::to_string(f / paper).substr(0, 4) + "x").c_str() : "-");
    csv << name << ',' << s.p.size() << ',' << rs.width << ',' << rs.height << ',' << sm << ',' << cm << ',' << rm << ','
        << 1000.0 / f << ',' << f << ',' << paper << ',' << (paper > 0 ? f / paper : 0) << ",\"" << renderer.renderer()
        << "\"\n";
  }
  if (!o.csv.empty()) write_atomic(o.csv, [&](std::ostream& out) { out << csv.str(); });
  return 0;
}
