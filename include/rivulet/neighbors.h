// rivulet neighbour search: brute force, the exact sorted-list search, and the
// paper's staggered lists (for study).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <new>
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

/// A part of a neighbour list: rows of neighbour indices, one after the other.
using NeighborRow = std::vector<uint32_t, UninitializedAllocator<uint32_t>>;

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

/// Two point indices, the smaller first.
using PointPair = std::pair<uint32_t, uint32_t>;

/// Pairs of points, each once, in blocks (find_pairs()): which block holds a pair and
/// the pairs' order depend only on the points, not on the thread count.
struct PairList {
  std::vector<std::vector<PointPair>> blocks;
  size_t size() const {
    size_t t = 0;
    for (const auto& b : blocks) t += b.size();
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

/// The octree of Vemuri et al. (1998) as the paper used it for its Figure 3: the root
/// cube is halved down to leaves whose edge is at least the cut-off, references to the
/// points are kept at the leaves only, and update() moves the references of the points
/// that changed leaf. Nodes exist only where points have been (a full tree over a
/// river's bounding cube would hold mostly empty leaves).
class Octree {
 public:
  /// Builds the tree for `pts` with leaves of edge >= `leaf_edge`.
  void rebuild(const PointsView& pts, float leaf_edge);
  /// Moves the references of points that left their leaf (same n as the last build).
  /// Returns false, changing nothing, when a point left the root cube or n changed:
  /// then rebuild.
  bool update(const PointsView& pts);
  /// Appends to `row` every point j != i with |x_i - x_j| < cut (cut <= leaf edge),
  /// by descending from the root into the nodes whose cube meets the query box.
  void query(const PointsView& pts, uint32_t i, float cut, NeighborRow& row) const;
  /// Appends every j != i with |x_i - x_j| < radius + extra_i + extra_j (extra may be null).
  void query(const PointsView& pts, uint32_t i, float radius, const float* extra, float emax,
             NeighborRow& row) const;
  /// Writes from to[kept] on, growing `to` as needed, the pairs of i with the points j
  /// closer than cut (cut <= leaf edge) that come after it in the order (x, index):
  /// over every i, each pair once. The query box is the half of i's on the side of
  /// larger x. Returns the new count.
  size_t query_forward(const PointsView& pts, uint32_t i, float cut, std::vector<PointPair>& to, size_t kept) const;
  /// The pairs closer than cut (cut <= leaf edge), each once, leaf by leaf: one descent
  /// per leaf finds the leaves its points' partners can be in, instead of one per point
  /// (query_forward()). Blocks of leaves in leaf order.
  void pairs_by_leaf(const PointsView& pts, float cut, PairList& out) const;
  /// update() while the leaf edge is within 25 % above `leaf_edge`, else rebuild().
  void fit(const PointsView& pts, float leaf_edge);
  float leaf_edge() const { return leaf_; }
  size_t points() const { return leaf_of_.size(); }
  size_t nodes() const { return nodes_.size(); }
  size_t leaves() const { return leaf_items_.size(); }
  int depth() const { return depth_; }
  size_t bytes() const;  ///< memory held (capacity)

 private:
  struct Node {
    int32_t child[8];  ///< -1: none
    int32_t leaf;      ///< at the leaf level: index into leaf_items_, else -1
  };
  int32_t leaf_for(uint32_t cx, uint32_t cy, uint32_t cz);  // creates nodes on the way
  template <typename Visit>
  void descend(const int64_t qa[3], const int64_t qb[3], Visit visit) const;  // visit(items) per leaf met
  bool cell_of(const PointsView& pts, size_t i, uint32_t c[3]) const;
  double o_[3] = {0, 0, 0};  // root cube corner (m)
  float leaf_ = 1;
  int depth_ = 0;                    // levels below the root
  uint32_t cells_ = 1;               // leaves per axis: 2^depth
  std::vector<Node> nodes_;
  std::vector<std::vector<uint32_t>> leaf_items_;  // point references per leaf
  std::vector<uint32_t> leaf_of_, slot_of_;         // per point: its leaf and place there
  std::vector<uint64_t> cell_key_;                   // per point: packed leaf cell, to spot moves
};

/// The octree of the paper's Figure 3 as the paper describes it: a *full* octree. Every
/// node of every level over the points' root cube exists and counts the points under
/// it; the leaves (edge >= the cut-off) hold references to their points. update()
/// moves the references of the points that changed leaf and updates the counts on both
/// paths to the root; a query descends into the nodes that hold points. Its size grows
/// with the cube's volume, not with the points (a river of 20,000 particles, 200 m
/// long, has 2^21 leaves), so rebuild() refuses cubes of more than kMaxLeaves leaves.
/// Octree is the same search with nodes only where points have been.
class FullOctree {
 public:
  static constexpr int kMaxDepth = 7;
  static constexpr size_t kMaxLeaves = size_t{1} << (3 * kMaxDepth);
  /// Builds the tree with leaves of edge >= leaf_edge. False, leaving the tree empty,
  /// when the cube would need more than kMaxLeaves leaves.
  bool rebuild(const PointsView& pts, float leaf_edge);
  /// As Octree::update(): false, changing nothing, when a point left the root cube,
  /// became non-finite or n changed.
  bool update(const PointsView& pts);
  /// Appends to `row` every point j != i with |x_i - x_j| < cut (cut <= leaf edge).
  void query(const PointsView& pts, uint32_t i, float cut, NeighborRow& row) const;
  /// As Octree::query_forward().
  size_t query_forward(const PointsView& pts, uint32_t i, float cut, std::vector<PointPair>& to, size_t kept) const;
  /// update() while the leaf edge is within 25 % above `leaf_edge`, else rebuild();
  /// false as rebuild().
  bool fit(const PointsView& pts, float leaf_edge);
  bool empty() const { return count_.empty(); }
  float leaf_edge() const { return leaf_; }
  int depth() const { return depth_; }
  size_t leaves() const { return items_.size(); }
  size_t bytes() const;  ///< memory held (capacity)

 private:
  size_t node(int level, uint32_t x, uint32_t y, uint32_t z) const {
    const size_t side = size_t{1} << level;
    return (size_t{z} * side + y) * side + x;
  }
  bool cell_of(const PointsView& pts, size_t i, uint32_t c[3]) const;
  void count_path(const uint32_t c[3], int delta);  // the leaf's count and its ancestors'
  template <typename Visit>
  void descend(const int64_t qa[3], const int64_t qb[3], Visit visit) const;  // visit(items) per leaf met
  double o_[3] = {0, 0, 0};  // root cube corner (m)
  float leaf_ = 1;
  int depth_ = 0;          // levels below the root
  uint32_t cells_ = 1;     // leaves per axis: 2^depth
  std::vector<std::vector<uint32_t>> count_;  // per level (0: the root), per node: points under it
  std::vector<std::vector<uint32_t>> items_;  // per leaf: its points
  std::vector<uint32_t> leaf_of_, slot_of_;   // per point: its leaf (or none) and place there
};

/// Rows by the full octree, kept in `tree` between calls and updated while its leaf
/// edge fits the cut-off (within 25 %). False, with `out` untouched, when the tree
/// would be too large (FullOctree::kMaxLeaves).
bool build_full_octree(PointsView pts, float radius, NeighborList& out, FullOctree& tree);
/// find_pairs() by the full octree kept in `tree` (as build_full_octree()). False, with
/// `out` untouched, when the tree would be too large.
bool find_pairs_full_octree(PointsView pts, float cut, PairList& out, FullOctree& tree);

/// Scratch reused between builds (no allocation after warm-up).
struct NeighborScratch {
  std::vector<uint64_t> keys, keys_tmp;
  std::vector<uint32_t> order, order_tmp;
  std::vector<float> sx, sy, sz, se;
  /// The last sort found the points in order already (as the step leaves them for the
  /// sorted search): the sorted copies are then the points themselves and sx, sy, sz
  /// stay empty (se holds zeros when there is no extra).
  bool in_order = false;
  std::vector<uint64_t> cell_key;
  std::vector<uint32_t> cell_start;
  std::vector<uint32_t> counts;
  std::vector<uint32_t> wide;                        ///< visit positions searched wide
  std::vector<std::vector<uint32_t>> wide_rows;      ///< their rows
  std::vector<std::pair<uint32_t, uint32_t>> wide_pairs;  ///< (narrow visit position, wide index)
  Octree octree;                                     ///< kept between builds and updated
  std::vector<uint64_t> hash_key;                    ///< hashgrid: open-addressing table keys
  std::vector<uint32_t> hash_cell;                   ///< hashgrid: the cell each slot holds
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> staggered_blocks;  ///< staggered: each block's pairs
  std::vector<size_t> staggered_start;               ///< staggered: where each block's pairs go
  std::vector<uint64_t> staggered_keys[3];           ///< staggered: each list's sorted keys
  std::vector<uint32_t> staggered_order[3];          ///< staggered: each list's order
  std::vector<uint64_t> staggered_keys_tmp[3];       ///< staggered: each list's radix buffers
  std::vector<uint32_t> staggered_order_tmp[3];
  std::vector<std::pair<uint64_t, uint32_t>> staggered_moved[3];  ///< staggered: points whose key changed
  /// staggered: the points a block of a left scan reads, in the list's order.
  struct ScanBuffers {
    std::vector<float> x, y, z, e;
    std::vector<uint64_t> k0, k1;  ///< keys in lists 0 and 1
  };
  std::vector<ScanBuffers> staggered_scan;            ///< staggered: one per thread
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

/// Collision detection as the paper's Figure 3 times it: the pairs of points closer
/// than `cut`, each found once, as (i, j) with i < j. brute and octree find every such
/// pair (the octree by its forward query); staggered is the paper's three lists, with
/// their scans' recall (paper_staggered_pairs()). False, with `out` untouched, for the
/// methods without such a form (sorted, hashgrid).
bool find_pairs(NeighborMethod method, PointsView pts, float cut, PairList& out, NeighborScratch& scratch);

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

/// Stable LSD radix sort of 64-bit keys with a 32-bit payload, on the key bits
/// that vary. keys and values have equal length; tmp arrays are scratch. Returns true
/// when the keys were in order already (nothing moved, the tmp arrays untouched).
bool radix_sort(std::vector<uint64_t>& keys, std::vector<uint32_t>& values,
                std::vector<uint64_t>& keys_tmp, std::vector<uint32_t>& values_tmp);

/// What a method's list holds compared with the exact one.
struct NeighborRecall {
  size_t exact_pairs = 0, found_pairs = 0;
  double recall() const { return exact_pairs ? double(found_pairs) / exact_pairs : 1.0; }
};

/// Result of the paper's staggered-list search, for study.
struct StaggeredResult {
  std::vector<std::pair<uint32_t, uint32_t>> pairs;  ///< i < j, each found pair once
  size_t found_per_list[3] = {0, 0, 0};  ///< new pairs each list contributed
  size_t duplicates = 0;                 ///< pairs a later list found again
};

/// The paper's grid-less search (Kipfer & Westermann, Section 3.1): three linear lists
/// sorted by bin id, each left-scanned until id <= id_self - 2; list k orders its id
/// with axis k fastest and its grid is staggered by k/3 of a bin. Returns the pairs
/// closer than `cell` that the three scans find (it misses diagonal pairs).
StaggeredResult paper_staggered_pairs(PointsView pts, float cell);

}  // namespace rivulet
