// The flood maps (flood/map.h): read back through GDAL, the legend's colour bar holds the
// ramp, the scale bar is as long as it says, wet cells are coloured and dry ones not, the
// places and the dam are labelled, and the isochrones are drawn.
#include "flood/map.h"

#include <gdal_priv.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "io/canvas.h"
#include "rivulet/scene.h"
#include "test_support.h"

namespace {

using rivulet::test::model_from;
using rivulet::test::TempDir;

// A valley 400 x 300 m, a dam across it, a town hall in the water and a hill above it.
const char* kValley = R"(
name = "valley"
[terrain]
generator = "channel"
size = [400.0, 300.0]
cells = [81, 61]
slope = 0.02
depth = 20.0
bank_width = 80.0
bed_width = 120.0
[[dams]]
name = "weir"
line = [[100.0, 250.0], [300.0, 250.0]]
crest = 10.0
[[places]]
name = "town hall"
point = [200.0, 150.0]
[[places]]
name = "hill"
point = [20.0, 40.0]
)";

struct Rgb {
  int r, g, b;
};

struct Png {
  int w = 0, h = 0;
  std::vector<uint8_t> px;
  Rgb at(double x, double y) const {
    const size_t k = (static_cast<size_t>(std::lround(y)) * w + static_cast<size_t>(std::lround(x))) * 3;
    return {px[k], px[k + 1], px[k + 2]};
  }
};

Png read_png(const std::string& path) {
  GDALAllRegister();
  Png p;
  GDALDataset* ds = GDALDataset::Open(path.c_str(), GDAL_OF_RASTER);
  EXPECT_NE(ds, nullptr) << path;
  if (!ds) return p;
  EXPECT_STREQ(ds->GetDriver()->GetDescription(), "PNG");
  p.w = ds->GetRasterXSize(), p.h = ds->GetRasterYSize();
  p.px.resize(static_cast<size_t>(p.w) * p.h * 3);
  EXPECT_EQ(ds->RasterIO(GF_Read, 0, 0, p.w, p.h, p.px.data(), p.w, p.h, GDT_Byte, 3, nullptr, 3, 3 * p.w, 1, nullptr),
            CE_None);
  GDALClose(ds);
  return p;
}

TEST(FloodMap, HasItsLegendScaleBarLabelsAndWater) {
  const rivulet::Model m = model_from(kValley);
  const rivulet::Heightfield& t = m.terrain;
  // Wet: the bed's middle third (x in [140, 260] m), 0.5 to 3 m deep from west to east.
  std::vector<float> depth(t.heights().size(), 0), arrival(depth.size(), NAN);
  for (int j = 0; j < t.ny(); ++j)
    for (int i = 0; i < t.nx(); ++i) {
      const double x = t.x0() + i * t.dx(), y = t.y0() + j * t.dy();
      if (x >= 140 && x <= 260 && y <= 240) {
        depth[static_cast<size_t>(j) * t.nx() + i] = static_cast<float>(0.5 + 2.5 * (x - 140) / 120);
        arrival[static_cast<size_t>(j) * t.nx() + i] = static_cast<float>((240 - y) / 2);  // 0 to 120 s
      }
    }
  std::vector<rivulet::PlaceAnswer> answers(2);
  answers[0].name = "town hall", answers[0].reached = true;
  answers[1].name = "hill";
  rivulet::MapSpec s;
  s.title = "valley: largest depth";
  s.subtitle = "a test";
  s.legend = "largest depth (m)";
  s.values = &depth;
  s.show_above = 0.01;
  s.lo = 0, s.hi = 3;
  s.ramp = rivulet::depth_ramp();
  s.arrival = &arrival;
  s.isochrones = {30, 60, 90};
  s.answers = &answers;
  TempDir dir("map_test");
  const std::string path = dir.file("map.png");
  const rivulet::MapLayout L = rivulet::write_flood_map(path, m, s);
  const Png img = read_png(path);
  ASSERT_EQ(img.w, L.width);
  ASSERT_EQ(img.h, L.height);

  // The colour bar: the ramp's colour at a fifth and four fifths of the scale.
  const double cx = 0.5 * (L.ramp_x0 + L.ramp_x1);
  ASSERT_GT(L.ramp_y1 - L.ramp_y0, 100);
  for (double f : {0.2, 0.8}) {
    const Rgb got = img.at(cx, L.ramp_y1 - f * (L.ramp_y1 - L.ramp_y0));
    const uint32_t want = rivulet::detail::ramp_colour(s.ramp, f);
    EXPECT_NEAR(got.r, int(want >> 16), 6) << f;
    EXPECT_NEAR(got.g, int((want >> 8) & 255), 6) << f;
    EXPECT_NEAR(got.b, int(want & 255), 6) << f;
  }
  // Its tick labels: dark ink right of the bar.
  int ink = 0;
  for (int y = int(L.ramp_y0) - 8; y < int(L.ramp_y1) + 8; ++y)
    for (int x = int(L.ramp_x1) + 6; x < int(L.ramp_x1) + 40; ++x) {
      const Rgb c = img.at(x, y);
      ink += c.r + c.g + c.b < 200;
    }
  EXPECT_GT(ink, 40);

  // The scale bar: a round length, as long as the map's scale makes it, black then white.
  const double mant = L.scale_m / std::pow(10.0, std::floor(std::log10(L.scale_m)));
  EXPECT_TRUE(std::abs(mant - 1) < 1e-9 || std::abs(mant - 2) < 1e-9 || std::abs(mant - 5) < 1e-9) << L.scale_m;
  EXPECT_NEAR(L.scale_x1 - L.scale_x0, L.scale_m * L.px_per_m, 0.5);
  const double len = L.scale_x1 - L.scale_x0;
  const Rgb black = img.at(L.scale_x0 + len / 8, L.scale_y), white = img.at(L.scale_x0 + 3 * len / 8, L.scale_y);
  EXPECT_LT(black.r + black.g + black.b, 60);
  EXPECT_GT(white.r + white.g + white.b, 700);

  // Water: blue over the wet bed, none over the dry bank.
  const Rgb wet = img.at(L.px(170), L.py(60)), dry = img.at(L.px(40), L.py(200));
  EXPECT_GT(wet.b, wet.r + 40) << wet.r << "," << wet.g << "," << wet.b;
  EXPECT_LT(dry.b, dry.r + 10) << dry.r << "," << dry.g << "," << dry.b;
  // Deeper to the east: darker blue.
  const Rgb deep = img.at(L.px(250), L.py(60));
  EXPECT_LT(deep.r + deep.g, wet.r + wet.g);

  // The two places and the dam labelled; isochrones traced; the footer names the frame.
  EXPECT_EQ(L.labels, 3);
  EXPECT_GE(L.isochrone_lines, 3);
  EXPECT_EQ(L.crs, "local coordinates (no coordinate system)");
  // North is up: the arrow's tip is above its base, inside the map frame.
  EXPECT_GT(L.north_y, L.map_y0);
  EXPECT_LT(L.north_x, L.map_x1);
}

}  // namespace
