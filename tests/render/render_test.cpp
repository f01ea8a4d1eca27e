// Headless pictures, checked by what a person would check: water where the particles
// are and none elsewhere, the debug colours of the particle flags.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "rivulet/carpet.h"
#include "rivulet/render.h"

using namespace rivulet;

namespace {

Heightfield plane() {
  const int n = 41;  // 20 x 20 m, gently tilted
  std::vector<float> h(n * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) h[j * n + i] = 0.02f * i;
  return Heightfield(n, n, 0.5, 0.5, 0.0, 0.0, std::move(h));
}

bool is_water(const uint8_t* px) { return px[2] > px[0] + 40 && px[2] + 10 >= px[1]; }

// A pool of particles 0.4 m apart, 0.25 m above the terrain, within `radius` of (cx, cy),
// all moving at v, appended to p.
void add_pool(Particles& p, const Heightfield& t, float cx, float cy, float radius, Vec3 v = {}) {
  const float r = radius, x0 = cx - r + 0.2f, y0 = cy - r + 0.2f;
  for (float x = x0; x <= cx + r - 0.2f; x += 0.4f)
    for (float y = y0; y <= cy + r - 0.2f; y += 0.4f)
      if ((x - cx) * (x - cx) + (y - cy) * (y - cy) < r * r) p.push({x, y, t.height(x, y) + 0.25f}, v, 0.2f, 1, 0);
}

RenderSettings top_down(bool particles, bool carpet) {
  RenderSettings s;
  s.width = 320;
  s.height = 240;
  s.camera.set = true;
  s.camera.position = {10.0f, 9.99f, 30.0f};
  s.camera.target = {10.0f, 10.0f, 0.0f};
  s.camera.fov_deg = 25.0f;  // the terrain fills the view: no sky
  s.particles = particles;
  s.carpet = carpet;
  return s;
}

}  // namespace

TEST(Render, WaterWhereTheParticlesAreAndNowhereElse) {
  const Heightfield t = plane();
  Particles p;
  add_pool(p, t, 7, 10, 3);  // a pool of 3 m radius around (7, 10): a layer of particles
  CarpetSettings cs;
  cs.spacing = 0.4f;
  Carpet c(t, cs);
  c.update(p, 0.01f);
  Renderer r(t, top_down(false, true));
  std::vector<uint8_t> rgb;
  r.draw(&c, p, rgb);
  ASSERT_EQ(rgb.size(), 320u * 240u * 3u);
  auto pixel = [&](Vec3 w) {
    float x, y;
    EXPECT_TRUE(r.project(w, x, y));
    const int i = std::clamp(static_cast<int>(x), 0, 319), j = std::clamp(static_cast<int>(y), 0, 239);
    return &rgb[(static_cast<size_t>(j) * 320 + i) * 3];
  };
  // Inside the pool: water. Far from it: terrain, no water.
  size_t inside = 0, inside_water = 0, outside = 0, outside_water = 0;
  for (float x = 2.5f; x <= 17.5f; x += 0.5f)
    for (float y = 5.0f; y <= 15.0f; y += 0.5f) {
      const float d2 = (x - 7) * (x - 7) + (y - 10) * (y - 10);
      const uint8_t* px = pixel({x, y, t.height(x, y)});
      if (d2 < 4.0f) {
        ++inside;
        inside_water += is_water(px);
      } else if (d2 > 16.0f) {
        ++outside;
        outside_water += is_water(px);
      }
    }
  ASSERT_GT(inside, 20u);
  EXPECT_GT(inside_water, inside * 9 / 10);
  EXPECT_EQ(outside_water, 0u);
  // Without the carpet there is no water at all.
  Renderer bare(t, [] {
    RenderSettings s = top_down(false, false);
    return s;
  }());
  bare.draw(&c, p, rgb);
  size_t any = 0;
  for (size_t k = 0; k < rgb.size(); k += 3) any += is_water(&rgb[k]);
  EXPECT_EQ(any, 0u);
}

TEST(Render, DebugColoursFollowTheFlags) {
  const Heightfield t = plane();
  Particles p;
  p.push({6, 10, t.height(6, 10) + 0.6f}, {}, 0.5f, 1, 0);
  p.flags.back() = kFrozen;
  p.push({14, 10, t.height(14, 10) + 0.6f}, {}, 0.5f, 1, 1);
  p.flags.back() = kTouched;
  Renderer r(t, top_down(true, false));
  std::vector<uint8_t> rgb;
  r.draw(nullptr, p, rgb);
  float x, y;
  ASSERT_TRUE(r.project({6, 10, p.z[0]}, x, y));
  const uint8_t* frozen = &rgb[(static_cast<size_t>(y) * 320 + static_cast<size_t>(x)) * 3];
  EXPECT_GT(frozen[2], frozen[0] + 100) << "frozen: blue";
  ASSERT_TRUE(r.project({14, 10, p.z[1]}, x, y));
  const uint8_t* touched = &rgb[(static_cast<size_t>(y) * 320 + static_cast<size_t>(x)) * 3];
  EXPECT_GT(touched[0], touched[2] + 100) << "terrain contact: red";
  EXPECT_GT(touched[0], touched[1] + 100);
}

TEST(Render, StreaksFollowTheFlow) {
  // The same pool flowing along x, then along y: seen from above, the streaks make
  // the water vary less along the flow than across it.
  const Heightfield t = plane();
  auto grain = [&](Vec3 v, double& along_x, double& along_y) {
    Particles p;
    for (float x = 3.2f; x <= 10.8f; x += 0.4f)
      for (float y = 6.2f; y <= 13.8f; y += 0.4f)
        if ((x - 7) * (x - 7) + (y - 10) * (y - 10) < 14.0f) p.push({x, y, t.height(x, y) + 0.25f}, v, 0.2f, 1, 0);
    CarpetSettings cs;
    cs.spacing = 0.4f;
    Carpet c(t, cs);
    c.update(p, 0.01f);
    RenderSettings s = top_down(false, true);
    s.width = s.height = 400;
    Renderer r(t, s);
    std::vector<uint8_t> rgb;
    r.draw(&c, p, rgb, 0.0f);
    float cx, cy, ex, ey;
    ASSERT_TRUE(r.project({7, 10, t.height(7, 10)}, cx, cy));
    ASSERT_TRUE(r.project({9, 10, t.height(9, 10)}, ex, ey));
    const int half = static_cast<int>(std::abs(ex - cx));  // a 2 m half-width square inside the pool
    auto lum = [&](int x, int y) {
      const uint8_t* px = &rgb[(static_cast<size_t>(y) * 400 + x) * 3];
      return 0.3 * px[0] + 0.6 * px[1] + 0.1 * px[2];
    };
    along_x = along_y = 0;
    for (int y = int(cy) - half; y < int(cy) + half; ++y)
      for (int x = int(cx) - half; x < int(cx) + half; ++x) {
        along_x += std::abs(lum(x + 1, y) - lum(x, y));
        along_y += std::abs(lum(x, y + 1) - lum(x, y));
      }
  };
  double hx, hy, vx, vy;
  grain({3, 0, 0}, hx, hy);  // flow along world x = image x
  grain({0, 3, 0}, vx, vy);  // flow along world y = image up
  EXPECT_LT(hx, 0.7 * hy) << "flow along x: " << hx << " along x, " << hy << " along y";
  EXPECT_LT(vy, 0.7 * vx) << "flow along y: " << vx << " along x, " << vy << " along y";
  // Still water has no streaks: no grain either way beyond the flat shading.
  double sx, sy;
  grain({0, 0, 0}, sx, sy);
  EXPECT_LT(sx + sy, 0.3 * (hx + hy));
}

TEST(Render, OnlyTheVisibleCarpetIsBuilt) {
  // Water over the whole plane; a camera close over one corner sees a fraction of it,
  // and the frustum cut builds only the quads it can see.
  const Heightfield t = plane();
  Particles p;
  for (float x = 0.2f; x < 20.0f; x += 0.4f)
    for (float y = 0.2f; y < 20.0f; y += 0.4f) p.push({x, y, t.height(x, y) + 0.25f}, {}, 0.2f, 1, 0);
  CarpetSettings cs;
  cs.spacing = 0.4f;
  Carpet c(t, cs);
  c.update(p, 0.01f);
  std::vector<uint32_t> all;
  c.traverse(all);
  RenderSettings s = top_down(false, true);
  s.camera.position = {4.0f, 3.99f, 6.0f};
  s.camera.target = {4.0f, 4.0f, 0.0f};
  Renderer r(t, s);
  std::vector<uint8_t> rgb;
  r.draw(&c, p, rgb);
  EXPECT_GT(r.last_quads(), 50u);
  EXPECT_LT(r.last_quads(), all.size() / 5);
  // Still water over every pixel of the view: nothing visible was cut.
  size_t water = 0;
  for (size_t k = 0; k < rgb.size(); k += 3) water += is_water(&rgb[k]);
  EXPECT_GT(water, rgb.size() / 3 * 95 / 100);
}

TEST(Render, WavesRippleStillWater) {
  // Still water (no streaks): flat shading without waves, a ripple of the shading
  // with them, which moves with time.
  const Heightfield t = plane();
  Particles p;
  for (float x = 2.2f; x <= 17.8f; x += 0.4f)
    for (float y = 2.2f; y <= 17.8f; y += 0.4f) p.push({x, y, t.height(x, y) + 0.25f}, {}, 0.2f, 1, 0);
  CarpetSettings cs;
  cs.spacing = 0.4f;
  Carpet c(t, cs);
  c.update(p, 0.01f);
  auto grain = [&](bool waves, float time, std::vector<uint8_t>& rgb) {
    RenderSettings s = top_down(false, true);
    s.waves = waves;
    Renderer r(t, s);
    r.draw(&c, p, rgb, time);
    double g = 0;
    for (int y = 60; y < 180; ++y)
      for (int x = 100; x < 220; ++x) g += std::abs(int(rgb[(y * 320 + x + 1) * 3 + 1]) - int(rgb[(y * 320 + x) * 3 + 1]));
    return g;
  };
  std::vector<uint8_t> a, b, c2;
  const double flat = grain(false, 0.0f, a), rippled = grain(true, 0.0f, b);
  grain(true, 0.7f, c2);
  EXPECT_GT(rippled, 3.0 * flat + 100.0);
  EXPECT_NE(b, c2);  // the waves move
}

TEST(Render, DamWallsAreDrawnAndTheirBreachOpens) {
  const Heightfield t = plane();
  DamSettings d;
  d.line = {{2.0, 10.0}, {18.0, 10.0}};
  d.crest = 3.0;
  d.thickness = 1.0;
  d.breach = true;
  d.breach_time = 1.0;
  d.breach_width = 6.0;
  d.breach_at = 0.5;
  d.gap_floor = -2.0;
  // Seen from the south at a slant, so the wall's face shows against the terrain.
  RenderSettings s = top_down(false, false);
  s.camera.position = {10.0f, -8.0f, 14.0f};
  s.camera.target = {10.0f, 10.0f, 0.0f};
  s.camera.fov_deg = 40.0f;
  Renderer r(t, s);
  std::vector<uint8_t> bare, intact, breached;
  r.draw(nullptr, {}, bare);
  r.set_walls({d}, 0.0);
  r.draw(nullptr, {}, intact);
  r.set_walls({d}, 2.0);
  r.draw(nullptr, {}, breached);
  auto differs = [&](const std::vector<uint8_t>& a, const std::vector<uint8_t>& b, Vec3 w) {
    float x, y;
    EXPECT_TRUE(r.project(w, x, y));
    const size_t k = (static_cast<size_t>(y) * 320 + static_cast<size_t>(x)) * 3;
    return std::abs(a[k] - b[k]) + std::abs(a[k + 1] - b[k + 1]) + std::abs(a[k + 2] - b[k + 2]) > 12;
  };
  // Halfway up the wall's southern face, at the middle and beside the gap.
  const Vec3 middle{10.0f, 9.5f, 0.5f * (t.height(10, 10) + 3.0f)};
  const Vec3 side{4.0f, 9.5f, 0.5f * (t.height(4, 10) + 3.0f)};
  EXPECT_TRUE(differs(bare, intact, middle)) << "the wall is not drawn";
  EXPECT_TRUE(differs(bare, intact, side));
  EXPECT_FALSE(differs(bare, breached, middle)) << "the gap should show the terrain behind";
  EXPECT_TRUE(differs(bare, breached, side)) << "the wall beside the gap stands";
}

// The water mask: 255 where the surface is drawn, 0 elsewhere, matching the picture;
// one pool is one region, two apart are two; spray is not water.
TEST(Render, WaterMaskHasThePoolsAsRegions) {
  const Heightfield t = plane();
  auto pools = [&](std::initializer_list<Vec3> centres) {
    Particles p;
    for (const Vec3& c : centres) add_pool(p, t, c.x, c.y, 2);
    return p;
  };
  CarpetSettings cs;
  cs.spacing = 0.4f;
  Renderer r(t, top_down(false, true));
  for (int n : {1, 2}) {
    const Particles p = n == 1 ? pools({{7, 10, 0}}) : pools({{5, 10, 0}, {15, 10, 0}});
    Carpet c(t, cs);
    c.update(p, 0.01f);
    std::vector<uint8_t> rgb, mask;
    r.draw(&c, p, rgb, 0.0f, &mask);
    ASSERT_EQ(mask.size(), 320u * 240u);
    const MaskStats st = mask_stats(mask, 320, 240);
    EXPECT_EQ(st.regions, n);
    EXPECT_GT(st.water_pixels, 500u);
    if (n == 1) {
      EXPECT_DOUBLE_EQ(st.largest_share, 1.0);
    }
    // The mask agrees with the picture: every blue pixel is in it; beyond them it holds
    // only the pool's faint edge, where thin water is drawn nearly transparent (a third
    // as many pixels again here), and nothing far from a pool.
    size_t both = 0, mask_only = 0, picture_only = 0;
    for (size_t k = 0; k < mask.size(); ++k) {
      const bool m = mask[k] != 0, w = is_water(&rgb[3 * k]);
      both += m && w, mask_only += m && !w, picture_only += !m && w;
    }
    EXPECT_LE(picture_only * 100, both) << both << " " << mask_only << " " << picture_only;
    EXPECT_LT(mask_only * 2, both) << both << " " << mask_only << " " << picture_only;
    float px, py;
    ASSERT_TRUE(r.project({10.0f, 16.0f, t.height(10.0f, 16.0f)}, px, py));  // 6 m from any pool
    EXPECT_EQ(mask[static_cast<size_t>(py) * 320 + static_cast<size_t>(px)], 0);
  }
}

TEST(Render, MaskStatsCountEightConnectedRegions) {
  const int w = 8, h = 6;
  std::vector<uint8_t> m(w * h, 0);
  auto set = [&](int x, int y) { m[y * w + x] = 255; };
  set(0, 0), set(1, 1), set(2, 2);          // a diagonal: one region
  set(6, 0), set(7, 0), set(6, 1), set(7, 1);  // a square
  set(4, 5);                                // a single pixel
  const MaskStats st = mask_stats(m, w, h);
  EXPECT_EQ(st.regions, 3);
  EXPECT_EQ(st.water_pixels, 8u);
  EXPECT_DOUBLE_EQ(st.largest_share, 0.5);
  EXPECT_EQ(mask_stats(std::vector<uint8_t>(w * h, 0), w, h).regions, 0);
}

// Places on the terrain: a road is a dark line where it runs and nowhere else; a town's
// outline is red.
TEST(Render, PlacesAreDrawnOnTheTerrain) {
  const Heightfield t = plane();
  Renderer r(t, top_down(false, false));
  std::vector<uint8_t> bare, with;
  Particles none;
  r.draw(nullptr, none, bare);
  PlaceSettings road;
  road.kind = PlaceKind::line;
  road.points = {{2.0, 5.0}, {18.0, 5.0}};
  PlaceSettings town;
  town.kind = PlaceKind::polygon;
  town.points = {{6.0, 12.0}, {14.0, 12.0}, {14.0, 17.0}, {6.0, 17.0}, {6.0, 12.0}};
  r.set_places({road, town});
  r.draw(nullptr, none, with);
  auto at = [&](const std::vector<uint8_t>& img, float x, float y) {
    float px, py;
    EXPECT_TRUE(r.project({x, y, t.height(x, y)}, px, py));
    return &img[(static_cast<size_t>(py) * 320 + static_cast<size_t>(px)) * 3];
  };
  auto sum = [](const uint8_t* p) { return int(p[0]) + p[1] + p[2]; };
  int dark = 0;
  // The dots are 2 px here and anti-aliased: most points along the road are darker.
  for (float x = 4.0f; x <= 16.0f; x += 1.0f) dark += sum(at(with, x, 5.0f)) + 30 < sum(at(bare, x, 5.0f));
  EXPECT_GE(dark, 9);  // of 13 points along the road
  const uint8_t* edge = at(with, 10.0f, 12.0f);
  EXPECT_GT(edge[0], edge[1] + 60);  // red
  // Between the road and the town nothing changed.
  EXPECT_EQ(sum(at(with, 10.0f, 8.5f)), sum(at(bare, 10.0f, 8.5f)));
}

// Multisample anti-aliasing (render.samples): edges change, interiors do not.
TEST(Render, AntialiasingChangesOnlyTheEdges) {
  const Heightfield t = plane();
  PlaceSettings town;
  town.kind = PlaceKind::polygon;
  town.points = {{6.0, 6.0}, {14.0, 6.0}, {14.0, 14.0}, {6.0, 14.0}, {6.0, 6.0}};
  std::vector<uint8_t> img[2];
  Particles none;
  for (int k = 0; k < 2; ++k) {
    RenderSettings s = top_down(false, false);
    s.samples = k == 0 ? 1 : 4;
    s.camera.position = {10.0f, -8.0f, 14.0f};  // oblique: the terrain's far edge meets the sky
    Renderer r(t, s);
    r.set_places({town});
    r.draw(nullptr, none, img[k]);
  }
  size_t differ = 0;
  for (size_t p = 0; p < img[0].size(); p += 3)
    differ += std::abs(int(img[0][p]) - img[1][p]) + std::abs(int(img[0][p + 1]) - img[1][p + 1]) > 12;
  EXPECT_GT(differ, 50u);                       // the outline's and the horizon's edges
  EXPECT_LT(differ, img[0].size() / 3 / 10);    // the rest is the same picture
}

// The wet map: after the pool is drawn, the ground under it stays darker when the water
// is gone; ground it never covered is unchanged; off, nothing stays.
TEST(Render, WetGroundStaysDarker) {
  const Heightfield t = plane();
  Particles p;
  add_pool(p, t, 7, 10, 3);
  CarpetSettings cs;
  cs.spacing = 0.4f;
  for (bool on : {true, false}) {
    RenderSettings s = top_down(false, true);
    s.wet_map = on;
    Renderer r(t, s);
    Carpet wet(t, cs), dry(t, cs);
    wet.update(p, 0.01f);
    std::vector<uint8_t> before, with_water, after;
    Particles none;
    r.draw(&dry, none, before);
    r.draw(&wet, p, with_water);
    r.draw(&dry, none, after);
    auto at = [&](const std::vector<uint8_t>& img, float x, float y) {
      float px, py;
      EXPECT_TRUE(r.project({x, y, t.height(x, y)}, px, py));
      const uint8_t* q = &img[(static_cast<size_t>(py) * 320 + static_cast<size_t>(px)) * 3];
      return int(q[0]) + q[1] + q[2];
    };
    if (on) {
      EXPECT_LT(at(after, 7.0f, 10.0f), 0.8 * at(before, 7.0f, 10.0f));  // under the pool: darker
    } else {
      EXPECT_EQ(at(after, 7.0f, 10.0f), at(before, 7.0f, 10.0f));
    }
    EXPECT_EQ(at(after, 15.0f, 10.0f), at(before, 15.0f, 10.0f));  // never wet
  }
}

// Foam: a fast, shallow pool (Froude number well above 3) is whiter than the same
// pool still, or fast with the foam off.
TEST(Render, FoamWhitensFastShallowWater) {
  const Heightfield t = plane();
  auto brightness = [&](Vec3 v, bool foam) {
    Particles p;
    add_pool(p, t, 7, 10, 3, v);
    CarpetSettings cs;
    cs.spacing = 0.4f;
    Carpet c(t, cs);
    c.update(p, 0.01f);
    RenderSettings s = top_down(false, true);
    s.foam = foam;
    Renderer r(t, s);
    std::vector<uint8_t> rgb;
    r.draw(&c, p, rgb, 0.0f);
    double sum = 0;
    int n = 0;
    for (float x = 6.0f; x <= 8.0f; x += 0.1f)
      for (float y = 9.0f; y <= 11.0f; y += 0.1f) {
        float px, py;
        if (!r.project({x, y, t.height(x, y)}, px, py)) continue;
        const uint8_t* q = &rgb[(static_cast<size_t>(py) * 320 + static_cast<size_t>(px)) * 3];
        sum += q[0] + q[1] + q[2];
        ++n;
      }
    return sum / std::max(n, 1);
  };
  const double still = brightness({0, 0, 0}, true), fast = brightness({8, 0, 0}, true),
               fast_off = brightness({8, 0, 0}, false);
  EXPECT_GT(fast, still + 30);
  EXPECT_GT(fast, fast_off + 30);
}

// Shadows: a ridge 6 m high shades the ground on its far side from the sun (the sun is
// to the south-west, 50 degrees up: the shadow falls north-east, about 5 m long); the
// ground before it and far beyond is lit as without shadows.
TEST(Render, ARidgeCastsItsShadow) {
  const int n = 81;  // 20 x 20 m at 0.25 m
  std::vector<float> h(n * n, 0.0f);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      if (i * 0.25 >= 9.5 && i * 0.25 <= 10.5) h[j * n + i] = 6.0f;
  const Heightfield t(n, n, 0.25, 0.25, 0.0, 0.0, std::move(h));
  std::vector<uint8_t> img[2];
  Particles none;
  std::unique_ptr<Renderer> keep;
  for (int k = 0; k < 2; ++k) {
    RenderSettings s = top_down(false, false);
    s.shadows = k == 1;
    keep = std::make_unique<Renderer>(t, s);  // made before the last one goes: its end must not take this one's context
    keep->draw(nullptr, none, img[k]);
  }
  auto lum = [&](int k, float x, float y) {
    float px, py;
    EXPECT_TRUE(keep->project({x, y, t.height(x, y)}, px, py));
    const uint8_t* q = &img[k][(static_cast<size_t>(py) * 320 + static_cast<size_t>(px)) * 3];
    return int(q[0]) + q[1] + q[2];
  };
  EXPECT_LT(lum(1, 12.0f, 10.0f), 0.8 * lum(0, 12.0f, 10.0f));  // 1.5 m behind the ridge: in its shadow
  EXPECT_NEAR(lum(1, 7.0f, 10.0f), lum(0, 7.0f, 10.0f), 3);     // before it: lit
  EXPECT_NEAR(lum(1, 18.0f, 10.0f), lum(0, 18.0f, 10.0f), 3);   // 7.5 m beyond: lit again
}

// Spray is what is in the air: a lone drop 5 m up is a sprite, a lone drop on the ground
// (a thin film, which would make dot grids on a bed) is not.
TEST(Render, OnlyAirborneDropsAreSpray) {
  const Heightfield t = plane();
  CarpetSettings cs;
  cs.spacing = 1.0f;
  Renderer r(t, top_down(false, true));
  size_t sprites[2];
  for (int k = 0; k < 2; ++k) {
    Particles p;
    p.push({10.0f, 10.0f, t.height(10.0f, 10.0f) + (k == 0 ? 5.0f : 0.25f)}, {}, 0.2f, 1, 0);
    Carpet c(t, cs);
    c.update(p, 0.01f);
    std::vector<uint8_t> rgb;
    r.draw(&c, p, rgb);
    sprites[k] = r.last_sprites();
  }
  EXPECT_GE(sprites[0], 1u);
  EXPECT_EQ(sprites[1], 0u);
}
