// rivulet carpet: the paper's closed, explicit water surface built on the CPU from a
// max-height quadtree (Kipfer & Westermann, Section 4.1, first approach).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "rivulet/model.h"
#include "rivulet/state.h"
#include "rivulet/terrain.h"

namespace rivulet {

/// Carpet parameters.
struct CarpetSettings {
  float spacing = 1.0f;   ///< distance between carpet vertices (m); the carpet has n x n quads
  float gravity = 9.81f;  ///< fall acceleration of unsupported carpet (m/s^2)
  float below = 0.5f;     ///< unsupported carpet this far under its terrain comes to rest (m)
  /// Vertices per carpet leaf side (k, 1 to 4; the paper's 4:1 mapping is 2). With k > 1
  /// each leaf's configuration of supported vertices picks its shape from a
  /// precomputed table (Carpet::leaf_fill): a gap between supported vertices is held
  /// up at their mean height, a smooth surface instead of a hole.
  int leaf = 1;
};

/// The carpet a run of the model builds: spacing output.carpet_spacing, else twice
/// the largest particle radius, else (no sources) 1 m; leaves of output.carpet_leaf.
CarpetSettings carpet_settings(const Model& m);

/// Class of a carpet vertex, for rendering.
enum class CarpetClass : uint8_t {
  none = 0,    ///< under the terrain: not drawn
  water = 1,   ///< supported by a particle, with supported neighbours: smooth surface
  border = 2,  ///< above the terrain but unsupported this step: falling, the surface's edge
  drop = 3,    ///< supported, but none of its eight neighbours is, it stands more than two
               ///< spacings above all of those that are, or it is spray (more than two
               ///< spacings above the terrain with fewer than five supported neighbours):
               ///< an isolated drop (drawn as a foam sprite)
};

/// What is seen, which limits construction to the visible parts (the paper's Figure 4):
/// a rectangle in world x, y (m), and optionally the planes of a view frustum
/// (a x + b y + c z + d >= 0 inside each), as Renderer::frustum() gives them.
struct CarpetView {
  float xmin = -1e30f, ymin = -1e30f, xmax = 1e30f, ymax = 1e30f;
  int planes = 0;
  std::array<std::array<float, 4>, 6> plane{};
};

/// The CPU carpet. A regular mesh of n x n quads over the terrain's extent, with a full
/// quadtree whose nodes hold the minimum terrain height under them and a bound on the
/// carpet height over them, down to tiles of 8 x 8 quads (fewer on carpets of fewer
/// quads; the traversal tests a tile's quads one by one). Each update the particles
/// push the carpet up to their tops (a max at the vertices under each particle), the
/// carpet falls under gravity where nothing supports it, the supported carpet raises
/// the bounds of the nodes over it and carpet that came to rest gets exact ones again,
/// and a traversal emits the quads whose carpet is above the terrain.
class Carpet {
 public:
  Carpet() = default;
  /// A carpet over the terrain, initially under it everywhere. Throws UserError
  /// when the spacing is not positive or the carpet would need more than 4096 x 4096
  /// quads.
  Carpet(const Heightfield& terrain, const CarpetSettings& s);

  /// One construction step of dt seconds: push by the particles, fill the leaves' gaps
  /// (leaf > 1), fall where unsupported, classes, pull up the tree.
  void update(const Particles& p, float dt);
  /// The configuration table of k x k leaves: for the supported vertices `mask` of a
  /// leaf (bit j * k + i for vertex (i, j) of the leaf), the unsupported vertices that
  /// are held up, those with at least two supported neighbours (of four) in the leaf.
  static uint32_t leaf_fill(int k, uint32_t mask);
  /// The quads to draw, by descending the quadtree: a node whose carpet is below its
  /// lowest terrain ends the descent. With a view, nodes outside it are skipped too.
  /// Each quad is its lower-left vertex index.
  void traverse(std::vector<uint32_t>& quads, const CarpetView* view = nullptr) const;
  /// The same quads by testing every quad (the reference for traverse()).
  void scan(std::vector<uint32_t>& quads, const CarpetView* view = nullptr) const;
  /// Recomputes the tree's minimum terrain heights after the terrain changed.
  void set_terrain(const Heightfield& terrain);

  /// Vertices the last update kept active: supported, or falling above their floor.
  size_t active_vertices() const { return active_count_; }
  int quads_x() const { return nq_; }        ///< quads per side (a power of two)
  int vertices_x() const { return nq_ + 1; }  ///< vertices per side
  float spacing() const { return s_.spacing; }
  float x0() const { return x0_; }
  float y0() const { return y0_; }
  /// World position of vertex (i, j) and its carpet height.
  float vertex_x(int i) const { return x0_ + i * s_.spacing; }
  float vertex_y(int j) const { return y0_ + j * s_.spacing; }
  /// Carpet height at the vertex (m). Carpet at rest is drawn just under its own
  /// terrain (`below` under it), so that the borders of the water reach under the
  /// ground next to it; internally it lies under all terrain.
  float height(int i, int j) const { return shown(idx(i, j)); }
  float terrain_at(int i, int j) const { return t_[idx(i, j)]; }
  CarpetClass vertex_class(int i, int j) const { return cls_[idx(i, j)]; }
  /// Horizontal surface velocity at the vertex (m/s): the supporting particle's,
  /// kept while the carpet falls.
  std::array<float, 2> velocity(int i, int j) const { return {uv_[2 * idx(i, j)], uv_[2 * idx(i, j) + 1]}; }
  /// Unit upward normal of the carpet at the vertex (central differences).
  Vec3 normal(int i, int j) const;
  /// Carpet height at world (x, y): bilinear over the quad (m).
  float surface(float x, float y) const;
  /// What it carries from one update to the next (heights, fall speeds, the active
  /// tiles, the tree's bounds), for a checkpoint.
  void save(ArchiveWriter& a) const;
  /// Reads back what save() wrote, into a carpet made with the same terrain and settings.
  void load(ArchiveReader& a);

 private:
  struct Lane;
  // The phases of update() (carpet.cpp), which share an Update: the arrays as plain
  // pointers and the constants of this update.
  struct Update;
  void split_stripes(const Particles& p, int threads, int unit);  // the stripes of the pushes
  Update begin_update(const Particles& p, float dt, int threads);  // lanes emptied, marks
  // In the update's parallel region: each particle's nearest vertex (the team's share);
  // a stripe's pushes and leaf shapes; the tiles merged; the classes; the fall.
  static void nearest_pass(const Update& u);
  void stripe_pass(const Update& u, int stripe);
  template <int K>
  void push_stripe(const Update& u, Lane& lane, int j0, int j1);
  template <int K>
  void shape_leaves(const Update& u, Lane& lane);
  void merge_tiles(Lane& own) const;
  void classify_tiles(const Update& u, const std::vector<uint32_t>& tiles);
  void raise_nodes(int qi, int qj, float z);  // the bounds over a tile node, up to z
  void fall_tiles(const Update& u, Lane& own);
  void end_update();  // the tiles still active; the nodes over carpet that came to rest
  size_t idx(int i, int j) const { return static_cast<size_t>(j) * (nq_ + 1) + i; }
  float shown(size_t v) const { return in_active_[v] ? h_[v] : t_[v] - s_.below; }
  void pull();          // every node, from the vertices
  void pull_dirty();    // the nodes above the vertices this update changed
  float quad_max(int qi, int qj) const;       // the max of a quad's corners
  float tile_node_max(uint32_t node) const;   // a tile node's exact max, over its (B + 1)^2 vertices
  float children_max(int level, uint32_t node) const;  // the max of a node's four children
  // The tile holding vertex (i, j), and the vertex's bit in the tile's mask, for tiles
  // of 2^lb x 2^lb vertices, nt per row (tile_of and tile_bit: this carpet's).
  static size_t tile_at(int i, int j, int lb, int nt) { return static_cast<size_t>(j >> lb) * nt + (i >> lb); }
  static uint64_t bit_at(int i, int j, int lb) {
    const int m = (1 << lb) - 1;
    return uint64_t{1} << (((j & m) << lb) | (i & m));
  }
  size_t tile_of(int i, int j) const { return tile_at(i, j, tile_log_, nt_); }
  uint64_t tile_bit(int i, int j) const { return bit_at(i, j, tile_log_); }
  bool quad_drawn(int qi, int qj, const CarpetView* view) const;
  void descend(int level, int qi, int qj, const CarpetView* view, std::vector<uint32_t>& quads) const;
  CarpetSettings s_;
  int nq_ = 0;           // quads per side, a power of two
  int levels_ = 0;       // tree levels: level 0 = quads, level levels_-1 = root
  // The update walks the active carpet by tiles of B x B vertices (B = 2^tile_log_,
  // 8 but for carpets of fewer quads), and the tree's nodes stop at the tiles' level:
  // there the descent tests a tile's quads one by one.
  int tile_log_ = 0, tile_ = 1;
  int nt_ = 0;           // tiles per side: (nq + 1) / B rounded up
  float x0_ = 0, y0_ = 0;
  float floor_ = 0;      // where carpet at rest lies: under all terrain (m)
  std::vector<float> h_, vz_, t_;  // per vertex: carpet, fall speed, terrain
  std::vector<float> uv_;          // per vertex: velocity x and y, side by side (a push writes both)
  std::vector<uint8_t> support_;             // per vertex: the mark of the update that pushed it or held it up
  std::vector<uint16_t> fill_table_;         // leaf > 1: leaf_fill for every mask
  int leaves_ = 0;                           // leaf > 1: leaves per side
  std::vector<uint16_t> leaf_mask_;          // leaf > 1: per leaf, its vertices pushed in this update (bit j * k + i); 0 between updates
  std::vector<CarpetClass> cls_;
  // The vertices above their floor (falling or supported), and the tiles that hold
  // one (in index order): an update touches only these, the particles' vertices and
  // the tree nodes above them.
  std::vector<uint8_t> in_active_;
  std::vector<uint32_t> tiles_, next_tiles_;
  std::vector<uint64_t> tile_mask_;  // per tile, its active vertices (bit j * B + i)
  size_t active_count_ = 0;
  std::vector<uint32_t> dirty_, dirty_next_;         // tree nodes to recompute, per level
  // Per thread of an update (a stripe of vertex rows for the pushes, a run of tiles
  // after): the leaves it pushed, the tiles that joined, all of the stripes' joined
  // tiles sorted and merged with the active ones, the tiles that stay active, the
  // vertices that came to rest, and how many stay active.
  // A lane has cache lines of its own: its thread writes it at every push.
  struct alignas(64) Lane {
    std::vector<uint32_t> pushed, joined, joined_sorted, merged, next, rest;
    size_t npushed = 0;  // the leaves listed in pushed (its size is room)
    size_t active = 0;
  };
  std::vector<Lane> lanes_;
  std::vector<size_t> row_count_;  // per row, the weight of its pushes (for the stripes)
  std::vector<int> stripe_;        // stripe bounds (vertex rows)
  std::vector<uint32_t> push_ij_;        // per particle, its nearest vertex (packed) or why none
  std::vector<float> push_top_;          // per particle, its top at that vertex
  std::vector<std::vector<uint32_t>> stamp_;         // per level, per node: last update that queued it
  uint32_t clock_ = 0;
  // Per level from the tiles' up, per node (row-major, (nq >> level)^2 nodes): max
  // carpet (an upper bound), min and max terrain.
  std::vector<std::vector<float>> hmax_, tmin_, tmax_;
};

/// Coverage of the wet terrain: the share of terrain cells within `wet_radius` of a
/// particle (horizontally) that a surface closes. `covered(x, y)` says whether the
/// surface is above the terrain at a cell centre.
struct Coverage {
  size_t wet = 0, covered = 0;
  double fraction() const { return wet ? double(covered) / wet : 1.0; }
};
/// The carpet's coverage: covered where its drawn surface is above the terrain.
Coverage carpet_coverage(const Carpet& c, const Heightfield& t, const Particles& p, float wet_radius,
                         float cell);
/// Point splatting's coverage: covered where some particle's disc of its radius lies
/// over the point (the surface a splat of each particle would draw).
Coverage splat_coverage(const Heightfield& t, const Particles& p, float wet_radius, float cell);


}  // namespace rivulet
