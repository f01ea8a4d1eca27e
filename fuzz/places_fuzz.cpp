// libFuzzer harness: the GeoJSON places reader (read_places_geojson, flood.places_file).
// The input is the file's bytes. A UserError is the reader's answer to a bad file;
// anything else (a crash, a sanitizer report, another exception) is a finding.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

#include "rivulet/core.h"
#include "rivulet/io.h"

namespace {

// One file per fuzzing process, rewritten for every input.
const std::string& places_path() {
  static const std::string path = (std::filesystem::temp_directory_path() /
                                   ("rivulet-fuzz-places-" + std::to_string(getpid()) + ".geojson"))
                                      .string();
  return path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = places_path();
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) __builtin_trap();
  if (size && std::fwrite(data, 1, size, f) != size) __builtin_trap();
  std::fclose(f);
  try {
    rivulet::read_places_geojson(path, rivulet::Coords::map);
  } catch (const rivulet::UserError&) {
  }
  std::remove(path.c_str());
  return 0;
}
