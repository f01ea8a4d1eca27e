// The output sinks a scene asks for, and the order the run walks them in.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "rivulet/scene.h"
#include "rivulet/sinks.h"

using namespace rivulet;

namespace {

std::vector<std::string> names(const Model& m, SinkOptions o) {
  std::vector<std::string> out;
  for (const auto& s : make_sinks(m, o)) {
    out.push_back(s->name());
    EXPECT_GT(std::string(s->writes()).size(), 5u) << s->name();  // each says what it writes
  }
  return out;
}

}  // namespace

TEST(Sinks, ChosenFromTheSceneInTheirOrder) {
  const Model flood = load_model("flood");
  using V = std::vector<std::string>;
  // No frames (they need EGL and are the render tests' business).
  EXPECT_EQ(names(flood, {true, false, 10}),
            (V{"terrain", "flood", "gauges", "discharge", "vectors", "particles", "summary"}));
  EXPECT_EQ(names(flood, {false, false, 10}), (V{"flood"}));  // no files: the answers only
  const Model rock = load_model("rock", {"output.carpet=ply", "output.vtp=false"});
  EXPECT_EQ(names(rock, {true, false, 10}), (V{"terrain", "carpet", "summary"}));
  EXPECT_EQ(names(rock, {false, false, 10}), (V{"carpet"}));  // built, for the summary, not written
  const Model plain = load_model("rock");
  EXPECT_EQ(names(plain, {true, false, 10}), (V{"terrain", "particles", "summary"}));
}
