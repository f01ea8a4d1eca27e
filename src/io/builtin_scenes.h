// The scenes/*.toml files compiled into the binary.
#pragma once

#include <string>
#include <vector>

namespace rivulet {

struct BuiltinScene {
  const char* name;
  const char* text;
};

/// All built-in scenes, sorted by name.
const std::vector<BuiltinScene>& builtin_scenes();

}  // namespace rivulet
