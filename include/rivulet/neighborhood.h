// rivulet neighbourhood: the one neighbour structure every pass over particle pairs
// reads (SPH sums, collisions, any solver's passes), whichever search built it, and
// its upkeep as a Verlet list over the steps.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <vector>

#include "rivulet/neighbors.h"
#include "rivulet/state.h"

namespace rivulet {

/// The neighbours of every particle, in one of two forms: the bins of the exact
/// sorted search (the particles in bin order, groups of eight against ranges of
/// candidates) or rows (NeighborList, from any method). Passes do not look at the
/// form: they are written once, as a pair-pass template over a terms functor
/// (src/neighbors/pair_pass.h), and it walks whichever form is held.
class Neighborhood {
 public:
  enum class Form : uint8_t { none, bins, rows };
  Form form() const { return form_; }
  /// Points it covers (0 when none).
  size_t size() const { return form_ == Form::bins ? bins_.n : form_ == Form::rows ? rows_.rows() : 0; }
  const NeighborBins& bins() const { return bins_; }
  const NeighborList& rows() const { return rows_; }
  /// The bins to build into; the neighbourhood holds bins from now on.
  NeighborBins& use_bins();
  /// The rows to build into; the neighbourhood holds rows from now on (the bins'
  /// storage is kept for the next bins).
  NeighborList& use_rows();
  /// Holds these rows (tests, and callers with a list of their own).
  void set_rows(NeighborList rows);
  size_t bytes() const;  ///< memory held (capacity)
  /// Every array of the form held, for a checkpoint.
  void save(ArchiveWriter& a) const;
  /// Reads back what save() wrote; throws UserError on a damaged archive.
  void load(ArchiveReader& a);

 private:
  Form form_ = Form::none;
  NeighborBins bins_;
  NeighborList rows_;
};

/// Scratch of the passes over pairs, owned by the caller (one per workspace): no pass
/// keeps buffers of its own.
struct PassScratch {
  std::vector<float> floats;                  ///< per particle: the SPH forces' factors, the collisions' impulses
  std::vector<std::vector<uint32_t>> kept;    ///< per thread: a group's sifted candidates
  std::vector<uint64_t> counts;               ///< per thread, a cache line apart: counts a pass sums
  /// At least n floats.
  float* floats_for(size_t n) {
    if (floats.size() < n) floats.resize(n);
    return floats.data();
  }
  size_t bytes() const;
};

/// How the neighbourhood is kept over the steps.
struct VerletSettings {
  NeighborMethod method = NeighborMethod::sorted;
  float radius = 1;   ///< cut-off the passes need (m): sph.h
  float dt_skin = 0;  ///< step the skins cover (s): the fixed step, or the largest adaptive one
};

/// The neighbourhood as a Verlet list: built with per-particle skins that cover two
/// steps of motion, checked before each use and rebuilt when a particle outran its
/// skin. With the sorted search the particles are put in bin order at each build and
/// the neighbourhood holds bins; the other methods hold rows, and the particles are
/// put in spatial order every 16 steps.
class VerletNeighbors {
 public:
  static constexpr int kReorderEvery = 16;  ///< steps between spatial reorders (not sorted)
  static constexpr int kListSteps = 2;      ///< steps a list is kept (its skin covers them)

  /// At the start of a step: reorders the particles when due, and builds the
  /// neighbourhood afresh when it is due, the particles were added, removed or
  /// reordered, or the last build fell back to rows. Times the work as Stage::neighbors.
  /// A reorder gathers through the pass scratch's floats (not live between passes).
  void prepare(const VerletSettings& vs, State& s, PassScratch& scratch);
  /// Keeps the neighbourhood exact for positions `pos` (the particles' own arrays
  /// when own is true, else a solver's stage positions): a particle that moved more
  /// than its skin since the build grows it, and the neighbourhood is rebuilt. With
  /// the sorted search and own positions the particles are put in bin order again,
  /// and with them every array in `follow` (one float per particle each). Counts the
  /// rebuild in s.counters.list_rebuilds and times it as Stage::neighbors.
  void ensure(const VerletSettings& vs, State& s, PointsView pos, bool own,
              std::initializer_list<std::vector<float>*> follow, PassScratch& scratch);
  /// The particles' indices changed (a removal): the next prepare() reorders and rebuilds.
  void particles_removed() { removed_ = true; }
  /// The neighbourhood, the positions and skins it was built with and the schedule
  /// of reorders and builds, for a checkpoint: a run resumed from them steps on
  /// bit-identically (the searches' rows depend only on the points).
  void save(ArchiveWriter& a) const;
  /// Reads back what save() wrote.
  void load(ArchiveReader& a);
  const Neighborhood& hood() const { return hood_; }
  /// Positions the neighbourhood was built at (m) and the skins (m), n each.
  const std::vector<float>& built_x() const { return bx_; }
  const std::vector<float>& built_y() const { return by_; }
  const std::vector<float>& built_z() const { return bz_; }
  const std::vector<float>& skins() const { return skin_; }
  size_t bytes() const;

 private:
  void build_rows(const VerletSettings& vs, PointsView pos, float skin_cap);
  void rebin(const VerletSettings& vs, State& s, std::initializer_list<std::vector<float>*> follow,
             std::vector<float>& gather);
  void keep_build_positions(PointsView pos);
  // What save() and load() carry besides the neighbourhood, in one list for both.
  template <typename Archive, typename Self>
  static void fields(Archive& a, Self& v) {
    a.vec(v.bx_), a.vec(v.by_), a.vec(v.bz_), a.vec(v.skin_);
    a.pod(v.steps_since_reorder_), a.pod(v.steps_since_build_), a.pod(v.removed_);
  }
  Neighborhood hood_;
  NeighborScratch search_;
  std::vector<float> bx_, by_, bz_;  // positions the neighbourhood was built at (m)
  std::vector<float> skin_;          // per-particle skin (m)
  std::vector<uint32_t> perm_;       // the spatial reorder's permutation
  int steps_since_reorder_ = kReorderEvery - 1;  // the first step reorders
  int steps_since_build_ = 0;
  bool removed_ = false;
};

}  // namespace rivulet
