// rivulet scenes: strict TOML scene files, the built-in scenes and --set overrides.
#pragma once

#include <string>
#include <vector>

#include "rivulet/model.h"

namespace rivulet {

/// Parses a scene from TOML text. source names the text in messages ("cascade.toml");
/// source_dir resolves relative paths. overrides are "key=value" strings applied on
/// top of the text (value in TOML syntax; a bare word is taken as a string).
/// Every unknown key, wrong type or out-of-range value throws UserError with
/// "source:line" (or "--set key") and the key.
SceneSettings parse_scene(const std::string& text, const std::string& source,
                          const std::string& source_dir,
                          const std::vector<std::string>& overrides = {});

/// A scene's TOML text, its name in messages and the directory its relative paths
/// start from, as load_scene() reads them.
struct SceneSource {
  std::string text, source, dir;
};
/// Reads a scene by built-in name ("cascade") or by path to a .toml file; throws
/// UserError when it is neither.
SceneSource read_scene_source(const std::string& name_or_path);

/// Loads a scene by built-in name ("cascade") or by path to a .toml file.
SceneSettings load_scene(const std::string& name_or_path,
                         const std::vector<std::string>& overrides = {});

/// A built-in scene: its name and TOML text.
struct SceneEntry {
  std::string name, description;
};
/// The built-in scenes with their descriptions, sorted by name.
std::vector<SceneEntry> list_scenes();

/// Builds the model of parsed settings, turning settings errors into UserErrors that
/// name the file and line of the key.
Model model_of_scene(const SceneSettings& s);

/// Loads the scene and builds its model (model_of_scene()).
Model load_model(const std::string& name_or_path, const std::vector<std::string>& overrides = {});

}  // namespace rivulet
