// rivulet output: VTK particle files and atomic file writing.
#pragma once

#include <functional>
#include <ostream>
#include <string>

#include "rivulet/state.h"

namespace rivulet {

/// Writes a file atomically: `fill` writes to a temporary name beside `path`, which is
/// renamed over `path` only when everything was written. Throws UserError on failure.
void write_atomic(const std::string& path, const std::function<void(std::ostream&)>& fill,
                  bool binary = false);

/// VTK XML PolyData (.vtp) of the particles: points and the arrays velocity, radius,
/// density, pressure, flags (bit 0 frozen, bit 1 touched the terrain), id.
void write_vtp(const std::string& path, const Particles& p);

}  // namespace rivulet
