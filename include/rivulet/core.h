// rivulet core: small vector maths, errors, seeded random numbers, timers, parallel loops.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace rivulet {

/// The library's version ("0.1.0"; the project's VERSION in CMakeLists.txt, its one place).
const char* version();
/// The git commit the library was built from: 12 hex digits, with "+dirty" when the
/// tracked files differed from it, or "unknown" when built outside a git checkout.
const char* build_commit();

/// A 3-vector of floats (m, m/s or m/s^2 depending on use). x east, y north, z up.
struct Vec3 {
  float x = 0, y = 0, z = 0;
};
inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator*(float s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline Vec3 operator*(Vec3 a, float s) { return {s * a.x, s * a.y, s * a.z}; }
inline float dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline float length(Vec3 a) { return std::sqrt(dot(a, a)); }
inline Vec3 cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline Vec3 normalize(Vec3 a) {
  float l = length(a);
  return l > 0 ? (1.0f / l) * a : Vec3{};
}

/// A mistake in the user's input (scene key, raster, value). The CLI prints
/// `rivulet: error: <where>: <what>` and exits with status 2.
class UserError : public std::runtime_error {
 public:
  /// where: "file:line", "file" or "--set key"; what: the problem and what is expected.
  UserError(std::string where, const std::string& what)
      : std::runtime_error(where.empty() ? what : where + ": " + what), where_(std::move(where)) {}
  /// The location part of the message ("" when none).
  const std::string& where() const { return where_; }

 private:
  std::string where_;
};

/// Where the library's warnings go (a NaN height taken as nodata, non-finite particles
/// removed, ...): by default stderr as "rivulet: warning: MESSAGE"; a program may
/// collect or silence them. Set it before a run, not during one.
using WarningHandler = void (*)(const std::string& message);
/// nullptr restores the default.
void set_warning_handler(WarningHandler handler);
/// Passes a warning to the handler.
void warn(const std::string& message);

/// A program or resource outside rivulet failed (ffmpeg, the file system): not bad
/// input and not a bug. The command line prints it as an error with exit status 1.
class ExternalError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Deterministic 64-bit generator (splitmix64 seeding a xoshiro256**-style state).
class Rng {
 public:
  /// seed: any 64-bit value; equal seeds give equal sequences on every platform.
  explicit Rng(uint64_t seed = 1);
  /// Uniform 64-bit integer.
  uint64_t next_u64();
  /// Uniform in [0, 1).
  double uniform();
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

 private:
  uint64_t s_[4];
};

/// Mixes two 64-bit values into one seed (for per-spring streams).
uint64_t mix_seed(uint64_t a, uint64_t b);

/// When an output every `interval` seconds falls due next, given that it was due at
/// `next` and time has reached `t` >= next - 1e-9 (s): the first of next + interval,
/// next + 2 interval, ... past t + 1e-9. Constant time, however many intervals one
/// step spans.
double next_due(double next, double interval, double t);

/// Wall-clock stopwatch in milliseconds.
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  /// Milliseconds since construction or the last restart.
  double ms() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_)
        .count();
  }
  void restart() { start_ = std::chrono::steady_clock::now(); }

 private:
  std::chrono::steady_clock::time_point start_;
};

/// Sets the number of worker threads for all parallel loops (0: all cores).
void set_thread_count(int threads);
/// The number of worker threads parallel loops use.
int thread_count();
/// Chunk of the static schedule every per-particle loop uses for n particles: one
/// chunk per thread, a multiple of 64 elements. The same n gives every loop the same
/// particle-to-thread map (a particle's data stays in one core's cache). With the
/// particles in bin order, a thread's chunk is a slab of the domain (across y), so the
/// pair passes read few particles of another thread's chunk, and the loops that then
/// write the particles seldom write a line another core holds: with four chunks per
/// thread the integration loops took up to twice as long on two threads.
inline int loop_chunk(size_t n) {
  const size_t parts = static_cast<size_t>(thread_count() > 0 ? thread_count() : 1);
  const size_t c = std::max<size_t>(1, (n + parts - 1) / parts);
  return static_cast<int>(((c + 63) / 64) * 64);
}

/// Peak resident set size of this process in MiB.
double peak_rss_mb();
/// This machine's physical memory (bytes); 0 when unknown.
double machine_memory_bytes();
/// The memory a run may plan for (bytes): set_memory_limit()'s (--max-memory), or by
/// default half of this machine's memory (1e300 when that is unknown).
double memory_limit();
/// Sets memory_limit() (bytes > 0); 0 restores the default. Before the model is built:
/// the raster and source checks read it.
void set_memory_limit(double bytes);
/// Where memory_limit() comes from, for messages: "--max-memory (2.00 GB)" or "half
/// of this machine's 24.0 GB".
std::string memory_limit_text();
/// Most particles a run may ask for: memory_limit() at kBytesPerParticleBound bytes
/// each (the fluid models' state and workspace are 150-260 bytes a particle); by
/// default never fewer than a million.
inline constexpr double kBytesPerParticleBound = 300;
double particle_limit();
/// A size for messages: "512 kB", "10.0 MB", "2.15 GB" (powers of 1000).
std::string format_bytes(double bytes);
/// Parses a size in bytes: a number with an optional unit K, M, G or T (powers of
/// 1024, an optional B or iB after them: 512M, 8GB, 1.5GiB). False when it is not one.
bool parse_byte_size(const std::string& text, double& bytes);

}  // namespace rivulet
