// The CPU carpet: it falls when its support leaves and returns with it, draws nothing
// under the terrain, the quadtree cut equals a full scan, and a sparse single layer
// gets a closed surface where point splats leave holes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include <omp.h>

#include "rivulet/carpet.h"
#include "rivulet/carpet_mesh.h"
#include "rivulet/core.h"
#include "rivulet/synthetic.h"
#include "test_support.h"

using namespace rivulet;

namespace {

// A 40 x 40 m plane tilted along x with 0.5 m samples.
Heightfield tilted_plane() {
  const int n = 81;
  std::vector<float> h(n * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) h[j * n + i] = 0.05f * (i * 0.5f) + 0.3f * std::sin(0.4f * j * 0.5f);
  return Heightfield(n, n, 0.5, 0.5, 0.0, 0.0, std::move(h));
}

Particles one_particle(float x, float y, float z, float r) {
  Particles p;
  p.push({x, y, z}, {1.0f, 0.5f, 0.0f}, r, 1.0f, 0);
  return p;
}

}  // namespace

TEST(Carpet, StartsUnderTheTerrainAndDrawsNothing) {
  const Heightfield t = tilted_plane();
  Carpet c(t, {});
  std::vector<uint32_t> quads;
  c.traverse(quads);
  EXPECT_TRUE(quads.empty());
  for (int j = 0; j < c.vertices_x(); j += 7)
    for (int i = 0; i < c.vertices_x(); i += 7) EXPECT_LT(c.height(i, j), c.terrain_at(i, j));
}

TEST(Carpet, FallsWhenItsSupportLeavesAndReturnsWithIt) {
  const Heightfield t = tilted_plane();
  CarpetSettings s;
  s.spacing = 1.0f;
  Carpet c(t, s);
  // A 3 x 3 patch of water, one particle over each vertex around (20, 20), 0.5 m above
  // the bed: the middle vertex is water with all its neighbours supported.
  const float r = 0.4f;
  Particles p;
  for (int b = -1; b <= 1; ++b)
    for (int a = -1; a <= 1; ++a) {
      const float x = 20.0f + a, y = 20.0f + b;
      p.push({x, y, t.height(x, y) + r + 0.5f}, {1.0f, 0.5f, 0.0f}, r, 1.0f, 0);
    }
  const int i = 20, j = 20;  // the vertex under the middle particle
  const float top = t.height(20.0f, 20.0f) + 2.0f * r + 0.5f;
  const float dt = 0.02f;
  c.update(p, dt);
  EXPECT_FLOAT_EQ(c.height(i, j), top);
  EXPECT_EQ(c.vertex_class(i, j), CarpetClass::water);
  EXPECT_FLOAT_EQ(c.velocity(i, j)[0], 1.0f);
  std::vector<uint32_t> quads;
  c.traverse(quads);
  EXPECT_EQ(quads.size(), 16u);  // the 4 x 4 quads around the patch
  // The water leaves: the vertex falls under gravity, h(t) = h0 - g t (t + dt) / 2
  // for the explicit steps taken (velocity first, then position).
  const Particles none;
  const int steps = 10;
  for (int k = 0; k < steps; ++k) c.update(none, dt);
  const double fall = 9.81 * dt * dt * steps * (steps + 1) / 2.0;
  ASSERT_LT(fall, 0.5);  // still above the bed
  EXPECT_NEAR(c.height(i, j), top - fall, 1e-4);
  EXPECT_EQ(c.vertex_class(i, j), CarpetClass::border);
  // It keeps falling until it is under the terrain: then nothing is drawn.
  for (int k = 0; k < 200; ++k) c.update(none, dt);
  EXPECT_LT(c.height(i, j), c.terrain_at(i, j));
  EXPECT_EQ(c.vertex_class(i, j), CarpetClass::none);
  c.traverse(quads);
  EXPECT_TRUE(quads.empty());
  // The water comes back: the carpet is at its top again at once.
  c.update(p, dt);
  EXPECT_FLOAT_EQ(c.height(i, j), top);
  c.traverse(quads);
  EXPECT_EQ(quads.size(), 16u);
}

TEST(Carpet, ADropLeavesNoSurfaceBehind) {
  const Heightfield t = tilted_plane();
  CarpetSettings s;
  s.spacing = 1.0f;
  Carpet c(t, s);
  const float x = 20.0f, y = 20.0f, r = 0.4f;
  const float z = t.height(x, y) + r + 2.0f;  // 2 m above the bed: a falling drop
  const Particles p = one_particle(x, y, z, r);
  c.update(p, 0.02f);
  EXPECT_FLOAT_EQ(c.height(20, 20), z + r);
  EXPECT_EQ(c.vertex_class(20, 20), CarpetClass::drop);  // no supported neighbour
  // The drop moves on: no falling curtain where it was, the carpet is under the bed.
  c.update(one_particle(x + 5.0f, y, z, r), 0.02f);
  EXPECT_LT(c.height(20, 20), c.terrain_at(20, 20));
  EXPECT_EQ(c.vertex_class(20, 20), CarpetClass::none);
  EXPECT_EQ(c.vertex_class(25, 20), CarpetClass::drop);
}

TEST(Carpet, AFewParticlesInFlightAreSprayAndABodyOfWaterIsNot) {
  const Heightfield t = tilted_plane();
  CarpetSettings s;
  s.spacing = 1.0f;
  const float r = 0.4f;
  // Three particles side by side, 5 m above the bed: each vertex has at most two
  // supported neighbours, more than two spacings above the terrain: spray.
  {
    Carpet c(t, s);
    Particles p;
    for (int a = -1; a <= 1; ++a) p.push({20.0f + a, 20.0f, t.height(20.0f + a, 20.0f) + 5.0f}, {}, r, 1.0f, 0);
    c.update(p, 0.02f);
    for (int a = -1; a <= 1; ++a) EXPECT_EQ(c.vertex_class(20 + a, 20), CarpetClass::drop) << a;
  }
  // The same three as part of a 5 x 5 sheet as high: the middle is water, the corners
  // (three supported neighbours) spray.
  {
    Carpet c(t, s);
    Particles p;
    for (int b = -2; b <= 2; ++b)
      for (int a = -2; a <= 2; ++a) p.push({20.0f + a, 20.0f + b, t.height(20.0f + a, 20.0f + b) + 5.0f}, {}, r, 1.0f, 0);
    c.update(p, 0.02f);
    EXPECT_EQ(c.vertex_class(20, 20), CarpetClass::water);
    EXPECT_EQ(c.vertex_class(22, 20), CarpetClass::water);  // an edge: five neighbours
    EXPECT_EQ(c.vertex_class(22, 22), CarpetClass::drop);
  }
  // Two particles side by side resting on the bed are water: spray is water in the
  // air, and these touch the terrain.
  {
    Carpet c(t, s);
    Particles p;
    for (int a = 0; a <= 1; ++a) p.push({20.0f + a, 20.0f, t.height(20.0f + a, 20.0f) + r}, {}, r, 1.0f, 0);
    c.update(p, 0.02f);
    EXPECT_EQ(c.vertex_class(20, 20), CarpetClass::water);
    EXPECT_EQ(c.vertex_class(21, 20), CarpetClass::water);
  }
}

TEST(Carpet, FollowsTheTopmostParticleOfAStack) {
  const Heightfield t = tilted_plane();
  Carpet c(t, {});
  Particles p;
  const float base = t.height(10, 10);
  p.push({10, 10, base + 0.5f}, {}, 0.3f, 1, 0);
  p.push({10.1f, 9.9f, base + 1.7f}, {}, 0.3f, 1, 1);
  p.push({9.9f, 10.1f, base + 1.1f}, {}, 0.3f, 1, 2);
  c.update(p, 0.01f);
  EXPECT_NEAR(c.height(10, 10), base + 1.7f + std::sqrt(0.09f - 0.02f), 1e-5);
  // The stack settles lower: the supported carpet follows it down at once.
  for (auto& z : p.z) z -= 0.8f;
  c.update(p, 0.01f);
  EXPECT_NEAR(c.height(10, 10), base + 0.9f + std::sqrt(0.09f - 0.02f), 1e-5);
}

TEST(Carpet, UnsupportedCarpetStaysBorderForHundredsOfUpdates) {
  // A vertex keeps the mark of the update that last pushed it; the marks come round
  // every 127 updates, so a stale one must be cleared or the carpet would count as
  // supported again. Here a 3 x 3 patch of water pushes the carpet once, 3 m above the
  // bed, and leaves; its middle falls for 300 updates of 0.1 ms (4 mm in all).
  const Heightfield t = tilted_plane();
  CarpetSettings s;
  s.spacing = 1.0f;
  Carpet c(t, s);
  const float bed = t.height(20.0f, 20.0f);
  Particles patch;
  for (int b = -1; b <= 1; ++b)
    for (int a = -1; a <= 1; ++a) patch.push({20.0f + a, 20.0f + b, bed + 3.0f}, {}, 0.4f, 1.0f, 0);
  c.update(patch, 1e-4f);
  ASSERT_EQ(c.vertex_class(20, 20), CarpetClass::water);
  const float top = c.height(20, 20);
  EXPECT_NEAR(top, bed + 3.4f, 1e-4);
  const Particles none;
  for (int k = 0; k < 300; ++k) {
    c.update(none, 1e-4f);
    ASSERT_EQ(c.vertex_class(20, 20), CarpetClass::border) << "update " << k;
  }
  EXPECT_LT(c.height(20, 20), top);
  EXPECT_NEAR(c.height(20, 20), top - 0.5f * 9.81f * 0.03f * 0.03f, 2e-3);
}

TEST(Carpet, QuadtreeCutEqualsFullScanAndDrawsNothingUnderTheTerrain) {
  const Heightfield t = tilted_plane();
  // 1 m to 2.5 m: tiles of 8 x 8 vertices; 12 m and 40 m: carpets of 4 and 1 quads
  // a side, whose tiles are smaller.
  for (float spacing : {1.0f, 0.7f, 2.5f, 12.0f, 40.0f}) {
    CarpetSettings s;
    s.spacing = spacing;
    Carpet c(t, s);
    Rng rng(7);
    Particles p;
    for (int k = 0; k < 300; ++k) {
      const float x = static_cast<float>(rng.uniform(0, 40)), y = static_cast<float>(rng.uniform(0, 40));
      // Some above the bed, some inside it (the carpet there stays under the terrain).
      const float z = t.height(x, y) + static_cast<float>(rng.uniform(-1.0, 1.5));
      p.push({x, y, z}, {}, 0.3f, 1, k);
    }
    std::vector<uint32_t> cut, full;
    for (int round = 0; round < 30; ++round) {
      if (round % 10 == 9) {  // now and then the particles jump
        for (auto& x : p.x) x = std::clamp(x + static_cast<float>(rng.uniform(-3, 3)), 0.0f, 40.0f);
      }
      c.update(p, 0.03f);
      c.traverse(cut);
      c.scan(full);
      std::sort(cut.begin(), cut.end());
      ASSERT_EQ(cut, full) << "spacing " << spacing << " round " << round;
      CarpetView view;
      view.xmin = 5;
      view.ymin = 8;
      view.xmax = 22;
      view.ymax = 30;
      c.traverse(cut, &view);
      c.scan(full, &view);
      std::sort(cut.begin(), cut.end());
      ASSERT_EQ(cut, full) << "view, spacing " << spacing << " round " << round;
      // A frustum-like set of planes: x + y > 30 and z < terrain + 0.5 near the slope.
      CarpetView planes;
      planes.planes = 2;
      planes.plane[0] = {1, 1, 0, -30};
      planes.plane[1] = {0.05f, 0, -1, 0.5f};
      c.traverse(cut, &planes);
      c.scan(full, &planes);
      std::sort(cut.begin(), cut.end());
      ASSERT_EQ(cut, full) << "planes, spacing " << spacing << " round " << round;
      // Every drawn quad has its carpet above the terrain at a corner; every other
      // quad has it under the terrain at all four.
      const int n1 = c.vertices_x();
      std::vector<uint8_t> drawn(static_cast<size_t>(n1) * n1, 0);
      c.traverse(cut);
      for (uint32_t q : cut) drawn[q] = 1;
      for (int j = 0; j < c.quads_x(); ++j)
        for (int i = 0; i < c.quads_x(); ++i) {
          bool up = false;
          for (int b = 0; b < 2; ++b)
            for (int a = 0; a < 2; ++a) up |= c.height(i + a, j + b) > c.terrain_at(i + a, j + b);
          ASSERT_EQ(up, drawn[static_cast<size_t>(j) * n1 + i] == 1) << i << "," << j;
        }
    }
    EXPECT_FALSE(cut.empty());
  }
}

TEST(Carpet, TerrainChangeUpdatesTheTree) {
  Heightfield t = tilted_plane();
  Carpet c(t, {});
  const Particles p = one_particle(15, 15, t.height(15, 15) + 0.8f, 0.3f);
  c.update(p, 0.01f);
  std::vector<uint32_t> quads;
  c.traverse(quads);
  ASSERT_FALSE(quads.empty());
  // The ground rises 5 m: the same carpet is now under it, and nothing is drawn.
  std::vector<float> h = t.heights();
  for (float& v : h) v += 5.0f;
  const Heightfield raised(t.nx(), t.ny(), t.dx(), t.dy(), t.x0(), t.y0(), h);
  c.set_terrain(raised);
  c.traverse(quads);
  EXPECT_TRUE(quads.empty());
  // The ground sinks 5 m under where it was: the carpet at rest goes down with it
  // (nothing drawn), and the particle's carpet is drawn again once it pushes.
  for (float& v : h) v -= 10.0f;
  const Heightfield sunk(t.nx(), t.ny(), t.dx(), t.dy(), t.x0(), t.y0(), h);
  c.set_terrain(sunk);
  Particles none;
  for (int k = 0; k < 100; ++k) c.update(none, 0.02f);
  c.traverse(quads);
  EXPECT_TRUE(quads.empty());
  std::vector<uint32_t> full;
  c.scan(full);
  EXPECT_TRUE(full.empty());
  const Particles q = one_particle(15, 15, sunk.height(15, 15) + 0.8f, 0.3f);
  c.update(q, 0.01f);
  c.traverse(quads);
  EXPECT_EQ(quads.size(), 4u);
}

TEST(Carpet, SparseSingleLayerIsClosedWhereSplatsLeaveHoles) {
  // The river layer of the benchmarks thinned to one particle per 2.2 m column: about
  // a fifth of the ground under the water is under a particle's disc.
  SyntheticScene sc = make_synthetic_scene(SyntheticLayout::river, 4000);
  const Particles sparse = test::sparse_river_layer(sc);
  ASSERT_GT(sparse.size(), 400u);
  CarpetSettings s;
  s.spacing = 2.0f;  // the carpet's resolution: the spacing of the sparse particles
  Carpet c(sc.model.terrain, s);
  c.update(sparse, 0.01f);
  const float wet = 2.0f;  // wet: within 2 m of a particle
  const Coverage carpet = carpet_coverage(c, sc.model.terrain, sparse, wet, 0.25f);
  const Coverage splat = splat_coverage(sc.model.terrain, sparse, wet, 0.25f);
  EXPECT_GT(carpet.wet, 1000u);
  EXPECT_EQ(carpet.wet, splat.wet);
  EXPECT_GT(carpet.fraction(), 0.9) << "carpet coverage";
  EXPECT_LT(splat.fraction(), 0.35) << "splat coverage";
}

TEST(Carpet, MeshExportsParseAndMatchTheQuads) {
  const Heightfield t = tilted_plane();
  Carpet c(t, {});
  Particles p;
  for (int k = 0; k < 50; ++k) p.push({10.0f + 0.5f * (k % 10), 10.0f + 0.5f * (k / 10), t.height(12, 11) + 1.0f}, {}, 0.3f, 1, k);
  c.update(p, 0.01f);
  std::vector<uint32_t> quads;
  c.traverse(quads);
  ASSERT_FALSE(quads.empty());
  const rivulet::test::TempDir dir("carpet_test");
  const std::string obj = (dir / "c.obj").string(), ply = (dir / "c.ply").string(), vtp = (dir / "c.vtp").string();
  write_carpet_mesh(obj, c, quads);
  write_carpet_mesh(ply, c, quads);
  write_carpet_mesh(vtp, c, quads);
  std::ifstream in(obj);
  std::string line;
  size_t v = 0, f = 0;
  while (std::getline(in, line)) {
    if (line.rfind("v ", 0) == 0) ++v;
    if (line.rfind("f ", 0) == 0) ++f;
  }
  EXPECT_EQ(f, 2 * quads.size());
  EXPECT_GE(v, quads.size() + 3);  // shared vertices: fewer than 4 per quad
  EXPECT_LE(v, 4 * quads.size());
  std::ifstream pin(ply, std::ios::binary);
  std::string head;
  std::getline(pin, head);
  EXPECT_EQ(head, "ply");
  std::getline(pin, head);
  EXPECT_EQ(head, "format binary_little_endian 1.0");
  std::ifstream vin(vtp);
  std::string all((std::istreambuf_iterator<char>(vin)), std::istreambuf_iterator<char>());
  EXPECT_NE(all.find("NumberOfPolys=\"" + std::to_string(2 * quads.size()) + "\""), std::string::npos);
  // glTF binary: header, a JSON chunk naming the accessors, a BIN chunk of the right size.
  const std::string glb = (dir / "c.glb").string();
  write_carpet_mesh(glb, c, quads);
  std::ifstream gin(glb, std::ios::binary);
  std::string g((std::istreambuf_iterator<char>(gin)), std::istreambuf_iterator<char>());
  ASSERT_GE(g.size(), 28u);
  auto u32 = [&g](size_t at) {
    return uint32_t(uint8_t(g[at])) | uint32_t(uint8_t(g[at + 1])) << 8 | uint32_t(uint8_t(g[at + 2])) << 16 |
           uint32_t(uint8_t(g[at + 3])) << 24;
  };
  EXPECT_EQ(g.substr(0, 4), "glTF");
  EXPECT_EQ(u32(4), 2u);
  EXPECT_EQ(u32(8), g.size());
  const uint32_t json_len = u32(12);
  EXPECT_EQ(g.substr(16, 4), "JSON");
  const std::string json = g.substr(20, json_len);
  EXPECT_NE(json.find("\"POSITION\":0"), std::string::npos);
  EXPECT_NE(json.find("\"count\":" + std::to_string(6 * quads.size())), std::string::npos);  // indices
  const uint32_t bin_len = u32(20 + json_len);
  EXPECT_EQ(g.substr(24 + json_len, 3), "BIN");
  EXPECT_EQ(28 + json_len + bin_len, g.size());
  EXPECT_EQ(bin_len, v * 24 + 6 * quads.size() * 4);  // positions and normals, then indices
  EXPECT_THROW(write_carpet_mesh((dir / "c.xyz").string(), c, quads), UserError);
  EXPECT_FALSE(std::filesystem::exists(dir / "c.xyz"));
}

TEST(Carpet, BadSettingsAreRefused) {
  const Heightfield t = tilted_plane();
  CarpetSettings s;
  s.spacing = 0;
  EXPECT_THROW(Carpet(t, s), UserError);
  s.spacing = 0.001f;  // 40 m at 1 mm: more than 4096 quads a side
  EXPECT_THROW(Carpet(t, s), UserError);
}

TEST(Carpet, ASpikeOverTheWaterIsADrop) {
  const Heightfield t = tilted_plane();
  Carpet c(t, {});  // 1 m spacing
  Particles p;
  for (int i = 10; i <= 20; ++i)
    for (int j = 10; j <= 20; ++j) p.push({float(i), float(j), t.height(i, j) + 0.4f}, {}, 0.3f, 1, 0);
  p.z[5 * 11 + 5] += 3.0f;   // (15, 15): a particle 3 m over the layer
  p.z[2 * 11 + 2] += 0.5f;   // (12, 12): a small bump in the surface
  c.update(p, 0.01f);
  EXPECT_EQ(c.vertex_class(15, 15), CarpetClass::drop);
  EXPECT_EQ(c.vertex_class(12, 12), CarpetClass::water);
  EXPECT_EQ(c.vertex_class(11, 18), CarpetClass::water);
  EXPECT_EQ(c.vertex_class(25, 25), CarpetClass::none);
}

TEST(Carpet, ClassesFollowTheirRuleInsideTheCarpetAndOnItsEdges) {
  // Particles scattered over the whole carpet, its edges and corners too, some of them
  // wider than a spacing, move for 30 updates. After each, every vertex's support,
  // height and class are found again here from the particles and the rule, and the
  // carpet must agree: the tiles inside the carpet take a row of eight vertices at
  // once, those on its edges one vertex at a time, and both must follow the rule.
  const Heightfield t = tilted_plane();
  CarpetSettings s;
  s.spacing = 0.5f;
  Carpet c(t, s);
  const int nv = c.vertices_x();
  ASSERT_GT(nv, 24);  // tiles of 8 inside the carpet, and others on its edges
  Rng rng(5);
  Particles p;
  for (int k = 0; k < 1500; ++k) {
    const float x = static_cast<float>(rng.uniform(0, 40)), y = static_cast<float>(rng.uniform(0, 40));
    const float r = k % 50 == 0 ? 0.6f : 0.2f;  // a few reach past their nearest vertex
    p.push({x, y, t.height(x, y) + static_cast<float>(rng.uniform(0.0, 3.0))},
           {static_cast<float>(rng.uniform(-1, 1)), static_cast<float>(rng.uniform(-1, 1)), 0}, r, 1, k);
  }
  const float none = -std::numeric_limits<float>::max();
  size_t checked_edge = 0, checked_inside = 0, drops = 0, water = 0, borders = 0;
  for (int round = 0; round < 30; ++round) {
    for (size_t k = 0; k < p.size(); ++k) {
      p.x[k] = std::clamp(p.x[k] + 0.2f * p.vx[k], 0.0f, 40.0f);
      p.y[k] = std::clamp(p.y[k] + 0.2f * p.vy[k], 0.0f, 40.0f);
    }
    if (round == 15) p.resize(p.size() / 3);  // most of the water leaves: carpet falls
    c.update(p, 0.03f);
    // The support and the tops, from the particles: the nearest vertex of each, and
    // every vertex within its radius.
    std::vector<float> top(static_cast<size_t>(nv) * nv, none);
    for (size_t k = 0; k < p.size(); ++k) {
      const int ci = static_cast<int>(std::lround((p.x[k] - c.x0()) / s.spacing));
      const int cj = static_cast<int>(std::lround((p.y[k] - c.y0()) / s.spacing));
      for (int j = std::max(cj - 2, 0); j <= std::min(cj + 2, nv - 1); ++j)
        for (int i = std::max(ci - 2, 0); i <= std::min(ci + 2, nv - 1); ++i) {
          const float dx = c.vertex_x(i) - p.x[k], dy = c.vertex_y(j) - p.y[k];
          const float d2 = dx * dx + dy * dy, r = p.radius[k];
          if ((i != ci || j != cj) && d2 >= r * r) continue;
          float& z = top[static_cast<size_t>(j) * nv + i];
          z = std::max(z, p.z[k] + std::sqrt(std::max(r * r - d2, 0.0f)));
        }
    }
    auto at = [&](int i, int j) { return top[static_cast<size_t>(j) * nv + i]; };
    for (int j = 0; j < nv; ++j)
      for (int i = 0; i < nv; ++i) {
        const CarpetClass got = c.vertex_class(i, j);
        const float z = at(i, j);
        if (z == none) {  // unsupported: border above its terrain, else nothing
          const bool above = c.height(i, j) > c.terrain_at(i, j);
          ASSERT_EQ(got, above ? CarpetClass::border : CarpetClass::none) << i << ", " << j << " round " << round;
          borders += above;
          continue;
        }
        ASSERT_NEAR(c.height(i, j), z, 1e-4f) << i << ", " << j << " round " << round;
        int supported = 0;
        float high = none;
        for (int b = std::max(j - 1, 0); b <= std::min(j + 1, nv - 1); ++b)
          for (int a = std::max(i - 1, 0); a <= std::min(i + 1, nv - 1); ++a)
            if ((a != i || b != j) && at(a, b) != none) {
              ++supported;
              high = std::max(high, at(a, b));
            }
        const float lift = 2 * s.spacing;
        const bool drop = supported == 0 || (supported < 5 && z > c.terrain_at(i, j) + lift) || !(high + lift >= z);
        ASSERT_EQ(got, drop ? CarpetClass::drop : CarpetClass::water) << i << ", " << j << " round " << round;
        drops += drop;
        water += !drop;
        (i < 8 || j < 8 || i >= nv - 9 || j >= nv - 9 ? checked_edge : checked_inside) += 1;
      }
  }
  // The rule was put to work: on the edges and inside, all three classes.
  EXPECT_GT(checked_edge, 1000u);
  EXPECT_GT(checked_inside, 10000u);
  EXPECT_GT(drops, 100u);
  EXPECT_GT(water, 1000u);
  EXPECT_GT(borders, 100u);
}

namespace {

// A 1 m carpet with leaves of `leaf` x `leaf` vertices, after one update with p.
Carpet leaf_carpet(const Heightfield& t, int leaf, const Particles& p) {
  CarpetSettings s;
  s.spacing = 1.0f;
  s.leaf = leaf;
  Carpet c(t, s);
  c.update(p, 0.01f);
  return c;
}

}  // namespace

TEST(CarpetLeaf, TableFillsGapsBetweenSupportedVertices) {
  // 2 x 2 leaves, bit j * 2 + i: a lone vertex, a side and a full leaf keep their shape;
  // a diagonal pair closes the leaf, three corners fill the fourth.
  EXPECT_EQ(Carpet::leaf_fill(2, 0b0001), 0u);
  EXPECT_EQ(Carpet::leaf_fill(2, 0b0011), 0u);
  EXPECT_EQ(Carpet::leaf_fill(2, 0b1111), 0u);
  EXPECT_EQ(Carpet::leaf_fill(2, 0b0110), 0b1001u);
  EXPECT_EQ(Carpet::leaf_fill(2, 0b0111), 0b1000u);
  // 3 x 3: the four corners fill the edge midpoints, not the centre (no supported
  // neighbour of its own).
  EXPECT_EQ(Carpet::leaf_fill(3, 0b101000101), 0b010101010u);
  // A leaf's rows do not wrap: (2, 0) and (0, 1) are not neighbours of each other's gaps.
  EXPECT_EQ(Carpet::leaf_fill(3, 0b000001100), 0u);
}

TEST(CarpetLeaf, AGapHeldAtTheMeanOfItsNeighbours) {
  const Heightfield t = tilted_plane();
  // Particles over vertices (20, 20), (21, 20) and (20, 21) of a 1 m carpet, one
  // leaf of 2 x 2 vertices; vertex (21, 21) has none.
  Particles p;
  const float r = 0.3f;
  const float z[3] = {t.height(20, 20) + 1.0f, t.height(21, 20) + 1.2f, t.height(20, 21) + 1.4f};
  p.push({20, 20, z[0]}, {1, 0, 0}, r, 1, 0);
  p.push({21, 20, z[1]}, {2, 0, 0}, r, 1, 1);
  p.push({20, 21, z[2]}, {3, 0, 0}, r, 1, 2);
  for (int leaf : {1, 2}) {
    const Carpet c = leaf_carpet(t, leaf, p);
    const float held = 0.5f * ((z[1] + r) + (z[2] + r));
    if (leaf == 1) {
      EXPECT_LT(c.height(21, 21), c.terrain_at(21, 21)) << "without leaves the gap stays a hole";
    } else {
      EXPECT_FLOAT_EQ(c.height(21, 21), held);
      EXPECT_EQ(c.vertex_class(21, 21), CarpetClass::water);
      EXPECT_FLOAT_EQ(c.velocity(21, 21)[0], 2.5f);
    }
  }
}

TEST(CarpetLeaf, ClosesACheckerboardLayer) {
  // Particles on every second vertex (a checkerboard) of a 1 m carpet: with 2 x 2
  // leaves the diagonal pairs close their leaves.
  const Heightfield t = tilted_plane();
  Particles p;
  for (int j = 10; j < 30; ++j)
    for (int i = 10; i < 30; ++i)
      if ((i + j) % 2 == 0) p.push({float(i), float(j), t.height(float(i), float(j)) + 0.35f}, {}, 0.3f, 1, 0);
  double cover[2];
  for (int leaf : {1, 2}) {
    const Carpet c = leaf_carpet(t, leaf, p);
    cover[leaf - 1] = carpet_coverage(c, t, p, 0.8f, 0.25f).fraction();
  }
  EXPECT_GT(cover[1], cover[0] + 0.1) << cover[0] << " vs " << cover[1];
  EXPECT_GT(cover[1], 0.9);
}

TEST(CarpetThreads, TheSameCarpetForOneToFourThreads) {
  // Water that moves, jumps, falls and comes to rest over 40 updates, with 1 x 1 to
  // 4 x 4 leaves: heights, velocities, classes and the drawn quads are identical
  // whatever the thread count (each vertex sees its particles in their order). The
  // 3 x 3 and 4 x 4 leaves on a finer carpet (513 vertices a side), so that their
  // stripes of whole leaves and tiles still make four; a last run makes the update
  // inside a parallel region, where its team has one thread for four stripes.
  rivulet::test::ThreadScope guard;
  const Heightfield t = tilted_plane();
  for (int leaf : {1, 2, 3, 4}) {
    std::vector<float> ref_h, ref_u;
    std::vector<CarpetClass> ref_c;
    std::vector<uint32_t> ref_q;
    for (int threads : {1, 2, 3, 4, 0}) {
      const bool nested = threads == 0;  // 4 stripes, a team of one
      rivulet::set_thread_count(nested ? 4 : threads);
      CarpetSettings s;
      s.spacing = leaf > 2 ? 0.125f : 0.5f;
      s.leaf = leaf;
      Carpet c(t, s);
      Rng rng(11);
      Particles p;
      for (int k = 0; k < 2000; ++k) {
        const float x = static_cast<float>(rng.uniform(5, 35)), y = static_cast<float>(rng.uniform(0, 40));
        p.push({x, y, t.height(x, y) + static_cast<float>(rng.uniform(0.0, 2.0))},
               {static_cast<float>(rng.uniform(-1, 1)), static_cast<float>(rng.uniform(-1, 1)), 0}, 0.3f, 1, k);
      }
      for (int round = 0; round < 40; ++round) {
        for (size_t k = 0; k < p.size(); ++k) {
          p.x[k] = std::clamp(p.x[k] + 0.1f * p.vx[k], 0.0f, 40.0f);
          p.y[k] = std::clamp(p.y[k] + 0.1f * p.vy[k], 0.0f, 40.0f);
        }
        if (round == 20) p.resize(p.size() / 2);  // half the water leaves: carpet falls
        if (nested) {
#pragma omp parallel num_threads(2)
          {
            if (omp_get_thread_num() == 0) c.update(p, 0.03f);
          }
        } else {
          c.update(p, 0.03f);
        }
      }
      std::vector<float> h, u;
      std::vector<CarpetClass> cl;
      for (int j = 0; j < c.vertices_x(); ++j)
        for (int i = 0; i < c.vertices_x(); ++i) {
          h.push_back(c.height(i, j));
          u.push_back(c.velocity(i, j)[0]);
          cl.push_back(c.vertex_class(i, j));
        }
      std::vector<uint32_t> q;
      c.traverse(q);
      if (threads == 1) {
        ref_h = h, ref_u = u, ref_c = cl, ref_q = q;
        ASSERT_GT(q.size(), 1000u);
        continue;
      }
      EXPECT_EQ(h, ref_h) << threads << " threads, leaf " << leaf;
      EXPECT_EQ(u, ref_u) << threads << " threads, leaf " << leaf;
      EXPECT_TRUE(cl == ref_c) << threads << " threads, leaf " << leaf;
      EXPECT_EQ(q, ref_q) << threads << " threads, leaf " << leaf;
    }
  }
}
