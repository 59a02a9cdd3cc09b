// Bad task YAML of every kind fails with a located message; good YAML resolves fully.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "core/paths.h"
#include "core/yaml_io.h"
#include "tasks/registry.h"
#include "tests/tasks/task_config_testing.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

std::string Base() { return ReadFile(RepoRoot() + "/tasks/configs/lift_cube.yaml"); }

// Replaces the first occurrence of `from` in the base config.
std::string Edit(const std::string& from, const std::string& to) {
  return testing::EditedTaskYaml("lift_cube", from, to);
}

std::string ErrorOf(const std::string& yaml) { return testing::TaskConfigErrorOf(yaml); }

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
              HasSubstr("demos and eval seed ranges overlap: demos [0, 100) and eval [50, 100) share [50, 100)"));
  EXPECT_THAT(ErrorOf(Edit("validation: {episodes: 50, seed_start: 50000}", "validation: {episodes: 50, seed_start: 99990}")),
              HasSubstr("validation and eval seed ranges overlap: validation [99990, 100040) and eval [100000, 100050) "
                        "share [100000, 100040); the demonstration, validation and eval (test) seeds must be disjoint: "
                        "move eval.seed_start or use fewer episodes"));
  EXPECT_THAT(ErrorOf(Edit("validation: {episodes: 50, seed_start: 50000}", "validation: {episodes: 50, seed_start: 60}")),
              HasSubstr("demos and validation seed ranges overlap: demos [0, 100) and validation [60, 110)"));
  // Every shipped task has three disjoint ranges, validation strictly between demonstrations and test.
  for (const std::string& name : RegisteredTaskNames()) {
    const TaskConfig c = LoadTaskConfig(name);
    EXPECT_EQ(c.SplitOverlap(), "") << name;
    EXPECT_LE(c.demos.end(), c.validation.seed_start) << name;
    EXPECT_LE(c.validation.end(), c.eval.seed_start) << name;
  }
}

// "bad.yaml:<line>:<col>: " of the first occurrence of `text` in `yaml` (1-based, like yaml-cpp's marks).
std::string At(const std::string& yaml, const std::string& text) {
  const std::size_t at = yaml.find(text);
  EXPECT_NE(at, std::string::npos) << text;
  const std::size_t line_start = yaml.rfind('\n', at) == std::string::npos ? 0 : yaml.rfind('\n', at) + 1;
  const int line = 1 + static_cast<int>(std::count(yaml.begin(), yaml.begin() + at, '\n'));
  return "bad.yaml:" + std::to_string(line) + ":" + std::to_string(at - line_start + 1) + ": ";
}

// The base config with a jointed cube: `joint_yaml` is the block under "joint:".
std::string WithJoint(const std::string& joint_yaml) {
  return Edit("    rgba: [0.85, 0.15, 0.12, 1.0]\n",
              "    rgba: [0.85, 0.15, 0.12, 1.0]\n    joint:\n" + joint_yaml);
}

TEST(TaskConfig, BadJointParentIsLocatedAtTheJointAndListsTheObjects) {
  const std::string yaml = WithJoint("      parent: tabel\n");
  EXPECT_THAT(ErrorOf(yaml),
              StartsWith(At(yaml, "parent: tabel") +
                         "object 'cube': joint parent 'tabel' is not an object (objects: table, cube)"));
  const std::string self = WithJoint("      parent: cube\n");
  EXPECT_THAT(ErrorOf(self), StartsWith(At(self, "parent: cube") +
                                        "object 'cube': joint parent 'cube' is the object itself"));
}

TEST(TaskConfig, BadJointValuesAreLocated) {
  const std::string limits = WithJoint("      parent: table\n      lower_m: 0.2\n      upper_m: 0.1\n");
  EXPECT_THAT(ErrorOf(limits), StartsWith(At(limits, "parent: table") +
                                          "in task.objects[1].joint: joint: need lower_m < upper_m"));
  EXPECT_THAT(ErrorOf(WithJoint("      parent: table\n      axis: [0, 0, 0]\n")),
              HasSubstr("joint: axis must not be zero"));
  EXPECT_THAT(
      ErrorOf(WithJoint("      parent: table\n      type: revolute\n")),
      HasSubstr("'type' in task.objects[1].joint = 'revolute': expected type to be one of: prismatic"));
  EXPECT_THAT(ErrorOf(WithJoint("      parent: table\n      friction_n: -1\n")),
              HasSubstr("'friction_n' in task.objects[1].joint = -1.0 is out of range"));
  EXPECT_THAT(ErrorOf(WithJoint("      parent: table\n      axis: [1, 0]\n")),
              HasSubstr("'axis' in task.objects[1].joint: expected a sequence of 3 values"));
  EXPECT_THAT(ErrorOf(Edit("    rgba: [0.85, 0.15, 0.12, 1.0]\n",
                           "    rgba: [0.85, 0.15, 0.12, 1.0]\n    joint: prismatic\n")),
              HasSubstr("'joint' in task.objects[1]: expected a map, found 'prismatic'"));
}

// Writes the base config with the cube made of mesh `mesh_name` (holding `mesh_text`) beside it, and
// returns the loader's error.
std::string MeshError(const std::string& mesh_name, const std::string& mesh_text) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("difftop_task_config_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / mesh_name, std::ios::binary) << mesh_text;
  const std::string yaml =
      Edit("    shape: box\n    size_m: [0.04, 0.04, 0.04]", "    shape: mesh\n    mesh: " + mesh_name);
  std::ofstream(dir / "bad.yaml") << yaml;
  std::string message = "(no error)";
  try {
    LoadTaskConfig((dir / "bad.yaml").string());
  } catch (const ConfigError& e) {
    message = e.what();
  }
  std::filesystem::remove_all(dir);
  return message;
}

TEST(TaskConfig, BadMeshFileContentsAreLocatedAtTheObject) {
  // The mesh is found (beside the YAML), but it is not a mesh: the loader reads it, not the first reset.
  const std::string garbage = MeshError("garbage.obj", "this is not a mesh\n");
  EXPECT_THAT(garbage, HasSubstr("bad.yaml:23:5: object 'cube': mesh 'garbage.obj' ("));
  EXPECT_THAT(garbage, HasSubstr("garbage.obj): mesh file holds no triangles"));
  EXPECT_THAT(MeshError("empty.obj", ""), HasSubstr("object 'cube': mesh 'empty.obj' ("));
  EXPECT_THAT(MeshError("faces.obj", "v 0 0 0\nf 1 2 3\n"), HasSubstr("vertex index out of range"));
  EXPECT_THAT(MeshError("junk.stl", std::string("\x01\x02\x03\x04 not an STL")),
              HasSubstr("cannot load mesh (assimp: "));
}

TEST(TaskConfig, MissingRequiredKeysAreErrors) {
  EXPECT_THAT(ErrorOf(Edit("name: lift_cube\n", "")), HasSubstr("in task: missing key 'name'"));
  std::string s = Base();
  s = s.substr(0, s.find("cameras:")) + s.substr(s.find("observations:"));
  EXPECT_THAT(ErrorOf(s),
              StartsWith("bad.yaml:2:1: in task: missing key 'cameras' (a task needs at least one camera"));
  EXPECT_THAT(ErrorOf(""), HasSubstr("missing key 'name'"));
}

TEST(TaskConfig, CrossReferencesAreChecked) {
  EXPECT_THAT(ErrorOf(Edit("  - name: cube\n", "  - name: table\n")),
              HasSubstr("duplicate object name 'table'"));
  EXPECT_THAT(ErrorOf(Edit("observations:", "  - {name: front}\nobservations:")),
              HasSubstr("duplicate camera name 'front'"));
  EXPECT_THAT(ErrorOf(Edit("  frame: world\n", "  frame: world\n  cameras: [wrist]\n")),
              HasSubstr("pointcloud.cameras names 'wrist', which is not in cameras"));
  EXPECT_THAT(
      ErrorOf(Edit("observations: [state, rgb, pointcloud]", "metrics: [height]\nobservations: [state]")),
      HasSubstr("unknown metric 'height' for task class 'lift_cube' (valid: lift_height_m)"));
  EXPECT_THAT(
      ErrorOf(Edit("observations: [state, rgb, pointcloud]", "observations: [state, depth]")),
      HasSubstr(
          "task.observations[1] = 'depth': expected observations to be one of: state, rgb, pointcloud"));
}

TEST(TaskConfig, BadShapesAreLocated) {
  EXPECT_THAT(
      ErrorOf(Edit("    shape: box\n    size_m: [0.04, 0.04, 0.04]", "    shape: compound")),
      HasSubstr("bad.yaml:23:5: in task.objects[1]: shape 'compound' needs a non-empty 'parts' list"));
  EXPECT_THAT(
      ErrorOf(Edit("    shape: box\n    size_m: [0.04, 0.04, 0.04]",
                   "    shape: compound\n    parts:\n      - {shape: box, size: [0.1, 0.1, 0.1]}")),
      HasSubstr("unknown key 'size' in task.objects[1].parts[0] (valid: shape, size_m, radius_m, height_m"));
  EXPECT_THAT(ErrorOf(Edit("    shape: box\n    size_m: [0.04, 0.04, 0.04]", "    shape: cone")),
              HasSubstr("expected shape to be one of: box, sphere, cylinder, capsule, mesh, compound"));
  EXPECT_THAT(ErrorOf(Edit("    rgba: [0.85, 0.15, 0.12, 1.0]\n",
                           "    rgba: [0.85, 0.15, 0.12, 1.0]\n    texture: textures/nope.png\n")),
              HasSubstr("object 'cube': texture asset not found; looked in:"));
  EXPECT_THAT(
      ErrorOf(Edit("cube_xy_m: {low: [-0.1, -0.1], high: [0.1, 0.1]}",
                   "cube_xy_m: {low: [0.1, -0.1], high: [-0.1, 0.1]}")),
      HasSubstr("in task.randomization.cube_xy_m: need low and high of the same length with low <= high"));
}

TEST(TaskConfig, SyntaxErrorIsLocated) {
  EXPECT_THAT(ErrorOf(Edit("horizon_steps: 60", "horizon_steps: [60")), HasSubstr("YAML syntax error"));
}

}  // namespace
}  // namespace difftop
