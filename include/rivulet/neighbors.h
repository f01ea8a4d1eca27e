// rivulet neighbour search, what the simulation step needs: the methods (brute force,
// the exact sorted-list search, the paper's staggered lists, the octree, the hashed
// grid), their rows and bins, and the scratch they reuse. The paper's study code
// (pairs each once, the full octree, the staggered lists' recall) is in
// rivulet/neighbor_study.h.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace rivulet {

/// Neighbour search implementations (docs/neighbors.md). All but `staggered` are exact.
enum class NeighborMethod {
  brute,      ///< all n^2 pairs: the oracle
  sorted,     ///< exact sorted-list search over 27 bins (the default)
  staggered,  ///< the paper's three staggered lists: misses diagonal pairs
  octree,     ///< Vemuri et al.'s octree, leaves of edge >= the cut-off, updated as points move
  hashgrid,   ///< compact hashed uniform grid with z-order (Ihmsen et al. 2011)
};

/// The scene/CLI name of a method ("sorted", ...).
const char* neighbor_method_name(NeighborMethod m);
/// Parses a method name; false when unknown.
bool parse_neighbor_method(const std::string& name, NeighborMethod& m);
/// The accepted names, for messages: "sorted", "brute", ...
const char* neighbor_method_names();

namespace detail {

/// An allocator whose resize() leaves new elements of trivial types unwritten: a
/// search sizes its part for every candidate of a row, then writes the neighbours it
/// keeps, and zeroing the candidates first would cost more than writing them.
template <typename T>
struct UninitializedAllocator : std::allocator<T> {
  template <typename U>
  struct rebind {
    using other = UninitializedAllocator<U>;
  };
  UninitializedAllocator() noexcept = default;
  template <typename U>
  UninitializedAllocator(const UninitializedAllocator<U>&) noexcept {}
  template <typename U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
    ::new (static_cast<void*>(p)) U;
  }
  template <typename U, typename... A>
  void construct(U* p, A&&... a) {
    ::new (static_cast<void*>(p)) U(std::forward<A>(a)...);
  }
};

/// What the searches keep between builds (src/neighbors/scratch.h).
struct SearchScratch;

}  // namespace detail

/// A part of a neighbour list: rows of neighbour indices, one after the other.
using NeighborRow = std::vector<uint32_t, detail::UninitializedAllocator<uint32_t>>;

/// Neighbours of every particle in rows: the neighbours of particle i are
/// [begin(i), end(i)), every j != i with |x_i - x_j| < radius, each once, in an order
/// that depends only on the points. The rows live in parts, one per block of the
/// particles the build cut its work into, where they were written: which part holds a
/// row may change with the thread count, its content does not.
struct NeighborList {
  std::vector<NeighborRow> parts;            ///< neighbour indices, row after row
  std::vector<uint32_t> offset;              ///< per particle: where its row starts in its part
  std::vector<uint32_t> count;               ///< per particle: its row's length
  std::vector<uint16_t> part;                ///< per particle: the part holding its row
  float radius = 0;                          ///< cut-off the list was built with (m)
  size_t rows() const { return count.size(); }
  const uint32_t* begin(size_t i) const { return parts[part[i]].data() + offset[i]; }
  const uint32_t* end(size_t i) const { return begin(i) + count[i]; }
  /// Neighbour entries in all rows.
  size_t entries() const {
    size_t t = 0;
    for (uint32_t c : count) t += c;
    return t;
  }
};

/// Positions as three arrays of n floats (m).
struct PointsView {
  const float* x;
  const float* y;
  const float* z;
  size_t n;
};

/// Scratch reused between builds (no allocation after warm-up): the sort buffers, the
/// octree kept and updated between builds, the hashed grid's table and the staggered
/// lists, behind a handle. Movable, not copyable; a moved-from handle holds nothing
/// and may only be assigned to or destroyed.
class NeighborScratch {
 public:
  NeighborScratch();
  ~NeighborScratch();
  NeighborScratch(NeighborScratch&&) noexcept;
  NeighborScratch& operator=(NeighborScratch&&) noexcept;
  NeighborScratch(const NeighborScratch&) = delete;
  NeighborScratch& operator=(const NeighborScratch&) = delete;
  /// The buffers, for the searches (src/neighbors/scratch.h).
  detail::SearchScratch& get() { return *s_; }
  const detail::SearchScratch& get() const { return *s_; }

 private:
  std::unique_ptr<detail::SearchScratch> s_;
};

/// The exact sorted search in the form the simulation walks, with no rows. The
/// points lie in bin order (bin_order(): bins of edge cell = radius + 2 skin_cap
/// across y and z and a quarter of that along x), cut into groups of up to eight
/// consecutive points of one (y, z) row of bins. A group's candidates are nine ranges
/// of point indices, one per row around it, kept once per group: the passes take a
/// group's points as the lanes of a vector and test every candidate against all of
/// them at once, reading the candidates in index order. A few points with a skin
/// above the cap ("wide" ones) lie after all the others and keep explicit rows.
///
/// The candidates of a grouped point i are the entries of its group's ranges (i
/// itself among them) that `near` marks, and its wide partners; those of a wide
/// point are its row. `near` holds, per group, per range, per sixteen entries in
/// order, a mask of those closer than radius + extra_l + extra_j to one of the
/// group's points l, at the build: about half of what the ranges hold, which the
/// passes then need not test. Every pair (i, j), j != i, closer than radius +
/// extra_i + extra_j is a candidate of i exactly once, so the passes stay exact for
/// `radius` while every point moves less than its extra; some candidates are
/// farther, and the passes test the distance.
struct NeighborBins {
  static constexpr int kRanges = 9;
  static constexpr uint32_t kGroup = 8;  ///< most points in a group
  float radius = 0;
  size_t n = 0;                     ///< points
  size_t binned = 0;                ///< points [0, binned) are grouped; [binned, n) are wide
  std::vector<uint32_t> start;      ///< per group: its first point; start[groups()] = binned
  std::vector<uint32_t> range;      ///< per group: kRanges (lo, hi) index pairs in order; unused ones empty
  std::vector<uint32_t> near_start;  ///< per group: its first mask in `near`; ends with the total
  std::vector<uint16_t> near;        ///< per group, range and 16 entries of it: bit k marks entry k a candidate
  std::vector<uint32_t> partner_start;  ///< per group: where its points' wide partners start; ends with the total
  std::vector<std::pair<uint32_t, uint32_t>> partners;  ///< (grouped point, wide point), by point, then wide point
  std::vector<uint32_t> wide_start;  ///< per wide point k: its row starts at wide_start[k - binned]; ends with the total
  std::vector<uint32_t> wide_rows;   ///< rows of the wide points, each ascending
  size_t groups() const { return start.empty() ? 0 : start.size() - 1; }
  size_t bytes() const;  ///< memory held (capacity)
};

/// The order build_bins() needs: points with extra <= skin_cap by the id of their bin
/// (NeighborBins), then the wider ones, by bin id too (stable). Returns perm, held in
/// the scratch until its next use: perm[k] = old index of new index k.
const std::vector<uint32_t>& bin_order(PointsView pts, float radius, const float* extra, float skin_cap,
                                       NeighborScratch& scratch);

/// Builds the bins for points in bin_order() (same positions, extra and cap). Returns
/// false, and leaves `out` empty, when the points are not in that order.
bool build_bins(PointsView pts, float radius, const float* extra, float skin_cap, NeighborBins& out,
                NeighborScratch& scratch);
/// build_bins() for the points that bin_order() has just sorted: called with the same
/// radius, extra and cap, the positions and extra permuted by its result, and the
/// scratch not used in between. It takes the bin ids the sort left in the scratch
/// instead of finding them again and checking their order (which build_bins() does).
bool build_bins_sorted(PointsView pts, float radius, const float* extra, float skin_cap, NeighborBins& out,
                       NeighborScratch& scratch);

/// Builds the neighbour list of all points within `radius` with the chosen method.
/// With `extra` (n floats, m), the pair (i, j) is listed when closer than
/// radius + extra[i] + extra[j]: a per-particle skin, so the list stays exact for
/// `radius` while every particle moves less than its extra. `skin_cap`, for the
/// sorted search, is sorted_skin_cap() of these skins when the caller has it already
/// (negative: the search finds it).
void build_neighbors(NeighborMethod method, PointsView pts, float radius, NeighborList& out,
                     NeighborScratch& scratch, const float* extra = nullptr, float skin_cap = -1);

/// Bytes the list holds (vector capacities).
size_t neighbor_list_bytes(const NeighborList& l);
/// Bytes the scratch holds (vector capacities, the octree included).
size_t neighbor_scratch_bytes(const NeighborScratch& s);
/// Bytes the list and the scratch hold.
inline size_t neighbor_bytes(const NeighborList& l, const NeighborScratch& s) {
  return neighbor_list_bytes(l) + neighbor_scratch_bytes(s);
}

/// The order that sorts the points by their 64-bit bin id |0|iz|iy|ix| for bins of
/// edge `cell` (stable; ties keep index order). perm[k] = old index of new index k.
void spatial_order(PointsView pts, float cell, std::vector<uint32_t>& perm,
                   NeighborScratch& scratch);

/// The skin cap of the exact sorted-list search for these skins (n floats): their
/// 99th percentile (of an even sample of 65,536 when there are more), or the largest
/// when splitting off the wider ones is not worth it.
float sorted_skin_cap(float radius, const float* extra, size_t n, NeighborScratch& scratch);
/// The bin edge of the sorted search for a cut-off and a skin cap: points put in
/// spatial_order() with it are visited by that search in index order, so its rows
/// are written in particle order.
inline float sorted_list_cell(float radius, float skin_cap) { return radius + 2 * skin_cap; }

}  // namespace rivulet
