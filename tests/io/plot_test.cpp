// Tests of rivulet::write_line_plot_png and rivulet::write_png_rgb: files read back through GDAL.
#include "rivulet/plot.h"

#include <gdal_priv.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "rivulet/core.h"
#include "test_support.h"

namespace fs = std::filesystem;
using rivulet::PlotSeries;
using rivulet::PlotSpec;
using rivulet::UserError;

namespace {

constexpr uint32_t kRed = 0xD62728;
constexpr uint32_t kBlue = 0x1F77B4;

struct Image {
  int width = 0, height = 0, bands = 0;
  std::string driver;
  std::vector<uint8_t> rgb;  // pixel-interleaved, top row first
  uint32_t at(int x, int y) const {
    const uint8_t* p = &rgb[(static_cast<size_t>(y) * width + x) * 3];
    return (uint32_t{p[0]} << 16) | (uint32_t{p[1]} << 8) | p[2];
  }
};

// Reads the first three bands of an image file through GDAL; fails the test when it cannot.
Image read_image(const std::string& path) {
  GDALAllRegister();
  Image img;
  GDALDatasetH ds = GDALOpen(path.c_str(), GA_ReadOnly);
  EXPECT_NE(ds, nullptr) << path;
  if (!ds) return img;
  img.width = GDALGetRasterXSize(ds);
  img.height = GDALGetRasterYSize(ds);
  img.bands = GDALGetRasterCount(ds);
  img.driver = GDALGetDriverShortName(GDALGetDatasetDriver(ds));
  if (img.bands >= 3) {
    img.rgb.resize(static_cast<size_t>(img.width) * img.height * 3);
    const CPLErr e =
        GDALDatasetRasterIO(ds, GF_Read, 0, 0, img.width, img.height, img.rgb.data(), img.width,
                            img.height, GDT_Byte, 3, nullptr, 3, 3 * img.width, 1);
    EXPECT_EQ(e, CE_None);
  }
  GDALClose(ds);
  return img;
}

// Names in dir that start with `stem` (the target file and any temporary siblings).
std::vector<std::string> entries_starting_with(const fs::path& dir, const std::string& stem) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind(stem, 0) == 0) out.push_back(name);
  }
  return out;
}

// Two series on log-log axes, A = 10 x above B = x over x in [1, 100].
PlotSpec two_series_spec() {
  PlotSpec spec;
  spec.title = "Error vs resolution";
  spec.x_label = "particles";
  spec.y_label = "L2 error";
  spec.log_x = spec.log_y = true;
  spec.width = 800;
  spec.height = 600;
  PlotSeries a{"A = 10 x", {}, {}, kRed, false};
  PlotSeries b{"B = x", {}, {}, kBlue, true};
  for (double x = 1; x <= 100.0001; x *= 1.25) {
    a.x.push_back(x), a.y.push_back(10 * x);
    b.x.push_back(x), b.y.push_back(x);
  }
  spec.series = {a, b};
  return spec;
}

class PlotTest : public ::testing::Test {
 protected:
  std::string file(const std::string& name) const { return dir_.file(name); }

  rivulet::test::TempDir dir_{"plot_test"};
};

TEST_F(PlotTest, LogLogPlotHasSizeBandsAndSeriesInTheRightPlaces) {
  const PlotSpec spec = two_series_spec();
  const std::string path = file("loglog.png");
  rivulet::write_line_plot_png(spec, path);

  const Image img = read_image(path);
  EXPECT_EQ(img.driver, "PNG");
  ASSERT_EQ(img.width, spec.width);
  ASSERT_EQ(img.height, spec.height);
  ASSERT_EQ(img.bands, 3);

  size_t white = 0, n_red = 0, n_blue = 0;
  double rows_red = 0, rows_blue = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const uint32_t c = img.at(x, y);
      if (c == 0xFFFFFF) ++white;
      if (c == kRed) ++n_red, rows_red += y;
      if (c == kBlue) ++n_blue, rows_blue += y;
    }
  // A 2 px line across most of the plot area gives well over a few hundred pixels.
  ASSERT_GT(n_red, 300u);
  ASSERT_GT(n_blue, 150u);  // dashed, so fewer
  const double mean_red = rows_red / n_red, mean_blue = rows_blue / n_blue;
  // A = 10 x lies one decade above B = x everywhere, so higher in the image (smaller rows):
  // A fills the upper half, B the lower half.
  EXPECT_LT(mean_red + 50, mean_blue);
  EXPECT_LT(mean_red, img.height / 2.0);
  EXPECT_GT(mean_blue, img.height / 2.0);

  const double white_fraction = static_cast<double>(white) / (img.width * img.height);
  EXPECT_GT(white_fraction, 0.85);
  EXPECT_LT(white_fraction, 0.995);  // something besides background was drawn

  // No temporary file is left beside the result.
  EXPECT_EQ(entries_starting_with(dir_.path(), "loglog.png"), std::vector<std::string>{"loglog.png"});
}

TEST_F(PlotTest, InvalidPointsAreSkippedAndPaletteColoursApply) {
  PlotSpec spec;
  spec.log_y = true;
  spec.width = spec.height = 200;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  PlotSeries s{"", {0, 1, 2, 3, 4}, {1, -5, nan, 100, 0}, 0, false};  // only 2 points usable
  spec.series = {s};
  const std::string path = file("palette.png");
  rivulet::write_line_plot_png(spec, path);
  const Image img = read_image(path);
  ASSERT_EQ(img.width, 200);
  ASSERT_EQ(img.height, 200);
  ASSERT_EQ(img.bands, 3);
  // rgb = 0 on the first series takes the first palette colour.
  size_t palette0 = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) palette0 += img.at(x, y) == 0x1F77B4;
  EXPECT_GT(palette0, 10u);  // the two markers at least
}

TEST_F(PlotTest, NothingToPlotThrowsAndWritesNoFile) {
  const std::string path = file("empty.png");
  PlotSpec spec;
  spec.title = "empty";
  EXPECT_THROW(rivulet::write_line_plot_png(spec, path), UserError);
  // Series whose points are all unusable are nothing to plot either.
  spec.log_x = true;
  spec.series.push_back(PlotSeries{"neg", {-1, 0}, {1, 2}, 0, false});
  EXPECT_THROW(rivulet::write_line_plot_png(spec, path), UserError);
  EXPECT_TRUE(entries_starting_with(dir_.path(), "empty.png").empty());
}

TEST_F(PlotTest, BadSizesAndMismatchedSeriesThrow) {
  const std::string path = file("bad.png");
  PlotSpec spec = two_series_spec();
  spec.width = 63;
  EXPECT_THROW(rivulet::write_line_plot_png(spec, path), UserError);
  spec.width = 640;
  spec.height = 8193;
  EXPECT_THROW(rivulet::write_line_plot_png(spec, path), UserError);
  spec.height = 480;
  spec.series[1].y.pop_back();
  EXPECT_THROW(rivulet::write_line_plot_png(spec, path), UserError);
  EXPECT_TRUE(entries_starting_with(dir_.path(), "bad.png").empty());
}

TEST_F(PlotTest, PngIntoMissingDirectoryThrowsAndLeavesNoTemporaryFile) {
  const int w = 4, h = 3;
  std::vector<uint8_t> rgb(w * h * 3, 128);
  const fs::path missing = dir_ / "no_such_dir";
  const std::string path = (missing / "out.png").string();
  std::string where;
  try {
    rivulet::write_png_rgb(path, w, h, rgb.data());
    ADD_FAILURE() << "write_png_rgb into a missing directory did not throw";
  } catch (const UserError& e) {
    where = e.where();
  }
  EXPECT_EQ(where, path);
  EXPECT_FALSE(fs::exists(missing));
  EXPECT_TRUE(entries_starting_with(dir_.path(), "").empty());
}

TEST_F(PlotTest, FailedRenameRemovesTheTemporaryFile) {
  // The target is a non-empty directory: the PNG itself is written, renaming it into place fails.
  const fs::path target = dir_ / "taken.png";
  fs::create_directories(target / "inside");
  const int w = 4, h = 3;
  std::vector<uint8_t> rgb(w * h * 3, 200);
  EXPECT_THROW(rivulet::write_png_rgb(target.string(), w, h, rgb.data()), UserError);
  EXPECT_EQ(entries_starting_with(dir_.path(), "taken.png"), std::vector<std::string>{"taken.png"});
  EXPECT_TRUE(fs::is_directory(target));
}

TEST_F(PlotTest, PngRoundTripsPixels) {
  const int w = 5, h = 3;
  std::vector<uint8_t> rgb(w * h * 3);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>(i * 7);
  const std::string path = file("pixels.png");
  rivulet::write_png_rgb(path, w, h, rgb.data());
  const Image img = read_image(path);
  ASSERT_EQ(img.width, w);
  ASSERT_EQ(img.height, h);
  ASSERT_EQ(img.bands, 3);
  EXPECT_EQ(img.rgb, rgb);
}

}  // namespace
