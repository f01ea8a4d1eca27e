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

int bench_carpet(const BenchCarpetOptions& o) {
  using namespace rivulet;
  if (o.steps < 1 || o.repeats < 1) throw UserError("bench carpet", "expected --steps and --repeats >= 1");
  if (o.spacing < 0) throw UserError("--spacing", "expected a carpet spacing >= 0 (m)");
  const int threads = thread_count();
  std::printf("machine: %s, %u hardware threads; simulation and carpet on %d thread(s)\n",
              bench::cpu_model().c_str(), std::thread::hardware_concurrency(), threads);
  std::string why;
  const bool gl_ok = gl_carpet_available(&why);
  if (!gl_ok) std::printf("GL splat carpet not measured: %s\n", why.c_str());
  std::printf("%-10s %9s %8s %9s %8s %11s %10s %9s %8s %9s %9s %12s %12s %9s %9s %8s %9s %10s %9s %10s %12s %9s %8s %4s\n",
              "scene", "particles",
              "spacing", "vertices", "quads", "carpet ms", "builds/s", "step ms", "share", "carpet cov", "splat cov",
              "splat cpu/s", "splat gl/s", "mc ms", "mc tris", "mc cov", "mc/carpet", "carpet err", "mc err", "update ms", "traverse ms", "upd share",
              "active", "leaf");
  std::ostringstream csv;
  csv << "scene,particles,spacing_m,vertices,quads,carpet_ms,builds_per_s,step_ms,carpet_share,carpet_coverage,"
         "splat_coverage,threads,cpu,splat_cpu_builds_per_s,splat_gl_builds_per_s,gl_renderer,mc_ms,mc_triangles,"
         "mc_coverage,carpet_triangles,carpet_height_error_m,carpet_missed,mc_height_error_m,mc_missed,"
         "update_ms,traverse_ms,update_share,active_vertices,leaf\n";
  for (const std::string& name : o.scenes) {
    Model m;
    State s;
    Workspace w;
    bench::warm_scene(name, m, s, w);
    // The carpet the scene's run builds (its spacing, by default twice the largest
    // radius, the paper's bin of edge 2r, and its leaves), but at most 2048 quads a
    // side; --spacing overrides the spacing.
    CarpetSettings cs = carpet_settings(m);
    const double extent = std::max(m.terrain.x1() - m.terrain.x0(), m.terrain.y1() - m.terrain.y0());
    cs.spacing = static_cast<float>(o.spacing > 0 ? o.spacing : std::max<double>(cs.spacing, extent / 2040.0));
    Carpet carpet(m.terrain, cs);
    std::vector<uint32_t> quads;
    const float dt = static_cast<float>(m.integrator.dt);
    carpet.update(s.p, dt);  // warm: the carpet reaches the water
    // The splat carpet on the CPU and in GL (llvmpipe without a GPU), on the same
    // particles, where its whole-domain height image stays small enough.
    std::unique_ptr<SplatCarpet> splat_cpu;
    std::unique_ptr<GlCarpet> splat_gl;
    std::vector<float> readback;
    const bool splat_fits = extent / cs.spacing < 2048;
    if (splat_fits) splat_cpu = std::make_unique<SplatCarpet>(m.terrain, cs);
    if (splat_fits && gl_ok) splat_gl = std::make_unique<GlCarpet>(m.terrain, cs);
    std::vector<double> carpet_ms, update_ms, traverse_ms, step_ms, splat_cpu_ms, splat_gl_ms;
    const int chunk = std::max(1, o.steps / o.repeats);
    for (int r = 0; r < o.repeats; ++r) {
      double cm = 0, um = 0, sm = 0;
      for (int k = 0; k < chunk; ++k) {
        Stopwatch a;
        step(m, s, w);
        sm += a.ms();
        Stopwatch b;
        carpet.update(s.p, dt);
        const double u = b.ms();
        carpet.traverse(quads);
        cm += b.ms();
        um += u;
      }
      carpet_ms.push_back(cm / chunk);
      update_ms.push_back(um / chunk);
      traverse_ms.push_back((cm - um) / chunk);
      step_ms.push_back(sm / chunk);
    }
    // The splat carpets, on as many further steps, timed in a loop of their own: a run
    // builds one carpet, and the other two would leave the step and the quadtree
    // carpet a colder cache (and llvmpipe's threads) than a run has. The quadtree
    // carpet follows, untimed, so that all three meet the final particles.
    if (splat_cpu || splat_gl) {
      for (int r = 0; r < o.repeats * chunk; ++r) {
        step(m, s, w);
        carpet.update(s.p, dt);
        carpet.traverse(quads);
        if (splat_cpu) {
          Stopwatch c;
          splat_cpu->update(s.p, dt);
          splat_cpu_ms.push_back(c.ms());
        }
        if (splat_gl) {  // timed to the heights read back, so the GPU work is finished
          Stopwatch g;
          splat_gl->update(s.p, dt);
          splat_gl->read_heights(readback);
          splat_gl_ms.push_back(g.ms());
        }
      }
    }
    // Marching cubes at the carpet's resolution on the final particles (median of
    // the repeats), against the carpet built from the same particles.
    MarchingCubesSettings mcs;
    mcs.cell = cs.spacing;
    std::vector<double> mc_ms;
    TriangleMesh mesh;
    for (int r = 0; r < o.repeats; ++r) {
      Stopwatch a;
      mesh = marching_cubes(s.p, mcs);
      mc_ms.push_back(a.ms());
    }
    const double mcmed = bench::median(mc_ms);
    const Coverage mcc = mesh_coverage(mesh, m.terrain, s.p, cs.spacing, 0.25f * cs.spacing);
    const HeightError cerr = carpet_height_error(carpet, s.p, cs.spacing);
    const HeightError merr = mesh_height_error(mesh, s.p, cs.spacing);
    const double scpu = splat_cpu_ms.empty() ? 0.0 : 1000.0 / bench::median(splat_cpu_ms);
    const double sgl = splat_gl_ms.empty() ? 0.0 : 1000.0 / bench::median(splat_gl_ms);
    const double cmed = bench::median(carpet_ms), smed = bench::median(step_ms);
    const Coverage cc = carpet_coverage(carpet, m.terrain, s.p, cs.spacing, 0.25f * cs.spacing);
    const Coverage sc = splat_coverage(m.terrain, s.p, cs.spacing, 0.25f * cs.spacing);
    const size_t verts = static_cast<size_t>(carpet.vertices_x()) * carpet.vertices_x();
    const double umed = bench::median(update_ms), tmed = bench::median(traverse_ms);
    std::printf("%-10s %9zu %8.2f %9zu %8zu %11.3f %10.0f %9.3f %7.1f%% %9.3f %9.3f %12.0f %12.1f %9.2f %9zu %8.3f %8.1fx %10.3f %9.3f "
                "%10.3f %12.3f %8.1f%% %8zu %4d\n",
                name.c_str(), s.p.size(), cs.spacing, verts, quads.size(), cmed, 1000.0 / cmed, smed,
                100.0 * cmed / smed, cc.fraction(), sc.fraction(), scpu, sgl, mcmed, mesh.triangles(), mcc.fraction(),
                mcmed / cmed, cerr.mean_abs, merr.mean_abs, umed, tmed, 100.0 * umed / smed, carpet.active_vertices(), cs.leaf);
    std::fflush(stdout);
    csv << name << ',' << s.p.size() << ',' << cs.spacing << ',' << verts << ',' << quads.size() << ',' << cmed << ','
        << 1000.0 / cmed << ',' << smed << ',' << cmed / smed << ',' << cc.fraction() << ',' << sc.fraction() << ','
        << threads << ",\"" << bench::cpu_model() << "\"," << scpu << ',' << sgl << ",\""
        << (splat_gl ? splat_gl->renderer() : std::string()) << "\"," << mcmed << ',' << mesh.triangles() << ','
        << mcc.fraction() << ',' << 2 * quads.size() << ',' << cerr.mean_abs << ',' << double(cerr.missed) / std::max<size_t>(cerr.points, 1)
        << ',' << merr.mean_abs << ',' << double(merr.missed) / std::max<size_t>(merr.points, 1) << ',' << umed << ','
        << tmed << ',' << umed / smed << ',' << carpet.active_vertices() << ',' << cs.leaf << "\n";
  }
  if (!o.csv.empty()) write_atomic(o.csv, [&](std::ostream& out) { out << csv.str(); });
  return 0;
}
