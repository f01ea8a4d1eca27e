// Scene values out of range: each a UserError naming the key and what is expected.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "rivulet/scene.h"

namespace {

const char* kPlane = R"(
name = "plane"
[terrain]
generator = "plane"
size = [10.0, 10.0]
cells = [21, 21]
[[springs]]
position = [5.0, 7.0]
rate = 400.0
radius = [0.1, 0.15]
[[hydrographs]]
point = [5.0, 5.0]
radius = 0.1
table = [[0.0, 1.0], [10.0, 1.0]]
)";

// The message parse_scene throws for the scene with these overrides ("" if none).
std::string error_of(const std::vector<std::string>& sets, const std::string& text = kPlane) {
  try {
    rivulet::parse_scene(text, "test.toml", ".", sets);
  } catch (const rivulet::UserError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(SceneRanges, TheSceneAsGivenIsValid) { EXPECT_EQ(error_of({}), ""); }

TEST(SceneRanges, OutputIntervalsHaveAFloor) {
  EXPECT_NE(error_of({"output.interval=1e-12"}).find("output.interval: expected an interval >= 1e-06 s"),
            std::string::npos);
  EXPECT_NE(error_of({"output.frame_interval=1e-9"}).find("output.frame_interval: expected a frame interval >= 1e-06 s"),
            std::string::npos);
  EXPECT_NE(error_of({"flood.interval=1e-300"}).find("flood.interval: expected an interval >= 1e-06 s"),
            std::string::npos);
  EXPECT_NE(error_of({"flood.gauge_interval=1e-300"}).find("flood.gauge_interval: expected an interval >= 1e-06 s"),
            std::string::npos);
  EXPECT_EQ(error_of({"output.interval=0", "flood.interval=0", "flood.gauge_interval=0"}), "");  // 0 keeps its meaning
}

TEST(SceneRanges, EmissionRatesAreBounded) {
  EXPECT_NE(error_of({"springs[0].rate=1e300"}).find("springs[0].rate: expected a rate in [0, 1e+07] particles/s"),
            std::string::npos);
  EXPECT_EQ(error_of({"springs[0].rate=1e7"}), "");
  // 1e7 particles of radius 0.1 m (8e-3 m^3 each) are 8e4 m^3/s.
  EXPECT_NE(error_of({"springs[0].flow=1e5"}).find("springs[0].flow: expected a flow in [0, 80000] m^3/s"),
            std::string::npos);
  EXPECT_NE(error_of({"hydrographs[0].table=[[0.0, 1e300], [1.0, 0.0]]"}).find("hydrographs[0].table: row 0 has a flow"),
            std::string::npos);
}

TEST(SceneRanges, AnArrayIndexTooLargeForAnyArrayIsNotInIt) {
  const std::string e = error_of({"springs.99999999999999999999999.rate=1"});
  EXPECT_NE(e.find("--set springs[99999999999999999999999].rate: index 99999999999999999999999 is not in the array"),
            std::string::npos)
      << e;
}

TEST(SceneRanges, NamesStayInsideTheOutputDirectory) {
  for (const char* bad : {"name=\"../../x\"", "name=\"a/b\"", "name=\"..\"", "name=\"\"", "name=\"a\\\\b\""})
    EXPECT_NE(error_of({bad}).find("name: expected a name usable as a file name"), std::string::npos) << bad;
  EXPECT_EQ(error_of({"name=\"x'; touch PWNED; echo '\""}), "");  // odd, but a file name
}

TEST(SceneRanges, StringsWithNulAreRefused) {
  std::string text = kPlane;
  text.replace(text.find("name = \"plane\""), 14, "name = \"pl\\u0000ane\"");
  EXPECT_NE(error_of({}, text).find("test.toml:2: name: expected a string without NUL characters"), std::string::npos)
      << error_of({}, text);
  EXPECT_NE(error_of({"terrain.raster=\"a.tif\\u0000.png\"", "terrain.generator=\"\""}).find("without NUL"),
            std::string::npos);
}

TEST(SceneRanges, OnInstabilityIsStopOrRemove) {
  EXPECT_EQ(error_of({"sim.on_instability=\"remove\""}), "");
  EXPECT_NE(error_of({"sim.on_instability=\"maybe\""}).find("sim.on_instability: expected \"stop\" or \"remove\""),
            std::string::npos);
}
