#include "rivulet/core.h"

#include <omp.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace rivulet {

static uint64_t splitmix64(uint64_t& x) {
  uint64_t z = (x += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

Rng::Rng(uint64_t seed) {
  uint64_t x = seed;
  for (auto& s : s_) s = splitmix64(x);
}

static inline uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

uint64_t Rng::next_u64() {
  // xoshiro256** step.
  const uint64_t result = rotl(s_[1] * 5, 7) * 9;
  const uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = rotl(s_[3], 45);
  return result;
}

double Rng::uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }

uint64_t mix_seed(uint64_t a, uint64_t b) {
  uint64_t x = a ^ (b * 0xD1B54A32D192ED03ull);
  return splitmix64(x);
}

double next_due(double next, double interval, double t) {
  next += interval;  // the usual case, a step shorter than the interval: one addition
  // A step spanning many intervals skips them at once; rounding may leave the
  // product one interval short.
  if (next <= t + 1e-9) next += std::ceil((t + 1e-9 - next) / interval) * interval;
  if (next <= t + 1e-9) next += interval;
  return next;
}

void set_thread_count(int threads) {
  omp_set_num_threads(threads > 0 ? threads : omp_get_num_procs());
}

int thread_count() { return omp_get_max_threads(); }

double machine_memory_bytes() {
  const double pages = static_cast<double>(sysconf(_SC_PHYS_PAGES)), page = static_cast<double>(sysconf(_SC_PAGESIZE));
  return pages > 0 && page > 0 ? pages * page : 0.0;
}

namespace {
double g_memory_limit = 0;  // set_memory_limit(); 0: the default
WarningHandler g_warning = nullptr;  // set_warning_handler(); nullptr: stderr
}  // namespace

void set_warning_handler(WarningHandler handler) { g_warning = handler; }

void warn(const std::string& message) {
  if (g_warning) {
    g_warning(message);
    return;
  }
  std::fprintf(stderr, "rivulet: warning: %s\n", message.c_str());
  std::fflush(stderr);
}

double memory_limit() {
  if (g_memory_limit > 0) return g_memory_limit;
  const double machine = machine_memory_bytes();
  return machine > 0 ? 0.5 * machine : 1e300;
}

void set_memory_limit(double bytes) { g_memory_limit = bytes > 0 ? bytes : 0; }

std::string format_bytes(double bytes) {
  char b[48];
  if (bytes < 1e6) std::snprintf(b, sizeof b, "%.0f kB", bytes / 1e3);
  else if (bytes < 1e9) std::snprintf(b, sizeof b, "%.1f MB", bytes / 1e6);
  else std::snprintf(b, sizeof b, "%.2f GB", bytes / 1e9);
  return b;
}

std::string memory_limit_text() {
  if (g_memory_limit > 0) return "--max-memory " + format_bytes(g_memory_limit);
  return "half of this machine's " + format_bytes(machine_memory_bytes());
}

double particle_limit() {
  const double n = memory_limit() / kBytesPerParticleBound;
  return g_memory_limit > 0 ? n : std::max(1e6, n);
}

bool parse_byte_size(const std::string& text, double& bytes) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || !std::isfinite(v) || v <= 0) return false;
  std::string unit(end);
  for (char& c : unit) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (unit.size() >= 2 && unit.compare(unit.size() - 2, 2, "IB") == 0) unit.resize(unit.size() - 2);
  else if (unit.size() >= 2 && unit.back() == 'B') unit.pop_back();
  double scale = 1;
  if (unit == "K") scale = 1024.0;
  else if (unit == "M") scale = 1024.0 * 1024;
  else if (unit == "G") scale = 1024.0 * 1024 * 1024;
  else if (unit == "T") scale = 1024.0 * 1024 * 1024 * 1024;
  else if (!unit.empty() && unit != "B") return false;
  bytes = v * scale;
  return std::isfinite(bytes);
}

// VmHWM of /proc/self/status: the process's own peak. getrusage's ru_maxrss is kept
// across exec, so a process started by a large parent reported the parent's peak.
double peak_rss_mb() {
  if (std::FILE* f = std::fopen("/proc/self/status", "r")) {
    char line[256];
    double kb = -1;
    while (std::fgets(line, sizeof line, f))
      if (std::sscanf(line, "VmHWM: %lf kB", &kb) == 1) break;
    std::fclose(f);
    if (kb >= 0) return kb / 1024.0;
  }
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) / 1024.0;
}

}  // namespace rivulet
