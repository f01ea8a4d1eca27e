// The run's claim on its output directory: manifest.txt lists what a run wrote, so
// that a second run into the same directory neither mixes its files with the first's
// (a video of old and new frames, a .pvd missing half its .vtp files) nor removes
// anything it did not write.
//
// The manifest's lines: "status running" while the run is under way (a killed run
// leaves it so), "status done" once it ended; "keep PATH" for each file that was in
// the directory before the run (never removed); "file PATH" for each file it wrote.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "rivulet/io.h"
#include "rivulet/run.h"
#include "run/checkpoint.h"

namespace rivulet {

namespace fs = std::filesystem;

namespace {

constexpr const char* kManifest = "manifest.txt";

struct Manifest {
  bool done = false;
  std::set<std::string> keep, files;
};

// Every regular file under dir, relative to it, but the manifest.
std::set<std::string> files_under(const fs::path& dir) {
  std::set<std::string> out;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec) && !it->is_symlink(ec)) continue;
    const std::string rel = fs::relative(it->path(), dir, ec).generic_string();
    if (!ec && rel != kManifest) out.insert(rel);
  }
  return out;
}

// A path the manifest may name: relative, inside the directory.
bool inside(const std::string& rel) {
  const fs::path p(rel);
  if (rel.empty() || p.is_absolute()) return false;
  for (const auto& part : p)
    if (part == "..") return false;
  return true;
}

Manifest read_manifest(const fs::path& path) {
  Manifest m;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line == "status done") m.done = true;
    if (line.rfind("keep ", 0) == 0 && inside(line.substr(5))) m.keep.insert(line.substr(5));
    if (line.rfind("file ", 0) == 0 && inside(line.substr(5))) m.files.insert(line.substr(5));
  }
  return m;
}

void write_manifest(const fs::path& dir, const Manifest& m) {
  write_atomic((dir / kManifest).string(), [&](std::ostream& out) {
    out << "# rivulet: the files of the run in this directory (keep: there before it)\n"
        << "status " << (m.done ? "done" : "running") << "\n";
    for (const std::string& k : m.keep) out << "keep " << k << "\n";
    for (const std::string& f : m.files) out << "file " << f << "\n";
  });
}

// Removes the empty directories under dir, deepest first (not dir itself).
void remove_empty_dirs(const fs::path& dir) {
  std::vector<fs::path> dirs;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_directory(ec)) dirs.push_back(it->path());
  std::sort(dirs.begin(), dirs.end(), [](const fs::path& a, const fs::path& b) { return a.native().size() > b.native().size(); });
  for (const fs::path& d : dirs)
    if (fs::is_empty(d, ec)) fs::remove(d, ec);
}

// The files a run wrote before runs kept a manifest: summary.json, the .pvd indexes,
// the video and ffmpeg's log at the top, and the run's subdirectories.
std::set<std::string> legacy_run_files(const std::set<std::string>& present) {
  std::set<std::string> out;
  for (const std::string& f : present) {
    const fs::path p(f);
    const std::string first = p.begin()->string();
    const bool top = std::next(p.begin()) == p.end();
    if (top ? (f == "summary.json" || f == "ffmpeg.log" || p.extension() == ".pvd" || p.extension() == ".mp4")
            : (first == "particles" || first == "frames" || first == "flood" || first == "carpet"))
      out.insert(f);
  }
  return out;
}

}  // namespace

void claim_output_dir(const std::string& d, bool overwrite) {
  const fs::path dir(d);
  std::set<std::string> present = files_under(dir);
  const bool has_manifest = fs::exists(dir / kManifest);
  if (has_manifest || present.count("summary.json")) {
    if (!overwrite)
      throw UserError(d, std::string("holds the files of an earlier run (") + (has_manifest ? kManifest : "summary.json") +
                             "); expected an empty directory, another --out, or --overwrite to remove that "
                             "run's files first");
    std::set<std::string> remove;
    if (has_manifest) {
      const Manifest old = read_manifest(dir / kManifest);
      if (old.done) {
        remove = old.files;
      } else {  // a run that did not end: everything but what was there before it
        for (const std::string& f : present)
          if (!old.keep.count(f)) remove.insert(f);
      }
    } else {
      remove = legacy_run_files(present);
    }
    std::error_code ec;
    for (const std::string& f : remove) {
      fs::remove(dir / f, ec);
      if (ec && fs::exists(dir / f))
        throw UserError((dir / f).string(), "cannot remove the earlier run's file: " + ec.message());
    }
    fs::remove(dir / kManifest, ec);
    remove_empty_dirs(dir);
    present = files_under(dir);
  }
  Manifest m;
  m.keep = present;
  write_manifest(dir, m);
}

void finish_manifest(const std::string& d) {
  const fs::path dir(d);
  Manifest m = read_manifest(dir / kManifest);
  m.done = true;
  m.files.clear();
  for (const std::string& f : files_under(dir))
    if (!m.keep.count(f)) m.files.insert(f);
  write_manifest(dir, m);
}

std::vector<std::string> run_files(const std::string& d) {
  const fs::path dir(d);
  const Manifest m = read_manifest(dir / kManifest);
  std::vector<std::string> out;
  for (const std::string& f : files_under(dir))
    if (!m.keep.count(f) && f != kCheckpointFile) out.push_back(f);
  return out;
}

void reopen_output_dir(const std::string& d, const std::vector<std::string>& files) {
  const fs::path dir(d);
  if (!fs::exists(dir / kManifest))
    throw UserError(d, std::string("holds no ") + kManifest + " of the run to resume (expected the output directory of that run)");
  Manifest m = read_manifest(dir / kManifest);
  const std::set<std::string> at_checkpoint(files.begin(), files.end());
  std::error_code ec;
  for (const std::string& f : files_under(dir)) {
    if (m.keep.count(f) || at_checkpoint.count(f) || f == kCheckpointFile) continue;
    fs::remove(dir / f, ec);  // written after the checkpoint: the resumed run writes it again
    if (ec && fs::exists(dir / f)) throw UserError((dir / f).string(), "cannot remove a file written after the checkpoint: " + ec.message());
  }
  m.done = false;
  m.files.clear();
  write_manifest(dir, m);
}

}  // namespace rivulet
