#include "bench_carpet.h"

#include <cstdio>
#include <memory>
#include <sstream>
#include <thread>

#include "bench_common.h"
#include "rivulet/carpet.h"
#include "rivulet/marching_cubes.h"
#include "rivulet/rivulet.h"
#include "rivulet/splat_carpet.h"
#include "rivulet/synthetic.h"

namespace {

using namespace rivulet;

void print_header() {
  std::printf("%-10s %9s %8s %9s %8s %11s %10s %9s %8s %9s %9s %12s %12s %9s %9s %8s %9s %10s %9s %10s %12s %9s %8s %4s\n",
              "scene", "particles",
              "spacing", "vertices", "quads", "carpet ms", "builds/s", "step ms", "share", "carpet cov", "splat cov",
              "splat cpu/s", "splat gl/s", "mc ms", "mc tris", "mc cov", "mc/carpet", "carpet err", "mc err", "update ms", "traverse ms", "upd share",
              "active", "leaf");
}

constexpr const char* kCsvHeader =
    "scene,particles,spacing_m,vertices,quads,carpet_ms,builds_per_s,step_ms,carpet_share,carpet_coverage,"
    "splat_coverage,threads,cpu,splat_cpu_builds_per_s,splat_gl_builds_per_s,gl_renderer,mc_ms,mc_triangles,"
    "mc_coverage,carpet_triangles,carpet_height_error_m,carpet_missed,mc_height_error_m,mc_missed,"
    "update_ms,traverse_ms,update_share,active_vertices,leaf\n";

// A warmed-up scene with its carpets, and the times measured on it (ms, one entry per
// chunk of steps, or per build for the splat carpets).
struct SceneBench {
  std::string name;
  Model m;
  State s;
  Workspace w;
  CarpetSettings cs;
  std::unique_ptr<Carpet> carpet;
  std::vector<uint32_t> quads;
  float dt = 0;
  int chunk = 1;
  // The splat carpet on the CPU and in GL (llvmpipe without a GPU), where its
  // whole-domain height image stays small enough.
  std::unique_ptr<SplatCarpet> splat_cpu;
  std::unique_ptr<GlCarpet> splat_gl;
  std::vector<float> readback;
  std::vector<double> carpet_ms, update_ms, traverse_ms, step_ms, splat_cpu_ms, splat_gl_ms;
};

// Warms the scene up and builds its carpets: the carpet the scene's run builds (its
// spacing, by default twice the largest radius, the paper's bin of edge 2r, and its
// leaves), but at most 2048 quads a side; --spacing overrides the spacing.
void set_up(SceneBench& b, const BenchCarpetOptions& o, bool gl_ok) {
  bench::warm_scene(b.name, b.m, b.s, b.w);
  const Model& m = b.m;
  b.cs = carpet_settings(m);
  const double extent = std::max(m.terrain.x1() - m.terrain.x0(), m.terrain.y1() - m.terrain.y0());
  b.cs.spacing = static_cast<float>(o.spacing > 0 ? o.spacing : std::max<double>(b.cs.spacing, extent / 2040.0));
  b.carpet = std::make_unique<Carpet>(m.terrain, b.cs);
  b.dt = static_cast<float>(m.integrator.dt);
  b.carpet->update(b.s.p, b.dt);  // warm: the carpet reaches the water
  const bool splat_fits = extent / b.cs.spacing < 2048;
  if (splat_fits) b.splat_cpu = std::make_unique<SplatCarpet>(m.terrain, b.cs);
  if (splat_fits && gl_ok) b.splat_gl = std::make_unique<GlCarpet>(m.terrain, b.cs);
  b.chunk = std::max(1, o.steps / o.repeats);
}

// The repeats of a chunk of steps, each followed by the carpet's update and traversal.
void time_carpet(SceneBench& b, int repeats) {
  const int chunk = b.chunk;
  for (int r = 0; r < repeats; ++r) {
    double cm = 0, um = 0, sm = 0;
    for (int k = 0; k < chunk; ++k) {
      Stopwatch a;
      step(b.m, b.s, b.w);
      sm += a.ms();
      Stopwatch c;
      b.carpet->update(b.s.p, b.dt);
      const double u = c.ms();
      b.carpet->traverse(b.quads);
      cm += c.ms();
      um += u;
    }
    b.carpet_ms.push_back(cm / chunk);
    b.update_ms.push_back(um / chunk);
    b.traverse_ms.push_back((cm - um) / chunk);
    b.step_ms.push_back(sm / chunk);
  }
}

// The splat carpets, on as many further steps, timed in a loop of their own: a run
// builds one carpet, and the other two would leave the step and the quadtree carpet a
// colder cache (and llvmpipe's threads) than a run has. The quadtree carpet follows,
// untimed, so that all three meet the final particles.
void time_splats(SceneBench& b, int repeats) {
  if (!b.splat_cpu && !b.splat_gl) return;
  for (int r = 0; r < repeats * b.chunk; ++r) {
    step(b.m, b.s, b.w);
    b.carpet->update(b.s.p, b.dt);
    b.carpet->traverse(b.quads);
    if (b.splat_cpu) {
      Stopwatch c;
      b.splat_cpu->update(b.s.p, b.dt);
      b.splat_cpu_ms.push_back(c.ms());
    }
    if (b.splat_gl) {  // timed to the heights read back, so the GPU work is finished
      Stopwatch g;
      b.splat_gl->update(b.s.p, b.dt);
      b.splat_gl->read_heights(b.readback);
      b.splat_gl_ms.push_back(g.ms());
    }
  }
}

// Marching cubes at the carpet's resolution on the final particles: its median time
// over the repeats (ms) and its mesh.
double time_marching_cubes(const SceneBench& b, int repeats, TriangleMesh& mesh) {
  MarchingCubesSettings mcs;
  mcs.cell = b.cs.spacing;
  std::vector<double> mc_ms;
  for (int r = 0; r < repeats; ++r) {
    Stopwatch a;
    mesh = marching_cubes(b.s.p, mcs);
    mc_ms.push_back(a.ms());
  }
  return bench::median(mc_ms);
}

// The scene's row of the table and of the CSV: the medians, and marching cubes against
// the carpet built from the same particles.
void report(const SceneBench& b, double mcmed, const TriangleMesh& mesh, int threads, std::ostringstream& csv) {
  const State& s = b.s;
  const Model& m = b.m;
  const CarpetSettings& cs = b.cs;
  const Carpet& carpet = *b.carpet;
  const std::string& name = b.name;
  const std::vector<uint32_t>& quads = b.quads;
  const Coverage mcc = mesh_coverage(mesh, m.terrain, s.p, cs.spacing, 0.25f * cs.spacing);
  const HeightError cerr = carpet_height_error(carpet, s.p, cs.spacing);
  const HeightError merr = mesh_height_error(mesh, s.p, cs.spacing);
  const double scpu = b.splat_cpu_ms.empty() ? 0.0 : 1000.0 / bench::median(b.splat_cpu_ms);
  const double sgl = b.splat_gl_ms.empty() ? 0.0 : 1000.0 / bench::median(b.splat_gl_ms);
  const double cmed = bench::median(b.carpet_ms), smed = bench::median(b.step_ms);
  const Coverage cc = carpet_coverage(carpet, m.terrain, s.p, cs.spacing, 0.25f * cs.spacing);
  const Coverage sc = splat_coverage(m.terrain, s.p, cs.spacing, 0.25f * cs.spacing);
  const size_t verts = static_cast<size_t>(carpet.vertices_x()) * carpet.vertices_x();
  const double umed = bench::median(b.update_ms), tmed = bench::median(b.traverse_ms);
  std::printf("%-10s %9zu %8.2f %9zu %8zu %11.3f %10.0f %9.3f %7.1f%% %9.3f %9.3f %12.0f %12.1f %9.2f %9zu %8.3f %8.1fx %10.3f %9.3f "
              "%10.3f %12.3f %8.1f%% %8zu %4d\n",
              name.c_str(), s.p.size(), cs.spacing, verts, quads.size(), cmed, 1000.0 / cmed, smed,
              100.0 * cmed / smed, cc.fraction(), sc.fraction(), scpu, sgl, mcmed, mesh.triangles(), mcc.fraction(),
              mcmed / cmed, cerr.mean_abs, merr.mean_abs, umed, tmed, 100.0 * umed / smed, carpet.active_vertices(), cs.leaf);
  std::fflush(stdout);
  csv << name << ',' << s.p.size() << ',' << cs.spacing << ',' << verts << ',' << quads.size() << ',' << cmed << ','
      << 1000.0 / cmed << ',' << smed << ',' << cmed / smed << ',' << cc.fraction() << ',' << sc.fraction() << ','
      << threads << ",\"" << bench::cpu_model() << "\"," << scpu << ',' << sgl << ",\""
      << (b.splat_gl ? b.splat_gl->renderer() : std::string()) << "\"," << mcmed << ',' << mesh.triangles() << ','
      << mcc.fraction() << ',' << 2 * quads.size() << ',' << cerr.mean_abs << ',' << double(cerr.missed) / std::max<size_t>(cerr.points, 1)
      << ',' << merr.mean_abs << ',' << double(merr.missed) / std::max<size_t>(merr.points, 1) << ',' << umed << ','
      << tmed << ',' << umed / smed << ',' << carpet.active_vertices() << ',' << cs.leaf << "\n";
}

}  // namespace

int bench_carpet(const BenchCarpetOptions& o) {
  if (o.steps < 1 || o.repeats < 1) throw UserError("bench carpet", "expected --steps and --repeats >= 1");
  if (o.spacing < 0) throw UserError("--spacing", "expected a carpet spacing >= 0 (m)");
  const int threads = thread_count();
  std::printf("machine: %s, %u hardware threads; simulation and carpet on %d thread(s)\n",
              bench::cpu_model().c_str(), std::thread::hardware_concurrency(), threads);
  std::string why;
  const bool gl_ok = gl_carpet_available(&why);
  if (!gl_ok) std::printf("GL splat carpet not measured: %s\n", why.c_str());
  print_header();
  std::ostringstream csv;
  csv << kCsvHeader;
  for (const std::string& name : o.scenes) {
    SceneBench b;
    b.name = name;
    set_up(b, o, gl_ok);
    time_carpet(b, o.repeats);
    time_splats(b, o.repeats);
    TriangleMesh mesh;
    const double mcmed = time_marching_cubes(b, o.repeats, mesh);
    report(b, mcmed, mesh, threads, csv);
  }
  if (!o.csv.empty()) write_atomic(o.csv, [&](std::ostream& out) { out << csv.str(); });
  return 0;
}
