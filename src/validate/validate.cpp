// The validation cases (docs/validation.md). Each builds its scene as TOML text (so
// that it goes through the same checks as a user's), places its water on a cubic
// lattice, runs the model and compares with its reference, writing a CSV and a PNG.
#include "rivulet/validate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <sstream>
#include <unordered_map>

#include "rivulet/io.h"
#include "rivulet/plot.h"
#include "rivulet/scene.h"
#include "rivulet/sim.h"
#include "rivulet/sources.h"

namespace rivulet {

const char* resolution_name(Resolution r) {
  switch (r) {
    case Resolution::coarse: return "coarse";
    case Resolution::medium: return "medium";
    case Resolution::fine: return "fine";
  }
  return "?";
}

bool parse_resolution(const std::string& name, Resolution& r) {
  for (Resolution c : {Resolution::coarse, Resolution::medium, Resolution::fine})
    if (name == resolution_name(c)) {
      r = c;
      return true;
    }
  return false;
}

bool ValidationCheck::pass() const {
  if (!std::isfinite(value)) return false;
  return bound ? value <= tolerance : std::abs(value - reference) <= tolerance;
}

bool ValidationResult::pass() const {
  return std::all_of(checks.begin(), checks.end(), [](const ValidationCheck& c) { return c.pass(); });
}

namespace {

constexpr double kG = 9.81;

std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

// A case's run: the model, its state and workspace, and the progress line.
struct Run {
  Model m;
  State s;
  Workspace w;
  const ValidateOptions& o;
  std::string name;
  Run(const std::string& toml, const ValidateOptions& opt, const std::string& case_name)
      : m(build_model(parse_scene(toml, case_name + ".toml", ".", opt.sets))), s(make_state(m)), o(opt), name(case_name) {}

  double wall = 0;  // seconds spent in until()

  // Steps to time t, calling f() every `every` simulated seconds (and at t).
  void until(double t, double every, const std::function<void()>& f) {
    const auto t0 = std::chrono::steady_clock::now();
    double next = s.time;
    while (s.time < t - 1e-12) {
      if (s.time >= next - 1e-12) {
        f();
        next += every;
        if (o.progress)
          std::fprintf(stderr, "\r  %-18s t = %7.3f / %.3f s, %zu particles, %llu steps", name.c_str(), s.time, t,
                       s.p.size(), static_cast<unsigned long long>(s.steps));
      }
      step(m, s, w);
    }
    f();
    if (o.progress) std::fprintf(stderr, "\n");
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

  // The run's steps, simulated and wall time into res.
  void record(ValidationResult& res) const {
    res.wall_s = wall;
    res.steps = s.steps;
    res.simulated_s = s.time;
    if (w.solver) res.solver = w.solver->stats();
  }
};

// The common part of every case's scene: the model and its constants.
std::string fluid_toml(const ValidateOptions& o, double dx, double expected_speed, double alpha) {
  std::ostringstream t;
  t << "[sph]\nmodel = \"" << sph_model_name(o.model) << "\"\nh = " << num(2.0 * dx)
    << "\nexpected_speed = " << num(expected_speed) << "\nalpha = " << num(alpha) << "\n";
  return t.str();
}

// Tait's density for pressure rho0 g depth (kg/m^3).
float hydrostatic_density(const Model& m, double depth) {
  const double rho0 = m.sph.rest_density, c0 = m.sph.sound_speed;
  const double B = rho0 * c0 * c0 / 7.0;
  return static_cast<float>(rho0 * std::pow(1.0 + rho0 * length(m.sph.gravity) * std::max(depth, 0.0) / B, 1.0 / 7));
}

// Water on a cubic lattice of spacing dx: cells whose centres lie in [xa, xb] x
// [ya, yb], at least 0.45 dx above the terrain and below `level` (the top layer's
// centres dx / 2 under it), at rest with the hydrostatic density for `level`.
size_t fill(Run& r, double dx, double xa, double xb, double ya, double yb, double level) {
  const float rad = static_cast<float>(0.5 * dx);
  const float mass = r.m.sph.rest_density * particle_volume(rad);
  size_t count = 0;
  const int ni = static_cast<int>(std::floor((xb - xa) / dx + 1e-6)), nj = static_cast<int>(std::floor((yb - ya) / dx + 1e-6));
  for (int j = 0; j < nj; ++j)
    for (int i = 0; i < ni; ++i) {
      const double x = xa + (i + 0.5) * dx, y = ya + (j + 0.5) * dx;
      const double ground = r.m.terrain.height(static_cast<float>(x), static_cast<float>(y));
      for (int k = 0;; ++k) {
        const double z = level - (k + 0.5) * dx;
        if (z < ground + 0.45 * dx) break;
        r.s.p.push({static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)}, {0, 0, 0}, rad, mass,
                   r.s.next_id++);
        r.s.p.density.back() = r.m.sph.model == SphModel::wcsph ? hydrostatic_density(r.m, level - z) : r.m.sph.rest_density;
        ++count;
      }
    }
  r.s.counters.emitted += count;
  r.s.counters.volume_emitted += static_cast<double>(count) * particle_volume(rad);
  return count;
}

double kinetic_energy(const Particles& p) {
  double e = 0;
  for (size_t k = 0; k < p.size(); ++k)
    e += 0.5 * p.mass[k] * (double(p.vx[k]) * p.vx[k] + double(p.vy[k]) * p.vy[k] + double(p.vz[k]) * p.vz[k]);
  return e;
}

double potential_energy(const Particles& p, double z_ref) {
  double e = 0;
  for (size_t k = 0; k < p.size(); ++k) e += p.mass[k] * kG * (p.z[k] - z_ref);
  return e;
}

// The elastic energy of the compressed fluid: m integral_rho0^rho p / rho'^2 drho'
// for Tait's law (wcsph; the paper's model has its own law and is not counted).
double elastic_energy(const Model& m, const Particles& p) {
  if (m.sph.model != SphModel::wcsph) return 0;
  const double rho0 = m.sph.rest_density, c0 = m.sph.sound_speed, B = rho0 * c0 * c0 / 7.0;
  double e = 0;
  for (size_t k = 0; k < p.size(); ++k) {
    const double rho = p.density[k];
    const double f = (std::pow(rho / rho0, 6) - 1.0) / (6.0 * rho0) + 1.0 / rho - 1.0 / rho0;
    e += p.mass[k] * B * f;
  }
  return e;
}

double rms_speed(const Particles& p) {
  double s = 0;
  for (size_t k = 0; k < p.size(); ++k)
    s += double(p.vx[k]) * p.vx[k] + double(p.vy[k]) * p.vy[k] + double(p.vz[k]) * p.vz[k];
  return p.size() ? std::sqrt(s / static_cast<double>(p.size())) : 0.0;
}

// The front: the mean of the `k` largest x plus half a spacing (the particles' extent).
double front_x(const Particles& p, size_t k, double dx) {
  std::vector<float> x(p.x.begin(), p.x.end());
  k = std::min(k, x.size());
  if (k == 0) return 0;
  std::partial_sort(x.begin(), x.begin() + static_cast<long>(k), x.end(), std::greater<float>());
  double s = 0;
  for (size_t q = 0; q < k; ++q) s += x[q];
  return s / static_cast<double>(k) + 0.5 * dx;
}

// The free surface: the mean height of the particles within half a spacing of the
// highest, plus their radius r (m).
double surface_level(const Particles& p, double dx, double r) {
  float top = -1e30f;
  for (size_t k = 0; k < p.size(); ++k) top = std::max(top, p.z[k]);
  double sum = 0;
  size_t n = 0;
  for (size_t k = 0; k < p.size(); ++k)
    if (p.z[k] > top - 0.5 * dx) sum += p.z[k], ++n;
  return n ? sum / static_cast<double>(n) + r : NAN;
}

// Linear interpolation of (xs, ys) at x (clamped).
double interp(const std::vector<double>& xs, const std::vector<double>& ys, double x) {
  if (xs.empty()) return NAN;
  if (x <= xs.front()) return ys.front();
  if (x >= xs.back()) return ys.back();
  const size_t q = static_cast<size_t>(std::upper_bound(xs.begin(), xs.end(), x) - xs.begin());
  const double f = (x - xs[q - 1]) / (xs[q] - xs[q - 1]);
  return ys[q - 1] + f * (ys[q] - ys[q - 1]);
}

// Writes a CSV of named columns (equal lengths) under the output directory.
void write_csv(const ValidateOptions& o, ValidationResult& res, const std::string& file,
               const std::vector<std::pair<std::string, std::vector<double>>>& cols) {
  if (o.out_dir.empty()) return;
  const std::string path = (std::filesystem::path(o.out_dir) / file).string();
  write_atomic(path, [&](std::ostream& out) {
    for (size_t c = 0; c < cols.size(); ++c) out << (c ? "," : "") << cols[c].first;
    out << "\n";
    const size_t rows = cols.empty() ? 0 : cols[0].second.size();
    for (size_t r = 0; r < rows; ++r) {
      for (size_t c = 0; c < cols.size(); ++c) out << (c ? "," : "") << (r < cols[c].second.size() ? num(cols[c].second[r]) : "");
      out << "\n";
    }
  });
  res.files.push_back(file);
}

void write_plot(const ValidateOptions& o, ValidationResult& res, const std::string& file, PlotSpec spec) {
  if (o.out_dir.empty()) return;
  write_line_plot_png(spec, (std::filesystem::path(o.out_dir) / file).string());
  res.files.push_back(file);
}

double spacing_of(Resolution r, double coarse) {
  switch (r) {
    case Resolution::coarse: return coarse;
    case Resolution::medium: return coarse / 2;
    case Resolution::fine: return coarse / 4;
  }
  return coarse;
}

// ---------------------------------------------------------------- hydrostatic rest

// Water at rest in a closed box (tank) or a paraboloid bowl: pressure against depth,
// the density error, the speeds left after settling and the kinetic energy's trend.
ValidationResult hydrostatic(const std::string& name, const ValidateOptions& o, bool bowl) {
  ValidationResult res;
  res.name = name;
  const double dx = spacing_of(o.resolution, bowl ? 0.1 : 0.05);
  const double D = bowl ? 1.0 : 0.5;  // water depth (m)
  const double L = bowl ? 4.0 : 0.5;  // box side; bowl: 4 m across, rim 2 m high
  const double duration = 60.0;
  std::ostringstream t;
  t << "name = \"" << name << "\"\n[terrain]\ngenerator = \"" << (bowl ? "bowl" : "plane") << "\"\nsize = [" << num(L)
    << ", " << num(L) << "]\ncells = [" << (bowl ? 81 : 2) << ", " << (bowl ? 81 : 2) << "]\nslope = 0\n";
  if (bowl) t << "depth = 2.0\n";
  t << "[boundary]\nedges = \"closed\"\n[sim]\nduration = " << num(duration) << "\n"
    << fluid_toml(o, dx, std::sqrt(kG * D), 0.02);
  Run r(t.str(), o, name);
  const double x0 = r.m.terrain.x0(), y0 = r.m.terrain.y0();
  const double bottom = r.m.terrain.min_height();
  const double level = bottom + D;
  fill(r, dx, x0, x0 + L, y0, y0 + L, level);
  res.particles = r.s.p.size();
  res.spacing = dx;
  std::vector<double> ts, ke;
  r.until(duration, 0.25, [&] {
    ts.push_back(r.s.time);
    ke.push_back(kinetic_energy(r.s.p));
  });
  r.record(res);
  // The free surface: the top layer's centres plus half a spacing.
  const Particles& p = r.s.p;
  const double surf = surface_level(p, dx, 0.5 * dx);
  // Pressure by layer of depth, below the first layer.
  const int layers = static_cast<int>(D / dx + 0.5);
  std::vector<double> psum(layers + 1, 0.0), dsum(layers + 1, 0.0);
  std::vector<int> cnt(layers + 1, 0);
  double err_rho = 0;
  for (size_t k = 0; k < p.size(); ++k) {
    const double depth = surf - p.z[k];
    const int l = std::clamp(static_cast<int>(depth / dx), 0, layers);
    psum[l] += p.pressure[k];
    dsum[l] += depth;
    ++cnt[l];
    err_rho += std::abs(p.density[k] / r.m.sph.rest_density - 1.0);
  }
  err_rho /= std::max<size_t>(p.size(), 1);
  std::vector<double> depth_c, p_model, p_ref, p_err;
  double worst = 0;
  for (int l = 0; l <= layers; ++l) {
    if (cnt[l] == 0) continue;
    const double d = dsum[l] / cnt[l], pm = psum[l] / cnt[l], pr = r.m.sph.rest_density * kG * d;
    depth_c.push_back(d);
    p_model.push_back(pm);
    p_ref.push_back(pr);
    p_err.push_back((pm - pr) / pr);
    if (l >= 1 && d < D - dx) worst = std::max(worst, std::abs((pm - pr) / pr));  // below the first layer, above the bed layer
  }
  // Kinetic energy's trend: the mean over the last 10 s against that over 10-20 s.
  auto mean_over = [&](double a, double b) {
    double sum = 0;
    int c = 0;
    for (size_t q = 0; q < ts.size(); ++q)
      if (ts[q] >= a && ts[q] <= b) sum += ke[q], ++c;
    return c ? sum / c : 0.0;
  };
  const double early = mean_over(10, 20), late = mean_over(duration - 10, duration);
  const double vref = std::sqrt(kG * D);
  res.checks.push_back({"pressure_error_max", "fraction", worst, 0, 0.03, true});
  res.checks.push_back({"density_error_mean", "fraction", err_rho, 0, 0.01, true});
  res.checks.push_back({"rms_speed_over_sqrt_gH", "fraction", rms_speed(p) / vref, 0, 0.001, true});
  res.checks.push_back({"kinetic_energy_late_over_early", "ratio", early > 0 ? late / early : 0.0, 0, 1.0, true});
  write_csv(o, res, name + ".csv",
            {{"depth_m", depth_c}, {"pressure_model_pa", p_model}, {"pressure_rho_g_d_pa", p_ref},
             {"relative_error", p_err}});
  write_csv(o, res, name + "_energy.csv", {{"time_s", ts}, {"kinetic_energy_j", ke}});
  PlotSpec ps;
  ps.title = name + ": pressure against depth (" + std::string(resolution_name(o.resolution)) + ")";
  ps.x_label = "depth (m)";
  ps.y_label = "pressure (Pa)";
  ps.series.push_back({"rho g d", depth_c, p_ref, 0x010101, true});
  ps.series.push_back({std::string(sph_model_name(o.model)), depth_c, p_model, 0x1f77b4, false});
  write_plot(o, res, name + ".png", ps);
  return res;
}

// ---------------------------------------------------------------- column collapse

// Martin & Moyce (1952), n^2 = 2: surge front Z = x / a against T = t sqrt(2 g / a)
// (their tables 2 and 6 as digitised in the Ocellaris repository's dam-break script;
// the data that SPH codes attribute to Koshizuka & Oka 1996 coincide with these).
const std::vector<double> kMmT = {0.41, 0.84, 1.19, 1.43, 1.63, 1.83, 1.98, 2.20, 2.32, 2.51, 2.65, 2.83, 2.98, 3.11, 3.33};
const std::vector<double> kMmZ = {1.11, 1.22, 1.44, 1.67, 1.89, 2.11, 2.33, 2.56, 2.78, 3.00, 3.22, 3.44, 3.67, 3.89, 4.11};

struct Collapse {
  Run run;
  double a, dx;
  Collapse(const std::string& name, const ValidateOptions& o, double alpha, double a_)
      : run(toml(name, o, alpha, a_), o, name), a(a_), dx(a_ / spacing_count(o.resolution)) {
    const double x0 = run.m.terrain.x0(), y0 = run.m.terrain.y0();
    fill(run, dx, x0, x0 + a, y0, y0 + 4 * dx, run.m.terrain.min_height() + 2 * a);
  }
  static double spacing_count(Resolution r) { return r == Resolution::coarse ? 10 : r == Resolution::medium ? 20 : 40; }
  static std::string toml(const std::string& name, const ValidateOptions& o, double alpha, double a) {
    const double dx = a / spacing_count(o.resolution);
    std::ostringstream t;
    t << "name = \"" << name << "\"\n[terrain]\ngenerator = \"plane\"\nsize = [" << num(5 * a) << ", " << num(4 * dx)
      << "]\ncells = [2, 2]\nslope = 0\n[boundary]\nedges = \"closed\"\n[sim]\nduration = 2\n"
      << fluid_toml(o, dx, 2.0 * std::sqrt(kG * 2 * a), alpha);
    return t.str();
  }
};

ValidationResult column_collapse(const ValidateOptions& o) {
  ValidationResult res;
  res.name = "column_collapse";
  const double a = 0.5;
  Collapse c(res.name, o, 0.02, a);
  res.particles = c.run.s.p.size();
  res.spacing = c.dx;
  const double tscale = std::sqrt(2 * kG / a);
  const double t_end = 3.4 / tscale;
  std::vector<double> T, Z;
  const double x0 = c.run.m.terrain.x0();
  c.run.until(t_end, 0.01, [&] {
    T.push_back(c.run.s.time * tscale);
    Z.push_back((front_x(c.run.s.p, 4, c.dx) - x0) / a);
  });
  c.run.record(res);
  double e2 = 0;
  std::vector<double> zm;
  for (size_t q = 0; q < kMmT.size(); ++q) {
    const double z = interp(T, Z, kMmT[q]);
    zm.push_back(z);
    e2 += std::pow((z - kMmZ[q]) / kMmZ[q], 2);
  }
  const double rms = std::sqrt(e2 / kMmT.size());
  res.checks.push_back({"front_rms_error", "fraction", rms, 0,
                        o.resolution == Resolution::coarse ? 0.10 : 0.05, true});
  write_csv(o, res, "column_collapse.csv", {{"T", T}, {"Z_model", Z}});
  write_csv(o, res, "column_collapse_experiment.csv", {{"T", kMmT}, {"Z_martin_moyce", kMmZ}, {"Z_model", zm}});
  PlotSpec ps;
  ps.title = "Column collapse: surge front (" + std::string(resolution_name(o.resolution)) + ")";
  ps.x_label = "T = t sqrt(2g/a)";
  ps.y_label = "Z = x / a";
  ps.series.push_back({"Martin & Moyce 1952", kMmT, kMmZ, 0x010101, true});
  ps.series.push_back({std::string(sph_model_name(o.model)), T, Z, 0x1f77b4, false});
  write_plot(o, res, "column_collapse.png", ps);
  return res;
}

// The same collapse without viscosity: the total energy (kinetic, potential, elastic)
// may fall but must not rise by more than 1 % of the initial.
ValidationResult energy(const ValidateOptions& o) {
  ValidationResult res;
  res.name = "energy";
  const double a = 0.5;
  Collapse c(res.name, o, 0.0, a);
  res.particles = c.run.s.p.size();
  res.spacing = c.dx;
  const double zr = c.run.m.terrain.min_height();
  const double t_end = 3.4 / std::sqrt(2 * kG / a);
  std::vector<double> ts, ek, ep, ee, et;
  c.run.until(t_end, 0.01, [&] {
    ts.push_back(c.run.s.time);
    ek.push_back(kinetic_energy(c.run.s.p));
    ep.push_back(potential_energy(c.run.s.p, zr));
    ee.push_back(elastic_energy(c.run.m, c.run.s.p));
    et.push_back(ek.back() + ep.back() + ee.back());
  });
  c.run.record(res);
  double rise = 0;
  for (double e : et) rise = std::max(rise, (e - et.front()) / et.front());
  res.checks.push_back({"energy_rise_max", "fraction of the initial", rise, 0, 0.01, true});
  write_csv(o, res, "energy.csv",
            {{"time_s", ts}, {"kinetic_j", ek}, {"potential_j", ep}, {"elastic_j", ee}, {"total_j", et}});
  PlotSpec ps;
  ps.title = "Column collapse without viscosity: energy (" + std::string(resolution_name(o.resolution)) + ")";
  ps.x_label = "time (s)";
  ps.y_label = "energy (J)";
  ps.series.push_back({"total", ts, et, 0x010101, false});
  ps.series.push_back({"potential", ts, ep, 0x1f77b4, false});
  ps.series.push_back({"kinetic", ts, ek, 0xd62728, false});
  write_plot(o, res, "energy.png", ps);
  return res;
}

// ---------------------------------------------------------------- Ritter's dam break

// Ritter (1892): depth h0 behind a dam at x = 0 removed at t = 0, a dry bed beyond.
// With c = sqrt(g h0): h = 4 / (9 g) (c - x / (2t))^2 for -c t < x < 2 c t, h0 behind, 0 ahead.
double ritter_depth(double h0, double x, double t) {
  const double c = std::sqrt(kG * h0);
  if (x <= -c * t) return h0;
  if (x >= 2 * c * t) return 0;
  const double q = c - x / (2 * t);
  return 4.0 / (9.0 * kG) * q * q;
}

ValidationResult ritter(const ValidateOptions& o) {
  ValidationResult res;
  res.name = "ritter";
  const double h0 = 0.1, dx = spacing_of(o.resolution, 0.02), L0 = 1.0, L1 = 2.5, W = 4 * dx;
  std::ostringstream t;
  t << "name = \"ritter\"\n[terrain]\ngenerator = \"plane\"\nsize = [" << num(L0 + L1) << ", " << num(W)
    << "]\ncells = [2, 2]\nslope = 0\n[boundary]\nedges = \"closed\"\neast = \"open\"\n[sim]\nduration = 1\n"
    << fluid_toml(o, dx, 2.0 * std::sqrt(kG * h0), 0.02);
  Run r(t.str(), o, res.name);
  const double x0 = r.m.terrain.x0(), y0 = r.m.terrain.y0(), xd = x0 + L0;  // the dam at xd
  fill(r, dx, x0, xd, y0, y0 + W, r.m.terrain.min_height() + h0);
  res.particles = r.s.p.size();
  res.spacing = dx;
  const double times[2] = {0.3, 0.6};  // t sqrt(g / h0) = 3 and 6
  std::vector<double> xs, model[2], exact[2];
  const double bin = 2 * dx;
  const int bins = static_cast<int>((L0 + L1) / bin);
  for (int b = 0; b < bins; ++b) xs.push_back(x0 + (b + 0.5) * bin - xd);
  // The front: the farthest bin whose depth is at least 5 % of h0, against the point
  // where Ritter's depth falls to 5 % of h0 (at 2 c t (1 - sqrt(0.05) 3/2): the ideal
  // front's own depth is zero, which no particle method can show).
  const double c = std::sqrt(kG * h0);
  auto depth_bins = [&](std::vector<double>& out) {
    std::vector<double> vol(bins, 0.0);
    const Particles& p = r.s.p;
    for (size_t k = 0; k < p.size(); ++k) {
      const int b = static_cast<int>((p.x[k] - x0) / bin);
      if (b >= 0 && b < bins) vol[b] += p.mass[k] / p.density[k];
    }
    out.clear();
    for (int b = 0; b < bins; ++b) out.push_back(vol[b] / (bin * W));
  };
  auto front_of = [&](const std::vector<double>& dep) {
    double f = -L0;
    for (int b = 0; b < bins; ++b)
      if (dep[b] >= 0.05 * h0) f = xs[b] + 0.5 * bin;
    return f;
  };
  const double front_factor = 1.0 - 1.5 * std::sqrt(0.05);  // Ritter: h = 0.05 h0 at x = 2 c t front_factor
  std::vector<double> ft, fm, fe, scratch;
  for (int q = 0; q < 2; ++q) {
    r.until(times[q], 0.01, [&] {
      if (r.s.time <= 0) return;
      depth_bins(scratch);
      ft.push_back(r.s.time);
      fm.push_back(front_of(scratch));
      fe.push_back(2 * c * r.s.time * front_factor);
    });
    depth_bins(model[q]);
    for (int b = 0; b < bins; ++b) exact[q].push_back(ritter_depth(h0, xs[b], times[q]));
  }
  r.record(res);
  for (int q = 0; q < 2; ++q) {
    const double tq = times[q];
    const double front = interp(ft, fm, tq), front_ref = 2 * c * tq * front_factor;
    res.checks.push_back({"front_t" + num(tq), "m", front, front_ref, 0.10 * front_ref, false});
    // The profile between the rarefaction's tail and the front point.
    double e2 = 0;
    int cnt = 0;
    for (int b = 0; b < bins; ++b)
      if (xs[b] > -c * tq && xs[b] < front_ref) {
        e2 += std::pow((model[q][b] - exact[q][b]) / h0, 2);
        ++cnt;
      }
    res.checks.push_back({"depth_rms_error_t" + num(tq), "fraction of h0", cnt ? std::sqrt(e2 / cnt) : NAN, 0, 0.10, true});
  }
  write_csv(o, res, "ritter.csv",
            {{"x_m", xs}, {"depth_model_t0.3", model[0]}, {"depth_ritter_t0.3", exact[0]}, {"depth_model_t0.6", model[1]},
             {"depth_ritter_t0.6", exact[1]}});
  write_csv(o, res, "ritter_front.csv", {{"time_s", ft}, {"front_model_m", fm}, {"front_ritter_m", fe}});
  PlotSpec ps;
  ps.title = "Ritter's dam break: depth at t = 0.3 and 0.6 s (" + std::string(resolution_name(o.resolution)) + ")";
  ps.x_label = "x from the dam (m)";
  ps.y_label = "depth (m)";
  ps.series.push_back({"Ritter t = 0.3 s", xs, exact[0], 0x010101, true});
  ps.series.push_back({"Ritter t = 0.6 s", xs, exact[1], 0x7f7f7f, true});
  ps.series.push_back({std::string(sph_model_name(o.model)) + " t = 0.3 s", xs, model[0], 0x1f77b4, false});
  ps.series.push_back({std::string(sph_model_name(o.model)) + " t = 0.6 s", xs, model[1], 0xd62728, false});
  write_plot(o, res, "ritter.png", ps);
  return res;
}

// ---------------------------------------------------------------- Manning uniform flow

// Uniform flow with Manning's n down an inclined plane (a wide channel, 8 dx between
// frictionless walls, q = 0.1 m^2/s) or a trapezoidal channel (a flat bed 0.1 m wide
// between banks of slope 1:1, Q = 0.01 m^3/s), of slope S. The reference is Manning's law taken strip by strip across the
// section, as the solvers apply it (each particle feels the stress of its own
// column: the acceleration g n^2 |u| u / d^(4/3) with d the column's depth normal to
// the bed), so that each strip of the uniform flow moves at
// u = (D cos b)^(2/3) sqrt(S) / n, D its vertical depth and b the bed's cross slope;
// on the plane that is Manning's (n q / sqrt S)^(3/5). The discharge enters through
// a buffer at the top: a lattice of the normal section (its cells below the normal
// level; a cell the bed or the level cuts is kept on a share of the columns equal to
// the part of it under water) moving down the bed at the discharge over the lattice
// area, kinematic for nb = 4 spacings (the kernel's support and more), then free.
// Depth and mean speed are the middle third's over the last second.
struct ManningChannel {
  double S;           // slope
  double bed = 0;     // trapezoid: the bed's width (m); 0: the plane
  double Q = 0;       // discharge (m^3/s)
  double width = 0;   // the terrain's width (m)
  double bank = 0;    // trapezoid: each bank's width and height (m)
  // The bed's height across the section above its lowest point, and cos of its cross slope.
  double bed_z(double xc) const {
    if (bed == 0) return 0;
    return std::clamp(std::abs(xc) - 0.5 * bed, 0.0, bank);
  }
  double bed_cos(double xc) const {
    return bed == 0 || std::abs(xc) <= 0.5 * bed || std::abs(xc) >= 0.5 * bed + bank ? 1.0 : std::sqrt(0.5);
  }
  // Flow area (m^2) and discharge (m^3/s) at a level (m above the bed's lowest point),
  // over 4,000 strips.
  void section(double level, double n, double& area, double& discharge) const {
    const int strips = 4000;
    const double w = width / strips;
    area = discharge = 0;
    for (int k = 0; k < strips; ++k) {
      const double xc = -0.5 * width + (k + 0.5) * w, D = std::max(level - bed_z(xc), 0.0);
      area += D * w;
      discharge += D * std::pow(D * bed_cos(xc), 2.0 / 3.0) * std::sqrt(S) / n * w;
    }
  }
  // The normal level for discharge Q (bisection).
  double normal_level(double n) const {
    double lo = 0, hi = 10;
    for (int k = 0; k < 80; ++k) {
      const double mid = 0.5 * (lo + hi);
      double a, q;
      section(mid, n, a, q);
      (q < Q ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  }
  // The level at which the flow area is `area` (bisection).
  double level_of_area(double area) const {
    double lo = 0, hi = 10;
    for (int k = 0; k < 80; ++k) {
      const double mid = 0.5 * (lo + hi);
      double a, q;
      section(mid, 1, a, q);
      (a < area ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  }
};

ValidationResult manning(const ValidateOptions& o, double S, bool trapezoid, const std::string& name) {
  ValidationResult res;
  res.name = name;
  // The plane: n = 0.02 (a smooth earth bed); the trapezoid: 0.013, a concrete lining
  // (at 0.02 and slope 0.01 its flow would be near critical, Froude 1.03, where a
  // 3 m reach cannot settle).
  const double n = trapezoid ? 0.013 : 0.02, L = 3.0;
  const double dx = spacing_of(o.resolution, 0.0125);
  ManningChannel ch;
  ch.S = S;
  if (trapezoid) {
    ch.bed = 0.1, ch.bank = 0.15, ch.width = ch.bed + 2 * ch.bank + 4 * dx;
    ch.Q = 0.01;
  } else {
    ch.width = 8 * dx;
    ch.Q = 0.1 * ch.width;  // q = 0.1 m^2/s
  }
  const double level = ch.normal_level(n);
  double area = 0, qcheck = 0;
  ch.section(level, n, area, qcheck);
  const double U = ch.Q / area;
  // Long enough for the front to leave and the flow to settle (its time scale U / (g S)).
  const double duration = L / U + std::max(3.0, 2.0 * U / (kG * S));
  std::ostringstream t;
  t << "name = \"" << name << "\"\n[terrain]\ngenerator = \"" << (trapezoid ? "channel" : "plane") << "\"\nsize = ["
    << num(ch.width) << ", " << num(L) << "]\ncells = [" << (trapezoid ? 2 * static_cast<int>(std::lround(ch.width / dx)) + 1 : 2)
    << ", 2]\nslope = " << num(S) << "\n";
  if (trapezoid) t << "depth = " << num(ch.bank) << "\nbed_width = " << num(ch.bed) << "\nbank_width = " << num(ch.bank) << "\n";
  t << "[boundary]\nedges = \"closed\"\nsouth = \"open\"\n[sim]\nduration = " << num(duration) << "\n"
    << fluid_toml(o, dx, 2 * U, 0.02) << "manning = " << num(n) << "\n";
  Run r(t.str(), o, name);
  const Heightfield& tr = r.m.terrain;
  const double x0 = tr.x0(), y1 = tr.y1(), xc0 = x0 + 0.5 * ch.width;
  const float rad = static_cast<float>(0.5 * dx), mass = r.m.sph.rest_density * particle_volume(rad);
  // The buffer's lattice sites across the section: lateral position, height above the
  // bed's lowest point, and the share of its cell under water (between bed and level).
  struct Site {
    double x, z, share;
  };
  std::vector<Site> sites;
  double lattice_area = 0;
  {
    const int across = static_cast<int>(std::lround(ch.width / dx));
    for (int i = 0; i < across; ++i) {
      const double xc = -0.5 * ch.width + (i + 0.5) * dx;
      // The share of the cell's width-averaged column under water, by sub-sampling.
      for (int k = 0; (k + 0.0) * dx < level; ++k) {
        const double za = k * dx, zb = (k + 1) * dx;
        double share = 0;
        for (int u = 0; u < 16; ++u) {
          const double bz = ch.bed_z(xc + ((u + 0.5) / 16 - 0.5) * dx);
          share += std::max(0.0, std::min(zb, level) - std::max(za, bz)) / dx / 16;
        }
        if (share <= 0) continue;
        // A particle's centre at least 0.45 dx above the bed under it.
        const double z = std::max(za + 0.5 * dx, ch.bed_z(xc) + 0.45 * dx);
        sites.push_back({xc, z, share});
        lattice_area += share * dx * dx;
      }
    }
  }
  const double Ub = ch.Q / lattice_area;  // the buffer's speed along the bed (m/s)
  const int nb = 4;
  const double y_top = y1 - 0.5 * dx;
  // The bed's height along the centreline, and the unit vector down the bed.
  auto bed_at = [&](double y) { return tr.height(static_cast<float>(xc0), static_cast<float>(y)); };
  const double cs = 1.0 / std::sqrt(1.0 + S * S);
  const Vec3 vb{0, static_cast<float>(-Ub * cs), static_cast<float>(-Ub * S * cs)};
  struct Member {
    int column;
    float x, z;  // lateral position; height above the bed's centreline
  };
  std::unordered_map<uint32_t, Member> buffer;
  int next_column = -(nb - 1);
  // Column c has travelled Ub t - c dx along the bed from the top slot.
  auto travelled = [&](int c) { return Ub * r.s.time - c * dx; };
  auto buffer_step = [&] {
    // New columns, each site kept where its share exceeds the column's pattern value.
    while (travelled(next_column) >= 0) {
      const int c = next_column++;
      const double yc = y_top - travelled(c) * cs;
      for (size_t k = 0; k < sites.size(); ++k) {
        const double u = std::fmod(0.6180339887 * double(k) + 0.7548776662 * double(c + 1000000), 1.0);
        if (sites[k].share <= u) continue;
        const Vec3 at{static_cast<float>(xc0 + sites[k].x), static_cast<float>(yc),
                      static_cast<float>(bed_at(yc) + sites[k].z)};
        buffer.emplace(r.s.next_id, Member{c, at.x, static_cast<float>(sites[k].z)});
        r.s.p.push(at, vb, rad, mass, r.s.next_id++);
        r.s.p.density.back() = hydrostatic_density(r.m, std::max(0.0, level - sites[k].z));
        ++r.s.counters.emitted;
        r.s.counters.volume_emitted += particle_volume(rad);
      }
    }
    // The buffer's particles move with it; past nb spacings they are free.
    Particles& p = r.s.p;
    const float y_free = static_cast<float>(y_top - (nb + 1) * dx);
    for (size_t k = 0; k < p.size(); ++k) {
      if (p.y[k] < y_free) continue;
      const auto m = buffer.find(p.id[k]);
      if (m == buffer.end()) continue;
      const double s = travelled(m->second.column);
      if (s >= nb * dx) {
        buffer.erase(m);
        continue;
      }
      const double yc = y_top - s * cs;
      p.x[k] = m->second.x;
      p.y[k] = static_cast<float>(yc);
      p.z[k] = static_cast<float>(bed_at(yc) + m->second.z);
      p.vx[k] = vb.x, p.vy[k] = vb.y, p.vz[k] = vb.z;
      p.density[k] = hydrostatic_density(r.m, std::max(0.0, level - m->second.z));
    }
  };
  res.spacing = dx;
  const double ya = tr.y0() + L / 3, yb = tr.y0() + 2 * L / 3;
  const double reach = (yb - ya) * std::sqrt(1.0 + S * S);
  std::vector<double> ts, levels, speed;
  size_t most = 0;
  // The middle third's flow area (particle volume m / rho over its length) as a level,
  // and its mean speed along the flow.
  auto measure = [&](double& lm, double& um) {
    const Particles& p = r.s.p;
    double vol = 0, flux = 0;
    for (size_t k = 0; k < p.size(); ++k)
      if (p.y[k] >= ya && p.y[k] < yb) {
        const double v = p.mass[k] / p.density[k];
        vol += v;
        flux += v * -(p.vy[k] * cs + p.vz[k] * S * cs);
      }
    lm = ch.level_of_area(vol / reach);
    um = vol > 0 ? flux / vol : 0;
  };
  // Along the flow over the last second: volume and flux in bins of 0.1 m.
  const int bins = static_cast<int>(std::lround(L / 0.1));
  std::vector<double> bin_vol(bins, 0.0), bin_flux(bins, 0.0);
  int along_samples = 0;
  auto along = [&] {
    const Particles& p = r.s.p;
    for (size_t k = 0; k < p.size(); ++k) {
      const int b = static_cast<int>((y1 - p.y[k]) / 0.1);
      if (b < 0 || b >= bins) continue;
      const double v = p.mass[k] / p.density[k];
      bin_vol[b] += v;
      bin_flux[b] += v * -(p.vy[k] * cs + p.vz[k] * S * cs);
    }
    ++along_samples;
  };
  double next_sample = 0;
  r.until(duration, 0, [&] {
    buffer_step();
    if (r.s.time < next_sample - 1e-12) return;
    next_sample += 0.1;
    if (r.s.time >= duration - 1.0) along();
    double lm, um;
    measure(lm, um);
    ts.push_back(r.s.time);
    levels.push_back(lm);
    speed.push_back(um);
    most = std::max(most, r.s.p.size());
  });
  r.record(res);
  res.particles = most;
  // The last second's means.
  double lm = 0, um = 0;
  int c = 0;
  for (size_t k = 0; k < ts.size(); ++k)
    if (ts[k] >= duration - 1.0) lm += levels[k], um += speed[k], ++c;
  lm /= std::max(c, 1);
  um /= std::max(c, 1);
  // The speed profile over the middle third, on the centreline: by height above the
  // bed, in layers of dx.
  std::vector<double> zl, ul;
  {
    const Particles& p = r.s.p;
    const int layers = static_cast<int>(2 * level / dx) + 2;
    std::vector<double> us(layers, 0.0);
    std::vector<int> cnt(layers, 0);
    for (size_t k = 0; k < p.size(); ++k)
      if (p.y[k] >= ya && p.y[k] < yb && std::abs(p.x[k] - xc0) <= 0.5 * std::max(ch.bed, ch.width)) {
        const double above = p.z[k] - tr.height(p.x[k], p.y[k]);
        const int l = std::clamp(static_cast<int>(above / dx), 0, layers - 1);
        us[l] += -(p.vy[k] * cs + p.vz[k] * S * cs);
        ++cnt[l];
      }
    for (int l = 0; l < layers; ++l)
      if (cnt[l]) zl.push_back((l + 0.5) * dx), ul.push_back(us[l] / cnt[l]);
  }
  write_csv(o, res, name + "_profile.csv", {{"height_above_bed_m", zl}, {"speed_m_s", ul}});
  {
    std::vector<double> xs, ds, us, fr;
    for (int b = 0; b < bins; ++b) {
      const double a = bin_vol[b] / (0.1 * std::sqrt(1.0 + S * S) * std::max(along_samples, 1));
      const double ub = bin_vol[b] > 0 ? bin_flux[b] / bin_vol[b] : 0;
      const double lb = ch.level_of_area(a);
      xs.push_back((b + 0.5) * 0.1);
      ds.push_back(lb);
      us.push_back(ub);
      // The Froude number of the section: U / sqrt(g A / T), T the top width.
      double a1, a2, q;
      ch.section(lb * 1.001 + 1e-9, 1, a2, q);
      ch.section(lb, 1, a1, q);
      const double top = (a2 - a1) / (lb * 0.001 + 1e-9);
      fr.push_back(a > 0 && top > 0 ? ub / std::sqrt(kG * a / top) : 0);
    }
    write_csv(o, res, name + "_along.csv",
              {{"distance_from_inlet_m", xs}, {"depth_m", ds}, {"speed_m_s", us}, {"froude", fr}});
  }
  res.checks.push_back({"normal_depth", "m", lm, level, 0.05 * level, false});
  res.checks.push_back({"mean_speed", "m/s", um, U, 0.05 * U, false});
  write_csv(o, res, name + ".csv",
            {{"time_s", ts}, {"depth_m", levels}, {"speed_m_s", speed},
             {"manning_depth_m", std::vector<double>(ts.size(), level)}, {"manning_speed_m_s", std::vector<double>(ts.size(), U)}});
  PlotSpec ps;
  ps.title = std::string(trapezoid ? "Trapezoidal channel" : "Uniform flow") + ", slope " + num(S) + ", n = " + num(n) +
             ": depth over the middle third (" + std::string(resolution_name(o.resolution)) + ")";
  ps.x_label = "time (s)";
  ps.y_label = "depth (m)";
  ps.series.push_back({"Manning's normal depth", ts, std::vector<double>(ts.size(), level), 0x010101, true});
  ps.series.push_back({std::string(sph_model_name(o.model)), ts, levels, 0x1f77b4, false});
  write_plot(o, res, name + ".png", ps);
  return res;
}

// ---------------------------------------------------------------- a lake filled by a spring

// A spring fills a paraboloid bowl; once the water settles its level (the top
// layer's centres plus a radius) against the level at which the bowl holds the
// emitted volume, from the terrain's hypsometry (the volume below a level, summed
// over a fine sampling of the bilinear terrain, solved by bisection).
ValidationResult lake_fill(const ValidateOptions& o) {
  ValidationResult res;
  res.name = "lake_fill";
  const double dx = spacing_of(o.resolution, 0.1), r = 0.5 * dx;
  const double emit_s = 5.0, settle_s = 10.0;
  const int count = static_cast<int>(std::lround(0.5 / std::pow(dx, 3)));  // 0.5 m^3
  std::ostringstream t;
  t << "name = \"lake_fill\"\n[terrain]\ngenerator = \"bowl\"\nsize = [4, 4]\ncells = [81, 81]\ndepth = 2.0\n"
    << "[boundary]\nedges = \"closed\"\n[sim]\nduration = " << num(emit_s + settle_s) << "\n"
    << fluid_toml(o, dx, std::sqrt(2 * kG * 1.0), 0.02) << "[[springs]]\nposition = [2, 2, 1.0]\nspread = 0.25\nrate = "
    << num(count / emit_s) << "\nradius = [" << num(r) << ", " << num(r) << "]\nmax_particles = " << count << "\n";
  Run run(t.str(), o, res.name);
  res.spacing = dx;
  std::vector<double> ts, level;
  const Heightfield& tr = run.m.terrain;
  run.until(emit_s + settle_s, 0.1, [&] {
    ts.push_back(run.s.time);
    level.push_back(surface_level(run.s.p, dx, r));
  });
  run.record(res);
  res.particles = run.s.p.size();
  // The hypsometry: the volume below level L over a 400 x 400 sampling.
  const double volume = run.s.counters.volume_emitted;
  auto below = [&](double L) {
    const int n = 400;
    const double ax = (tr.x1() - tr.x0()) / n, ay = (tr.y1() - tr.y0()) / n;
    double v = 0;
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double h = tr.height(static_cast<float>(tr.x0() + (i + 0.5) * ax), static_cast<float>(tr.y0() + (j + 0.5) * ay));
        v += std::max(0.0, L - h) * ax * ay;
      }
    return v;
  };
  double lo = tr.min_height(), hi = tr.max_height();
  for (int q = 0; q < 60; ++q) {
    const double mid = 0.5 * (lo + hi);
    (below(mid) < volume ? lo : hi) = mid;
  }
  const double ref = 0.5 * (lo + hi), depth_ref = ref - tr.min_height();
  const double model = level.empty() ? NAN : level.back();
  res.checks.push_back({"level_error", "fraction of the depth", std::abs(model - ref) / depth_ref, 0, 0.05, true});
  write_csv(o, res, "lake_fill.csv", {{"time_s", ts}, {"level_m", level}, {"hypsometry_level_m", std::vector<double>(ts.size(), ref)}});
  PlotSpec ps;
  ps.title = "A spring fills a bowl: water level (" + std::string(resolution_name(o.resolution)) + ")";
  ps.x_label = "time (s)";
  ps.y_label = "level (m)";
  ps.series.push_back({"level of the emitted volume (hypsometry)", ts, std::vector<double>(ts.size(), ref), 0x010101, true});
  ps.series.push_back({std::string(sph_model_name(o.model)), ts, level, 0x1f77b4, false});
  write_plot(o, res, "lake_fill.png", ps);
  return res;
}

struct CaseInfo {
  const char* name;
  const char* description;
  std::function<ValidationResult(const ValidateOptions&)> run;
};

const std::vector<CaseInfo>& cases() {
  static const std::vector<CaseInfo> c = {
      {"hydrostatic_tank", "water at rest in a closed box: pressure against depth, density error, settling",
       [](const ValidateOptions& o) { return hydrostatic("hydrostatic_tank", o, false); }},
      {"hydrostatic_bowl", "water at rest in a paraboloid bowl: pressure against depth, density error, settling",
       [](const ValidateOptions& o) { return hydrostatic("hydrostatic_bowl", o, true); }},
      {"column_collapse", "a water column a x 2a collapsing on a dry bed against Martin & Moyce (1952)", column_collapse},
      {"energy", "the column collapse without viscosity: the total energy must not rise", energy},
      {"ritter", "Ritter's dry-bed dam break in a long channel: front and depth profile at two times", ritter},
      {"lake_fill", "a spring fills a bowl: the settled level against the terrain's hypsometry", lake_fill},
      {"manning_0.01", "uniform flow down a plane of slope 0.01 against Manning's normal depth and speed",
       [](const ValidateOptions& o) { return manning(o, 0.01, false, "manning_0.01"); }},
      {"manning_0.05", "uniform flow down a plane of slope 0.05 against Manning's normal depth and speed",
       [](const ValidateOptions& o) { return manning(o, 0.05, false, "manning_0.05"); }},
      {"manning_0.1", "uniform flow down a plane of slope 0.1 against Manning's normal depth and speed",
       [](const ValidateOptions& o) { return manning(o, 0.1, false, "manning_0.1"); }},
      {"trapezoid_0.01", "uniform flow in a trapezoidal channel of slope 0.01 against Manning's law across the section",
       [](const ValidateOptions& o) { return manning(o, 0.01, true, "trapezoid_0.01"); }},
      {"trapezoid_0.05", "uniform flow in a trapezoidal channel of slope 0.05 against Manning's law across the section",
       [](const ValidateOptions& o) { return manning(o, 0.05, true, "trapezoid_0.05"); }},
  };
  return c;
}

}  // namespace

std::vector<std::string> validation_cases() {
  std::vector<std::string> v;
  for (const CaseInfo& c : cases()) v.push_back(c.name);
  return v;
}

std::string validation_case_description(const std::string& name) {
  for (const CaseInfo& c : cases())
    if (name == c.name) return c.description;
  return "";
}

void check_validation_case(const std::string& name) {
  std::string list;
  for (const CaseInfo& c : cases()) {
    if (name == c.name) return;
    list += (list.empty() ? "" : ", ") + std::string(c.name);
  }
  throw UserError("validate", "unknown case '" + name + "' (expected " + list + ")");
}

ValidationResult run_validation(const std::string& name, const ValidateOptions& o) {
  check_validation_case(name);
  for (const CaseInfo& c : cases())
    if (name == c.name) {
      ValidationResult r = c.run(o);
      r.description = c.description;
      r.model = sph_model_name(o.model);
      r.resolution = resolution_name(o.resolution);
      return r;
    }
  return {};  // not reached: check_validation_case threw
}

void write_validation_report(const std::vector<ValidationResult>& results, const std::string& dir) {
  const std::filesystem::path d(dir);
  write_atomic((d / "validation.json").string(), [&](std::ostream& out) {
    out << "{\"cases\": [";
    for (size_t q = 0; q < results.size(); ++q) {
      const ValidationResult& r = results[q];
      out << (q ? ", " : "") << "\n  {\"name\": \"" << r.name << "\", \"model\": \"" << r.model << "\", \"resolution\": \""
          << r.resolution << "\", \"spacing_m\": " << num(r.spacing) << ", \"particles\": " << r.particles
          << ", \"steps\": " << r.steps << ", \"simulated_s\": " << num(r.simulated_s) << ", \"wall_s\": " << num(r.wall_s)
          << ", \"pass\": " << (r.pass() ? "true" : "false") << ", \"solver\": {";
      for (size_t c = 0; c < r.solver.size(); ++c)
        out << (c ? ", " : "") << "\"" << r.solver[c].first << "\": " << num(r.solver[c].second);
      out << "}, \"checks\": [";
      for (size_t c = 0; c < r.checks.size(); ++c) {
        const ValidationCheck& k = r.checks[c];
        out << (c ? ", " : "") << "{\"name\": \"" << k.name << "\", \"unit\": \"" << k.unit << "\", \"value\": "
            << (std::isfinite(k.value) ? num(k.value) : "null") << ", \"reference\": " << num(k.reference)
            << ", \"tolerance\": " << num(k.tolerance) << ", \"bound\": " << (k.bound ? "true" : "false")
            << ", \"pass\": " << (k.pass() ? "true" : "false") << "}";
      }
      out << "]}";
    }
    out << "\n]}\n";
  });
  write_atomic((d / "validation.md").string(), [&](std::ostream& out) {
    out << "| case | model | resolution | dx (m) | particles | check | value | target | pass | wall (s) |\n";
    out << "|---|---|---|---|---|---|---|---|---|---|\n";
    for (const ValidationResult& r : results)
      for (const ValidationCheck& k : r.checks) {
        char v[64], tgt[96];
        std::snprintf(v, sizeof v, "%.4g", k.value);
        if (k.bound) std::snprintf(tgt, sizeof tgt, "<= %.4g", k.tolerance);
        else std::snprintf(tgt, sizeof tgt, "%.4g +- %.3g", k.reference, k.tolerance);
        out << "| " << r.name << " | " << r.model << " | " << r.resolution << " | " << num(r.spacing) << " | "
            << r.particles << " | " << k.name << " | " << v << " | " << tgt << " | " << (k.pass() ? "yes" : "**no**")
            << " | " << num(std::round(r.wall_s * 10) / 10) << " |\n";
      }
  });
}

}  // namespace rivulet
