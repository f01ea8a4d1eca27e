#include "bench_neighbors.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <thread>

#include "bench_common.h"
#include "rivulet/neighbor_study.h"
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
  std::string layout, method, query;
  size_t n = 0;
  double median_ms = 0, min_ms = 0, neighbours = 0, recall = 1, bytes_per_point = 0;
};

// The octrees the bench times beside the family's methods.
enum class Variant {
  plain,   // the method itself
  full,    // "octree-full": the paper's full octree
  leaves,  // "octree-leaves": the octree's pairs found leaf by leaf (pairs only)
};

// One method with one query, and what it keeps between repeats.
struct Job {
  std::string name;
  NeighborMethod method = NeighborMethod::octree;
  Variant variant = Variant::plain;
  bool pairs = false;  // the pairs query (each pair once), else rows
  NeighborScratch scratch;
  FullOctree tree;
  NeighborList list;
  PairList found;
  std::vector<double> ms;
  bool too_large = false;
  size_t entries() const { return pairs ? 2 * found.size() : list.entries(); }  // row entries: two per pair
  size_t bytes() const {
    size_t b = neighbor_bytes(list, scratch) + tree.bytes();
    for (const auto& v : found.blocks) b += v.capacity() * sizeof(PointPair);
    return b;
  }
};

// A method asked for on the command line.
struct Choice {
  std::string name;
  NeighborMethod method;
  Variant variant;
};

// Whether the method has the pairs query (each pair once), and the rows query.
bool has_pairs(const Choice& c) {
  return c.variant != Variant::plain || c.method == NeighborMethod::staggered || c.method == NeighborMethod::octree ||
         c.method == NeighborMethod::brute;
}

bool has_rows(const Choice& c) { return c.variant != Variant::leaves; }

// The options, checked, in the form the measurements use.
struct Plan {
  bool want_rows = false, want_pairs = false;
  std::vector<Choice> chosen;
  std::vector<SyntheticLayout> layouts;
};

// --queries, and the plots that need them.
void parse_queries(const BenchNeighborsOptions& o, Plan& p) {
  for (const std::string& q : o.queries) {
    if (q == "rows") p.want_rows = true;
    else if (q == "pairs") p.want_pairs = true;
    else throw UserError("--queries", "unknown query '" + q + "' (expected rows, pairs)");
  }
  if (!p.want_rows && !p.want_pairs) throw UserError("--queries", "expected at least one of rows, pairs");
  if (!o.plot.empty() && !p.want_rows) throw UserError("--plot", "plots the rows query, which --queries leaves out");
  if (!o.pairs_plot.empty() && !p.want_pairs)
    throw UserError("--pairs-plot", "plots the pairs query, which --queries leaves out");
}

// --methods: the family's names, "octree-full" and "octree-leaves"; at least one must
// have a query asked for, and each plot a method with its query.
void parse_methods(const BenchNeighborsOptions& o, Plan& p) {
  for (const std::string& name : o.methods) {
    NeighborMethod m = NeighborMethod::octree;
    const Variant v = name == "octree-full" ? Variant::full : name == "octree-leaves" ? Variant::leaves : Variant::plain;
    if (v == Variant::plain && !parse_neighbor_method(name, m))
      throw UserError("--methods", "unknown method '" + name + "' (expected " + neighbor_method_names() +
                                       ", \"octree-full\", \"octree-leaves\")");
    p.chosen.push_back({v == Variant::plain ? std::string(neighbor_method_name(m)) : name, m, v});
  }
  const std::vector<Choice>& chosen = p.chosen;
  if (chosen.empty()) throw UserError("--methods", "expected at least one method");
  if (!(p.want_rows && std::any_of(chosen.begin(), chosen.end(), has_rows)) &&
      !(p.want_pairs && std::any_of(chosen.begin(), chosen.end(), has_pairs)))
    throw UserError("--methods", "none of them has the queries asked for (rows: all but octree-leaves; pairs: "
                                 "staggered, octree, octree-full, octree-leaves, brute)");
  if (!o.plot.empty() && std::none_of(chosen.begin(), chosen.end(), has_rows))
    throw UserError("--plot", "plots the rows query, which none of --methods has");
  if (!o.pairs_plot.empty() && std::none_of(chosen.begin(), chosen.end(), has_pairs))
    throw UserError("--pairs-plot", "plots the pairs query, which none of --methods has (staggered, octree, "
                                    "octree-full, octree-leaves, brute)");
}

// All the options checked, in the order their messages have always come.
Plan make_plan(const BenchNeighborsOptions& o) {
  Plan p;
  parse_queries(o, p);
  parse_methods(o, p);
  if (o.repeats < 1 || o.repeats > 1000) throw UserError("--repeats", "expected 1 .. 1000");
  if (o.points.empty())
    for (const std::string& name : o.layouts) {
      if (name == "river") p.layouts.push_back(SyntheticLayout::river);
      else if (name == "dense") p.layouts.push_back(SyntheticLayout::dense);
      else throw UserError("--layouts", "unknown layout '" + name + "' (expected river, dense)");
    }
  for (long long n : o.sizes)
    if (n < 1 || n > 100000000) throw UserError("--sizes", "expected sizes in 1 .. 100000000");
  if (o.threads < 0 || o.threads > 4096) throw UserError("--threads", "expected 0 .. 4096");
  return p;
}

// One job per method and query, rows first, then pairs, so that the two queries of a
// method are not timed one right after the other (the second would find the first's
// data in the caches).
std::vector<std::unique_ptr<Job>> make_jobs(const Plan& p) {
  std::vector<std::unique_ptr<Job>> jobs;
  for (int pairs = 0; pairs < 2; ++pairs)
    for (const Choice& c : p.chosen) {
      if (pairs ? !(p.want_pairs && has_pairs(c)) : !(p.want_rows && has_rows(c))) continue;
      auto j = std::make_unique<Job>();
      j->name = c.name;
      j->method = c.method;
      j->variant = c.variant;
      j->pairs = pairs;
      jobs.push_back(std::move(j));
    }
  return jobs;
}

// The full octree and brute force are timed in passes of their own, over the same
// positions, after the others: the full octree's tens of megabytes, or brute force's
// second over all points, would leave whichever job follows with a cold cache.
enum Pass { main_pass, full_pass, brute_pass };

Pass pass_of(const Job& j) {
  return j.variant == Variant::full ? full_pass : j.method == NeighborMethod::brute ? brute_pass : main_pass;
}

// One build (and query) of the job at the positions pv; returns its time (ms).
double time_job(Job& j, const PointsView& pv, float radius) {
  Stopwatch sw;
  if (j.variant == Variant::full && j.pairs)
    j.too_large = !find_pairs_full_octree(pv, radius, j.found, j.tree);
  else if (j.variant == Variant::full)
    j.too_large = !build_full_octree(pv, radius, j.list, j.tree);
  else if (j.variant == Variant::leaves)
    octree_pairs_by_leaf(pv, radius, j.found, j.scratch);
  else if (j.pairs)
    find_pairs(j.method, pv, radius, j.found, j.scratch);
  else
    build_neighbors(j.method, pv, radius, j.list, j.scratch);
  return sw.ms();
}

// The point positions of a pass, and the exact entry count the main pass finds at the
// last of them (for the recall).
struct Positions {
  std::vector<float> x, y, z;
  NeighborList exact;
  NeighborScratch exact_scratch;
  size_t exact_entries = 0;
};

// Times the jobs of one pass, interleaved in each repeat. Repeat 0 is an untimed
// warm-up. Between repeats the points move by up to 2 cm around their start, so that
// structures that are updated (the octree) see motion; every job gets the same positions.
void timed_pass(Pass pass, const PointSet& ps, const BenchNeighborsOptions& o, std::vector<std::unique_ptr<Job>>& jobs,
                Positions& at) {
  const size_t n = ps.x.size();
  std::vector<float>& x = at.x;
  std::vector<float>& y = at.y;
  std::vector<float>& z = at.z;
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
    if (pass == main_pass && r == o.repeats) {  // the exact entry count at the last positions, for recall
      build_neighbors(NeighborMethod::sorted, pv, ps.radius, at.exact, at.exact_scratch);
      at.exact_entries = at.exact.entries();
    }
    for (auto& jp : jobs) {
      Job& j = *jp;
      if (pass_of(j) != pass || j.too_large) continue;
      if (j.method == NeighborMethod::brute && static_cast<long long>(n) > o.brute_max) continue;
      const double t = time_job(j, pv, ps.radius);
      if (j.too_large) {
        j.ms.clear();
        continue;
      }
      if (r > 0) j.ms.push_back(t);
    }
  }
}

// The table's rows for the timed jobs (printed as they come), then the jobs whose full
// octree did not fit.
void report_jobs(const PointSet& ps, const std::vector<std::unique_ptr<Job>>& jobs, size_t exact_entries,
                 std::vector<Row>& rows) {
  const size_t n = ps.x.size();
  for (const auto& jp : jobs) {
    const Job& j = *jp;
    if (j.ms.empty()) continue;
    double octree_ms = 0;  // the octree's time with the same query
    for (const auto& k : jobs)
      if (k->method == NeighborMethod::octree && k->variant == Variant::plain && k->pairs == j.pairs && !k->ms.empty())
        octree_ms = bench::median(k->ms);
    Row row;
    row.layout = ps.layout;
    row.method = j.name;
    row.query = j.pairs ? "pairs" : "rows";
    row.n = n;
    row.median_ms = bench::median(j.ms);
    row.min_ms = *std::min_element(j.ms.begin(), j.ms.end());
    row.neighbours = n ? double(j.entries()) / n : 0;
    row.recall = exact_entries ? double(j.entries()) / exact_entries : 1.0;
    row.bytes_per_point = n ? double(j.bytes()) / n : 0;
    std::printf("%-7s %9zu %-13s %-5s %11.3f %11.3f %10.2f %7.4f %9.1f", row.layout.c_str(), n, row.method.c_str(),
                row.query.c_str(), row.median_ms, row.min_ms, row.neighbours, row.recall, row.bytes_per_point);
    if (octree_ms > 0) std::printf(" %9.2fx", octree_ms / row.median_ms);
    std::printf("\n");
    std::fflush(stdout);
    rows.push_back(row);
  }
  for (const auto& j : jobs)
    if (j->too_large)
      std::printf("%-7s %9zu %-13s %-5s not timed: its cube would need more than %zu leaves\n", ps.layout.c_str(), n,
                  j->name.c_str(), j->pairs ? "pairs" : "rows", FullOctree::kMaxLeaves);
}

// Every job on one point set: its passes, then its rows of the table.
void measure(const PointSet& ps, const Plan& p, const BenchNeighborsOptions& o, std::vector<Row>& rows) {
  std::vector<std::unique_ptr<Job>> jobs = make_jobs(p);
  Positions at;
  for (const Pass pass : {main_pass, full_pass, brute_pass})
    if (std::any_of(jobs.begin(), jobs.end(), [&](const auto& j) { return pass_of(*j) == pass; }))
      timed_pass(pass, ps, o, jobs, at);
  report_jobs(ps, jobs, at.exact_entries, rows);
}

// The ratios the paper and today's reference are judged by.
void print_ratios(const std::vector<Row>& rows) {
  std::map<std::pair<std::string, size_t>, std::map<std::string, double>> by;
  for (const Row& r : rows) by[{r.layout, r.n}][r.method + "/" + r.query] = r.median_ms;
  std::printf("\nratios (median times):\n");
  for (const auto& [key, m] : by) {
    auto ratio = [&](const char* label, const std::string& a, const std::string& b) {
      if (m.count(a) && m.count(b)) std::printf("   %s %7.2fx", label, m.at(a) / m.at(b));
    };
    std::printf("%-7s %9zu", key.first.c_str(), key.second);
    ratio("octree / staggered", "octree/rows", "staggered/rows");
    ratio("octree-full / staggered", "octree-full/rows", "staggered/rows");
    ratio("octree / sorted", "octree/rows", "sorted/rows");
    ratio("hashgrid / sorted", "hashgrid/rows", "sorted/rows");
    ratio("pairs: octree / staggered", "octree/pairs", "staggered/pairs");
    ratio("pairs: octree-full / staggered", "octree-full/pairs", "staggered/pairs");
    ratio("pairs: octree-leaves / staggered", "octree-leaves/pairs", "staggered/pairs");
    std::printf("\n");
  }
}

void write_csv(const std::string& path, const std::vector<Row>& rows, int threads, int repeats) {
  write_atomic(path, [&](std::ostream& out) {
    out << "layout,points,method,threads,repeats,median_ms,min_ms,neighbours_per_point,recall,bytes_per_point,cpu,"
           "query\n";
    for (const Row& r : rows)
      out << r.layout << ',' << r.n << ',' << r.method << ',' << threads << ',' << repeats << ',' << r.median_ms
          << ',' << r.min_ms << ',' << r.neighbours << ',' << r.recall << ',' << r.bytes_per_point << ",\""
          << bench::cpu_model() << "\"," << r.query << "\n";
  });
}

// Time against particle count for one query: a colour per method, the dense layout
// dashed.
void plot_query(const std::string& path, const std::string& query, const std::string& title,
                const std::vector<Row>& rows, const std::vector<Choice>& chosen) {
  PlotSpec spec;
  spec.title = title;
  spec.x_label = "particles";
  spec.y_label = "ms per build";
  spec.log_x = spec.log_y = true;
  const uint32_t colour[] = {0xd62728, 0x1f77b4, 0x2ca02c, 0xff7f0e, 0x7f7f7f};
  std::vector<std::string> layout_names;
  for (const Row& r : rows)
    if (std::find(layout_names.begin(), layout_names.end(), r.layout) == layout_names.end())
      layout_names.push_back(r.layout);
  for (size_t li = 0; li < layout_names.size(); ++li)
    for (const Choice& c : chosen) {
      PlotSeries s;
      s.label = c.name + " (" + layout_names[li] + ")";
      s.rgb = c.variant == Variant::full     ? 0x9467bd
              : c.variant == Variant::leaves ? 0x8c564b
                                             : colour[static_cast<size_t>(c.method) % 5];
      s.dashed = li > 0;
      for (const Row& r : rows)
        if (r.layout == layout_names[li] && r.method == c.name && r.query == query) {
          s.x.push_back(double(r.n));
          s.y.push_back(r.median_ms);
        }
      if (!s.x.empty()) spec.series.push_back(s);
    }
  if (spec.series.empty()) throw UserError(path, "no " + query + " query was timed to plot (see --queries)");
  write_line_plot_png(spec, path);
  std::printf("plot: %s\n", path.c_str());
}

}  // namespace

int bench_neighbors(const BenchNeighborsOptions& o) {
  // The searches of the family, "octree-full" (the paper's full octree, timed here only:
  // its size grows with the points' cube, so it is measured where it fits) and
  // "octree-leaves" (pairs only). Each with the rows query and, where it has one, the
  // pairs query.
  const Plan p = make_plan(o);
  if (o.threads > 0) set_thread_count(o.threads);
  const int threads = thread_count();

  std::printf("machine: %s, %u hardware threads; %d thread(s)\n", bench::cpu_model().c_str(),
              std::thread::hardware_concurrency(), threads);
  std::printf("%-7s %9s %-13s %-5s %11s %11s %10s %7s %9s %10s\n", "layout", "points", "method", "query",
              "median ms", "min ms", "neighbours", "recall", "B/point", "x octree");
  std::vector<Row> rows;
  if (!o.points.empty()) {
    measure(read_points(o.points, o.radius), p, o, rows);
  } else {
    for (SyntheticLayout l : p.layouts)
      for (long long n : o.sizes) {
        PointSet ps;
        ps.layout = synthetic_layout_name(l);
        ps.radius = synthetic_radius(l);
        synthetic_points(l, static_cast<size_t>(n), 1, ps.x, ps.y, ps.z);
        measure(ps, p, o, rows);
      }
  }
  print_ratios(rows);
  if (!o.csv.empty()) write_csv(o.csv, rows, threads, o.repeats);
  if (!o.plot.empty()) plot_query(o.plot, "rows", "Neighbour search, build + rows of every point", rows, p.chosen);
  if (!o.pairs_plot.empty())
    plot_query(o.pairs_plot, "pairs", "Collision detection, build + each pair once (the paper's Figure 3 redrawn)",
               rows, p.chosen);
  return 0;
}
