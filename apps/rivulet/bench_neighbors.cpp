#include "bench_neighbors.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include "bench_common.h"
#include "rivulet/plot.h"
#include "rivulet/rivulet.h"
#include "rivulet/synthetic.h"

namespace {

using namespace rivulet;

struct PointSet {
  std::string layout;
  std::vector<float> x, y, z;
  float radius = 0;
  bool moves = true;  // displaced a little between repeats, as particles move
};

// Reads little-endian float32 x, y, z triples; every value must be finite.
PointSet read_points(const std::string& path, double radius) {
  if (!(radius > 0) || !std::isfinite(radius))
    throw UserError("--radius", "expected a cut-off radius > 0 (m) with --points");
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw UserError(path, "cannot open the point file");
  const std::streamoff bytes = in.tellg();
  if (bytes <= 0 || bytes % 12 != 0)
    throw UserError(path, "size " + std::to_string(bytes) +
                              " bytes is not a positive multiple of 12 (float32 x, y, z triples)");
  const size_t n = static_cast<size_t>(bytes / 12);
  if (n > 200000000) throw UserError(path, "more than 200 million points");
  std::vector<unsigned char> raw(static_cast<size_t>(bytes));
  in.seekg(0);
  if (!in.read(reinterpret_cast<char*>(raw.data()), bytes)) throw UserError(path, "read failed");
  PointSet ps;
  ps.layout = "points";
  ps.radius = static_cast<float>(radius);
  ps.moves = false;
  ps.x.resize(n);
  ps.y.resize(n);
  ps.z.resize(n);
  float* dst[3] = {ps.x.data(), ps.y.data(), ps.z.data()};
  for (size_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      const unsigned char* b = &raw[12 * i + 4 * a];
      const uint32_t u = uint32_t(b[0]) | (uint32_t(b[1]) << 8) | (uint32_t(b[2]) << 16) | (uint32_t(b[3]) << 24);
      float v;
      std::memcpy(&v, &u, 4);
      if (!std::isfinite(v))
        throw UserError(path, "point " + std::to_string(i) + " has a non-finite coordinate");
      dst[a][i] = v;
    }
  return ps;
}

struct Row {
  std::string layout, method;
  size_t n = 0;
  double median_ms = 0, min_ms = 0, neighbours = 0, recall = 1, bytes_per_point = 0;
};

}  // namespace

int bench_neighbors(const BenchNeighborsOptions& o) {
  // The searches of the family, and "octree-full": the paper's full octree, timed here
  // only (its size grows with the points' cube; it is measured where it fits).
  std::vector<NeighborMethod> methods;
  std::vector<bool> full;
  std::vector<std::string> names;
  for (const std::string& name : o.methods) {
    NeighborMethod m = NeighborMethod::octree;
    if (name != "octree-full" && !parse_neighbor_method(name, m))
      throw UserError("--methods", "unknown method '" + name + "' (expected " + neighbor_method_names() +
                                       ", \"octree-full\")");
    methods.push_back(m);
    full.push_back(name == "octree-full");
    names.push_back(name == "octree-full" ? name : std::string(neighbor_method_name(m)));
  }
  if (methods.empty()) throw UserError("--methods", "expected at least one method");
  if (o.repeats < 1 || o.repeats > 1000) throw UserError("--repeats", "expected 1 .. 1000");
  std::vector<SyntheticLayout> layouts;
  if (o.points.empty())
    for (const std::string& name : o.layouts) {
      if (name == "river") layouts.push_back(SyntheticLayout::river);
      else if (name == "dense") layouts.push_back(SyntheticLayout::dense);
      else throw UserError("--layouts", "unknown layout '" + name + "' (expected river, dense)");
    }
  for (long long n : o.sizes)
    if (n < 1 || n > 100000000) throw UserError("--sizes", "expected sizes in 1 .. 100000000");
  if (o.threads < 0 || o.threads > 4096) throw UserError("--threads", "expected 0 .. 4096");
  if (o.threads > 0) set_thread_count(o.threads);
  const int threads = thread_count();

  std::printf("machine: %s, %u hardware threads; %d thread(s)\n", bench::cpu_model().c_str(),
              std::thread::hardware_concurrency(), threads);
  std::printf("%-7s %9s %-11s %11s %11s %10s %7s %9s %10s\n", "layout", "points", "method", "median ms",
              "min ms", "neighbours", "recall", "B/point", "x octree");
  std::vector<Row> rows;
  auto measure = [&](const PointSet& ps) {
    const size_t n = ps.x.size();
    std::vector<NeighborScratch> scratch(methods.size());
    std::vector<FullOctree> trees(methods.size());
    std::vector<bool> too_large(methods.size(), false);
    std::vector<NeighborList> lists(methods.size());
    std::vector<std::vector<double>> ms(methods.size());
    std::vector<float> x = ps.x, y = ps.y, z = ps.z;
    NeighborList exact;
    NeighborScratch exact_scratch;
    size_t exact_pairs = 0;
    // Repeat 0 is an untimed warm-up. Between repeats the points move by up to 2 cm
    // around their start, so that structures that are updated (the octree) see motion;
    // every method gets the same positions. The full octree runs in a pass of its own,
    // over the same positions, after the others: its tens of megabytes would leave
    // whichever method follows it with a cold cache.
    auto timed_pass = [&](bool full_pass) {
      x = ps.x;
      y = ps.y;
      z = ps.z;
      Rng jitter(12345);
      for (int r = 0; r <= o.repeats; ++r) {
        if (ps.moves && r > 0)
          for (size_t i = 0; i < n; ++i) {
            x[i] = ps.x[i] + static_cast<float>(jitter.uniform(-0.02, 0.02));
            y[i] = ps.y[i] + static_cast<float>(jitter.uniform(-0.02, 0.02));
            z[i] = ps.z[i] + static_cast<float>(jitter.uniform(-0.02, 0.02));
          }
        const PointsView pv{x.data(), y.data(), z.data(), n};
        if (!full_pass && r == o.repeats) {  // the exact pair count at the last positions, for recall
          build_neighbors(NeighborMethod::sorted, pv, ps.radius, exact, exact_scratch);
          exact_pairs = exact.entries();
        }
        for (size_t q = 0; q < methods.size(); ++q) {
          if (full[q] != full_pass) continue;
          if (methods[q] == NeighborMethod::brute && static_cast<long long>(n) > o.brute_max) continue;
          if (too_large[q]) continue;
          Stopwatch sw;
          if (full[q])
            too_large[q] = !build_full_octree(pv, ps.radius, lists[q], trees[q]);
          else
            build_neighbors(methods[q], pv, ps.radius, lists[q], scratch[q]);
          const double t = sw.ms();
          if (too_large[q]) {
            ms[q].clear();
            continue;
          }
          if (r > 0) ms[q].push_back(t);
        }
      }
    };
    timed_pass(false);
    if (std::find(full.begin(), full.end(), true) != full.end()) timed_pass(true);
    double octree_ms = 0;
    for (size_t q = 0; q < methods.size(); ++q)
      if (methods[q] == NeighborMethod::octree && !full[q] && !ms[q].empty()) octree_ms = bench::median(ms[q]);
    for (size_t q = 0; q < methods.size(); ++q) {
      if (ms[q].empty()) continue;
      Row row;
      row.layout = ps.layout;
      row.method = names[q];
      row.n = n;
      row.median_ms = bench::median(ms[q]);
      row.min_ms = *std::min_element(ms[q].begin(), ms[q].end());
      row.neighbours = n ? double(lists[q].entries()) / n : 0;
      row.recall = exact_pairs ? double(lists[q].entries()) / exact_pairs : 1.0;
      row.bytes_per_point = n ? double(neighbor_bytes(lists[q], scratch[q]) + trees[q].bytes()) / n : 0;
      std::printf("%-7s %9zu %-11s %11.3f %11.3f %10.2f %7.4f %9.1f", row.layout.c_str(), n, row.method.c_str(),
                  row.median_ms, row.min_ms, row.neighbours, row.recall, row.bytes_per_point);
      if (octree_ms > 0) std::printf(" %9.2fx", octree_ms / row.median_ms);
      std::printf("\n");
      std::fflush(stdout);
      rows.push_back(row);
    }
    for (size_t q = 0; q < methods.size(); ++q)
      if (too_large[q])
        std::printf("%-7s %9zu %-11s not timed: its cube would need more than %zu leaves\n", ps.layout.c_str(), n,
                    names[q].c_str(), FullOctree::kMaxLeaves);
  };
  if (!o.points.empty()) {
    measure(read_points(o.points, o.radius));
  } else {
    for (SyntheticLayout l : layouts)
      for (long long n : o.sizes) {
        PointSet ps;
        ps.layout = synthetic_layout_name(l);
        ps.radius = synthetic_radius(l);
        synthetic_points(l, static_cast<size_t>(n), 1, ps.x, ps.y, ps.z);
        measure(ps);
      }
  }
  // The ratios the paper and today's reference are judged by.
  std::map<std::pair<std::string, size_t>, std::map<std::string, double>> by;
  for (const Row& r : rows) by[{r.layout, r.n}][r.method] = r.median_ms;
  std::printf("\nratios (median times):\n");
  for (const auto& [key, m] : by) {
    std::printf("%-7s %9zu", key.first.c_str(), key.second);
    if (m.count("octree") && m.count("staggered"))
      std::printf("   octree / staggered %7.2fx", m.at("octree") / m.at("staggered"));
    if (m.count("octree-full") && m.count("staggered"))
      std::printf("   octree-full / staggered %7.2fx", m.at("octree-full") / m.at("staggered"));
    if (m.count("octree") && m.count("sorted")) std::printf("   octree / sorted %7.2fx", m.at("octree") / m.at("sorted"));
    if (m.count("hashgrid") && m.count("sorted"))
      std::printf("   hashgrid / sorted %5.2fx", m.at("hashgrid") / m.at("sorted"));
    std::printf("\n");
  }
  if (!o.csv.empty())
    write_atomic(o.csv, [&](std::ostream& out) {
      out << "layout,points,method,threads,repeats,median_ms,min_ms,neighbours_per_point,recall,bytes_per_point,cpu\n";
      for (const Row& r : rows)
        out << r.layout << ',' << r.n << ',' << r.method << ',' << threads << ',' << o.repeats << ','
            << r.median_ms << ',' << r.min_ms << ',' << r.neighbours << ',' << r.recall << ','
            << r.bytes_per_point << ",\"" << bench::cpu_model() << "\"\n";
    });
  if (!o.plot.empty()) {
    PlotSpec spec;
    spec.title = "Neighbour search, build + query (the paper's Figure 3 redrawn)";
    spec.x_label = "particles";
    spec.y_label = "ms per build";
    spec.log_x = spec.log_y = true;
    const uint32_t colour[] = {0xd62728, 0x1f77b4, 0x2ca02c, 0xff7f0e, 0x7f7f7f};
    std::vector<std::string> layout_names;
    for (const Row& r : rows)
      if (std::find(layout_names.begin(), layout_names.end(), r.layout) == layout_names.end())
        layout_names.push_back(r.layout);
    for (size_t li = 0; li < layout_names.size(); ++li)
      for (size_t q = 0; q < methods.size(); ++q) {
        PlotSeries s;
        s.label = names[q] + " (" + layout_names[li] + ")";
        s.rgb = full[q] ? 0x9467bd : colour[static_cast<size_t>(methods[q]) % 5];
        s.dashed = li > 0;
        for (const Row& r : rows)
          if (r.layout == layout_names[li] && r.method == names[q]) {
            s.x.push_back(double(r.n));
            s.y.push_back(r.median_ms);
          }
        if (!s.x.empty()) spec.series.push_back(s);
      }
    write_line_plot_png(spec, o.plot);
    std::printf("plot: %s\n", o.plot.c_str());
  }
  return 0;
}
