// libFuzzer harness: the scene parser with --set overrides (parse_scene).
// The input is a scene's TOML text, then optionally a line "%%" and one override
// "key=value" per line (at most 8). A UserError is the parser's answer to a bad
// scene; anything else (a crash, a sanitizer report, another exception) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "rivulet/core.h"
#include "rivulet/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  std::string text = input;
  std::vector<std::string> sets;
  if (const size_t sep = input.find("\n%%\n"); sep != std::string::npos) {
    text = input.substr(0, sep + 1);
    size_t at = sep + 4;
    while (at <= input.size() && sets.size() < 8) {
      const size_t nl = std::min(input.find('\n', at), input.size());
      if (nl > at) sets.push_back(input.substr(at, nl - at));
      at = nl + 1;
    }
  }
  try {
    // Relative paths (flood.places_file) resolve in a directory that does not exist.
    rivulet::parse_scene(text, "fuzz.toml", "/nonexistent/rivulet-fuzz", sets);
  } catch (const rivulet::UserError&) {
  }
  return 0;
}
