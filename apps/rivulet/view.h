// `rivulet view`: the interactive viewer.
#pragma once

#include <string>
#include <vector>

/// Opens a window on the scene and runs it until closed. `script` runs commands
/// separated by ';' (step N, run N, pause, spring X Y, toggle NAME, screenshot FILE,
/// quit), one per frame, for tests and demos. Returns the exit status.
int cmd_view(const std::string& scene, const std::vector<std::string>& sets, const std::string& script);
