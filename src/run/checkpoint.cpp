#include "run/checkpoint.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "rivulet/archive.h"
#include "rivulet/io.h"

namespace rivulet {

namespace {

namespace fs = std::filesystem;

constexpr char kMagic[] = "rivulet checkpoint\n";
constexpr uint32_t kFormat = 2;  // 2: the places' wet duration

// The layout of the plain records the state holds: a build that changed one cannot
// read another's checkpoints.
uint64_t layout() {
  const uint64_t sizes[] = {sizeof(Counters), sizeof(SpringState), sizeof(HydrographState), sizeof(Rng),
                            sizeof(State::timing_ms), kFormat};
  return fnv1a(sizes, sizeof sizes);
}

std::string path_of(const std::string& dir) { return (fs::path(dir) / kCheckpointFile).string(); }

void put_head(ArchiveWriter& a, const CheckpointHead& h) {
  a.tag("head");
  a.str(h.request);
  a.pod(h.fingerprint);
  a.pod<uint64_t>(h.files.size());
  for (const std::string& f : h.files) a.str(f);
  a.pod(h.next_frame), a.pod(h.next_checkpoint), a.pod(h.written);
}

CheckpointHead get_head(ArchiveReader& a) {
  CheckpointHead h;
  a.tag("head");
  a.str(h.request);
  a.pod(h.fingerprint);
  for (uint64_t k = 0, n = a.get<uint64_t>(); k < n; ++k) h.files.push_back(a.str());
  a.pod(h.next_frame), a.pod(h.next_checkpoint), a.pod(h.written);
  return h;
}

// The bytes after the magic, version and layout, up to the checksum.
ArchiveReader body(const std::string& bytes, const std::string& dir) {
  ArchiveReader a(bytes, path_of(dir));
  std::string magic(sizeof kMagic - 1, '\0');
  for (char& c : magic) a.pod(c);
  a.get<uint32_t>();
  a.get<uint64_t>();
  return a;
}

}  // namespace

uint64_t model_fingerprint(const Model& m) {
  const Heightfield& t = m.terrain;
  const double grid[] = {double(t.nx()), double(t.ny()), t.x0(), t.y0(), t.dx(), t.dy()};
  uint64_t h = fnv1a(grid, sizeof grid);
  h = fnv1a(t.heights().data(), t.heights().size() * sizeof(float), h);
  h = fnv1a(m.name.data(), m.name.size(), h);
  const uint64_t counts[] = {m.seed, m.springs.size(), m.hydrographs.size(), m.dams.size(), m.places.size(),
                             static_cast<uint64_t>(m.sph.model)};
  return fnv1a(counts, sizeof counts, h);
}

void write_checkpoint(const std::string& dir, const CheckpointHead& head, const State& s, const Workspace& w,
                      const std::vector<std::unique_ptr<OutputSink>>& sinks) {
  ArchiveWriter a;
  for (const char* c = kMagic; *c; ++c) a.pod(*c);
  a.pod(kFormat);
  a.pod(layout());
  put_head(a, head);
  save_state(a, s);
  save_workspace(a, w);
  for (const auto& k : sinks) {
    a.tag(k->name());
    k->save(a);
  }
  a.tag("end");
  const uint64_t sum = fnv1a(a.data().data(), a.data().size());
  write_atomic(path_of(dir), [&](std::ostream& out) {
    out.write(a.data().data(), static_cast<std::streamsize>(a.data().size()));
    out.write(reinterpret_cast<const char*>(&sum), sizeof sum);
  }, true);
}

std::string read_checkpoint_bytes(const std::string& dir) {
  const std::string path = path_of(dir);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    if (fs::is_regular_file(fs::path(dir) / "summary.json", ec))
      throw UserError(dir, "its run has ended (summary.json) and left no checkpoint to go on from (a run keeps "
                           "one only with --checkpoint-interval, and not once it ends ok): nothing to resume");
    throw UserError(path, "no checkpoint here: expected the output directory of a run started with "
                          "--checkpoint-interval that has written one");
  }
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  if (!in.good() && !in.eof()) throw UserError(path, "cannot read the checkpoint");
  std::string bytes = ss.str();
  const size_t head = sizeof kMagic - 1;
  if (bytes.size() < head + sizeof(uint32_t) + 2 * sizeof(uint64_t) || bytes.compare(0, head, kMagic) != 0)
    throw UserError(path, "not a rivulet checkpoint");
  uint32_t format = 0;
  uint64_t lay = 0, sum = 0;
  std::memcpy(&format, bytes.data() + head, sizeof format);
  std::memcpy(&lay, bytes.data() + head + sizeof format, sizeof lay);
  if (format != kFormat || lay != layout())
    throw UserError(path, "a checkpoint of another rivulet build (format " + std::to_string(format) +
                              "); resume it with the build that wrote it");
  std::memcpy(&sum, bytes.data() + bytes.size() - sizeof sum, sizeof sum);
  bytes.resize(bytes.size() - sizeof sum);
  if (fnv1a(bytes.data(), bytes.size()) != sum)
    throw UserError(path, "damaged checkpoint: its checksum does not match its contents");
  return bytes;
}

CheckpointHead read_checkpoint_head(const std::string& bytes, const std::string& dir) {
  ArchiveReader a = body(bytes, dir);
  return get_head(a);
}

CheckpointHead load_checkpoint(const std::string& bytes, const std::string& dir, const Model& m, State& s,
                               Workspace& w, const std::vector<std::unique_ptr<OutputSink>>& sinks) {
  ArchiveReader a = body(bytes, dir);
  CheckpointHead h = get_head(a);
  if (h.fingerprint != model_fingerprint(m))
    throw UserError(path_of(dir), "the scene's model is not the one this checkpoint was taken of (its terrain, "
                                  "name, seed, sources, dams or places changed); resume needs the same inputs");
  load_state(a, s);
  load_workspace(a, m, w);
  for (const auto& k : sinks) {
    a.tag(k->name());
    k->load(a);
  }
  a.tag("end");
  if (!a.done()) a.fail("bytes after its end");
  return h;
}

}  // namespace rivulet
