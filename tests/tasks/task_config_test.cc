// Bad task YAML of every kind fails with a located message; good YAML resolves fully.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/paths.h"
#include "core/yaml_io.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

std::string Base() { return ReadFile(RepoRoot() + "/tasks/configs/lift_cube.yaml"); }

// Replaces the first occurrence of `from` in the base config.
std::string Edit(const std::string& from, const std::string& to) {
  std::string s = Base();
  const std::size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return s.replace(at, from.size(), to);
}

std::string ErrorOf(const std::string& yaml) {
  try {
    LoadTaskConfigFromString(yaml, "bad.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(TaskConfig, ShippedConfigResolves) {
  const TaskConfig c = LoadTaskConfig("lift_cube");
  EXPECT_EQ(c.name, "lift_cube");
  EXPECT_EQ(c.task_class, "lift_cube");
  EXPECT_EQ(c.substeps(), 24);
  EXPECT_EQ(c.success.at("lift_height_m"), 0.1);
  EXPECT_EQ(c.randomization.at("cube_xy_m").low.size(), 2u);
  EXPECT_EQ(c.metrics, std::vector<std::string>{"lift_height_m"});
  // The resolved config is itself a valid config that resolves to the same thing.
  const std::string resolved = ToYaml(c);
  EXPECT_EQ(ToYaml(LoadTaskConfigFromString(resolved, "resolved.yaml")), resolved);
}

TEST(TaskConfig, AcceptsNameOrPath) {
  EXPECT_EQ(LoadTaskConfig(RepoRoot() + "/tasks/configs/lift_cube.yaml").name, "lift_cube");
  try {
    LoadTaskConfig("lift_cubes");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("unknown task 'lift_cubes' (registered: lift_cube"));
  }
}

TEST(TaskConfig, UnknownKeyIsLocatedAndListsValidKeys) {
  const std::string e = ErrorOf(Edit("horizon_steps: 60", "horizon_step: 60"));
  EXPECT_THAT(e, StartsWith("bad.yaml:4:1: unknown key 'horizon_step' in task (valid: name, class, description, horizon_steps"));
  EXPECT_THAT(ErrorOf(Edit("    mass_kg: 0.1", "    mass: 0.1")), HasSubstr("unknown key 'mass' in task.objects[1]"));
  EXPECT_THAT(ErrorOf(Edit("  max_delta_yaw_rad: 0.2", "  max_delta_yaw: 0.2")), HasSubstr("unknown key 'max_delta_yaw' in task.robot"));
}

TEST(TaskConfig, WrongTypeIsLocated) {
  EXPECT_THAT(ErrorOf(Edit("horizon_steps: 60", "horizon_steps: sixty")),
              HasSubstr("bad.yaml:4:1: 'horizon_steps' in task: expected an integer, found 'sixty'"));
  EXPECT_THAT(ErrorOf(Edit("size_m: [0.04, 0.04, 0.04]", "size_m: 0.04")),
              HasSubstr("'size_m' in task.objects[1]: expected a sequence of 3 values, found '0.04'"));
}

TEST(TaskConfig, OutOfRangeNamesTheConstraint) {
  EXPECT_THAT(ErrorOf(Edit("fov_deg: 55", "fov_deg: 200")), HasSubstr("expected 1.0 <= fov_deg <= 170.0"));
  EXPECT_THAT(ErrorOf(Edit("lift_height_m: 0.1", "lift_height_m: 2.0")),
              HasSubstr("success.lift_height_m = 2.0 is out of range: expected 0.01 <= lift_height_m <= 0.3"));
  EXPECT_THAT(ErrorOf(Edit("control_hz: 10", "control_hz: 7")), HasSubstr("physics_hz must be a whole multiple of control_hz"));
}

TEST(TaskConfig, EmptyCameraListIsAnError) {
  std::string s = Base();
  s = s.substr(0, s.find("cameras:")) + "cameras: []\n" + s.substr(s.find("observations:"));
  EXPECT_THAT(ErrorOf(s), HasSubstr("'cameras' in task: expected a non-empty sequence"));
}

TEST(TaskConfig, MissingAssetNamesThePathAndWhereItLooked) {
  const std::string e = ErrorOf(Edit("    shape: box\n    size_m: [0.04, 0.04, 0.04]", "    shape: mesh\n    mesh: meshes/no_such.obj"));
  EXPECT_THAT(e, StartsWith("bad.yaml:"));
  EXPECT_THAT(e, HasSubstr("object 'cube': asset not found; looked in:"));
  EXPECT_THAT(e, HasSubstr("assets/meshes/no_such.obj"));
}

TEST(TaskConfig, ClassSpecificChecks) {
  EXPECT_THAT(ErrorOf(Edit("  cube_yaw_rad:", "  cube_roll_rad:")),
              HasSubstr("unknown randomization range 'cube_roll_rad' for task class 'lift_cube' (valid: cube_xy_m, cube_yaw_rad)"));
  EXPECT_THAT(ErrorOf(Edit("cube_xy_m: {low: [-0.1, -0.1], high: [0.1, 0.1]}", "cube_xy_m: {low: [-0.1], high: [0.1]}")),
              HasSubstr("randomization range 'cube_xy_m' needs 2 values"));
  EXPECT_THAT(ErrorOf(Edit("lift_height_m: 0.1", "height_m: 0.1")), HasSubstr("unknown success parameter 'height_m'"));
  EXPECT_THAT(ErrorOf(Edit("name: lift_cube", "name: lift_cube_v2\nclass: lift_cubez")),
              HasSubstr("unknown task class 'lift_cubez' (registered: lift_cube"));
  EXPECT_THAT(ErrorOf(Edit("  - name: cube\n", "  - name: box\n")), HasSubstr("task class 'lift_cube' needs an object named 'cube'"));
}

TEST(TaskConfig, SeedRangesMustBeDisjoint) {
  EXPECT_THAT(ErrorOf(Edit("eval: {episodes: 50, seed_start: 100000}", "eval: {episodes: 50, seed_start: 50}")),
              HasSubstr("demos and eval seed ranges overlap"));
}

TEST(TaskConfig, SyntaxErrorIsLocated) {
  EXPECT_THAT(ErrorOf(Edit("horizon_steps: 60", "horizon_steps: [60")), HasSubstr("YAML syntax error"));
}

}  // namespace
}  // namespace difftop
