// rivulet synthetic scenes: point sets and whole step scenes of any size, for the
// benchmarks (docs/benchmarks.md).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rivulet/model.h"
#include "rivulet/state.h"

namespace rivulet {

/// The two workloads of the benchmarks, both at a particle spacing of 1 m.
enum class SyntheticLayout {
  river,  ///< a layer one to three particles deep on a wavy incline (the paper's case)
  dense,  ///< a jittered cubic block of water
};

const char* synthetic_layout_name(SyntheticLayout l);

/// Neighbour cut-off (m) that gives about 20 neighbours per particle in the river
/// layer and about 30 in the dense block.
float synthetic_radius(SyntheticLayout l);

/// n points of the layout, deterministic for the seed.
void synthetic_points(SyntheticLayout l, size_t n, uint64_t seed, std::vector<float>& x,
                      std::vector<float>& y, std::vector<float>& z);

/// A whole scene of n particles placed as synthetic_points() does, on terrain that
/// carries them: the river layer flowing down its incline, the block standing on a
/// flat floor in a walled basin. SPH support h = synthetic_radius(), so the neighbour
/// counts match.
struct SyntheticScene {
  Model model;
  State state;
};
SyntheticScene make_synthetic_scene(SyntheticLayout l, size_t n, uint64_t seed = 1);

/// Parses "river-20k", "dense-1m", "river-5000" (k = 1000, m = 1000000). False when
/// the name is not of that form.
bool parse_synthetic_name(const std::string& name, SyntheticLayout& l, size_t& n);

}  // namespace rivulet
