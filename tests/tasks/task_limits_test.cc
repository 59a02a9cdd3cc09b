// Issue 13 item 5: values that size memory or time, and physical values, have bounds in the task schema
// (core/limits.h), each a located error that names the limit. Before: num_points 1e8 allocated 4.5 GB and
// failed in PCL, size_m 1e308 was accepted until the renderer refused the mesh, gravity 1e308 was accepted
// silently, a duplicate key kept its first value, and demos.episodes had no upper bound.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/paths.h"
#include "tasks/registry.h"
#include "tests/tasks/task_config_testing.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

std::string Edit(const std::string& from, const std::string& to) {
  return testing::EditedTaskYaml("lift_cube", from, to);
}

std::string ErrorOf(const std::string& yaml) { return testing::TaskConfigErrorOf(yaml); }

TEST(TaskLimits, SizesOfMemoryAndTimeAreBounded) {
  EXPECT_EQ(ErrorOf(Edit("num_points: 512", "num_points: 100000000")),
            "bad.yaml:53:3: 'num_points' in task.pointcloud = 1e+08 is out of range: expected 0.0 <= num_points "
            "<= 65536.0");
  EXPECT_THAT(ErrorOf(Edit("    width: 84", "    width: 2048")),
              HasSubstr("bad.yaml:39:5: 'width' in task.cameras[0] = 2048.0 is out of range: expected 8.0 <= "
                        "width <= 1024.0"));
  EXPECT_THAT(ErrorOf(Edit("    height: 84", "    height: 100000")), HasSubstr("height <= 1024.0"));
  EXPECT_THAT(ErrorOf(Edit("demos: {episodes: 100", "demos: {episodes: 1000000000")),
              HasSubstr("bad.yaml:55:9: 'episodes' in task.demos = 1e+09 is out of range: expected 0.0 <= "
                        "episodes <= 1e+06"));
  EXPECT_THAT(ErrorOf(Edit("eval: {episodes: 50", "eval: {episodes: 2000000")), HasSubstr("bad.yaml:57:8: 'episodes' in task.eval = 2e+06 is out of range"));
  EXPECT_THAT(ErrorOf(Edit("horizon_steps: 60", "horizon_steps: 1000000")),
              HasSubstr("bad.yaml:4:1: 'horizon_steps' in task = 1e+06 is out of range: expected 1.0 <= "
                        "horizon_steps <= 1e+05"));
}

TEST(TaskLimits, PhysicalValuesAreInSaneRanges) {
  EXPECT_EQ(ErrorOf(Edit("size_m: [0.04, 0.04, 0.04]", "size_m: [0.04, 1e308, 0.04]")),
            "bad.yaml:25:20: task.objects[1].size_m[1] = 1e+308 is out of range: expected 1e-04 <= size_m <= 10.0");
  EXPECT_THAT(ErrorOf(Edit("physics_hz: 240", "physics_hz: 240\ngravity_mps2: 1e308")),
              HasSubstr("bad.yaml:7:1: 'gravity_mps2' in task = 1e+308 is out of range: expected 0.0 <= "
                        "gravity_mps2 <= 100.0"));
  EXPECT_THAT(ErrorOf(Edit("mass_kg: 0.1", "mass_kg: 5e4")), HasSubstr("expected 0.0 <= mass_kg <= 1000.0"));
  EXPECT_THAT(ErrorOf(Edit("position_m: [0.0, 0.0, -0.025]", "position_m: [0.0, 0.0, -1e9]")),
              HasSubstr("bad.yaml:20:28: task.objects[0].position_m[2] = -1e+09 is out of range: expected -10.0 <= "
                        "position_m <= 10.0"));
  EXPECT_THAT(ErrorOf(Edit("max_delta_pos_m: 0.02", "max_delta_pos_m: 50")),
              HasSubstr("'max_delta_pos_m' in task.robot = 50.0 is out of range: expected 1e-06 <= max_delta_pos_m "
                        "<= 1.0"));
  EXPECT_THAT(ErrorOf(Edit("max_delta_yaw_rad: 0.2", "max_delta_yaw_rad: 100")),
              HasSubstr("max_delta_yaw_rad <= 3.2"));
  EXPECT_THAT(ErrorOf(Edit("look_at_m: [0.0, 0.0, 0.05]", "look_at_m: [0.0, 0.0, .inf]")),
              HasSubstr("bad.yaml:43:27: task.cameras[0].look_at_m[2] = .inf is out of range"));
  // The shipped tasks lie well inside every range.
  for (const std::string& name : RegisteredTaskNames()) EXPECT_NO_THROW(LoadTaskConfig(name)) << name;
}

TEST(TaskLimits, DuplicateKeysAreErrorsNamingBothLines) {
  EXPECT_EQ(ErrorOf(Edit("horizon_steps: 60", "horizon_steps: 60\nhorizon_steps: 80")),
            "bad.yaml:5:1: duplicate key 'horizon_steps' (first at line 4): YAML keeps only the first value; "
            "remove one of them");
  EXPECT_THAT(ErrorOf(Edit("    mass_kg: 0.1", "    mass_kg: 0.1\n    mass_kg: 0.2")),
              HasSubstr("bad.yaml:27:5: duplicate key 'mass_kg' (first at line 26)"));
}

}  // namespace
}  // namespace difftop
