// Task variants that inherit (`base:`): merged key by key and objects / cameras by name, the class from
// the base, errors located in the file that wrote the key (the variant's or the base's), cycles and
// unknown bases, assets relative to the file that named them, the shipped open_drawer_stiff variant, and
// `--set task.<path>=<value>` overrides with their errors at the flag.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "core/paths.h"
#include "core/yaml_io.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

class TaskInherit : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/difftop_inherit_XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  // Writes `text` to <scratch>/<name> (folders created) and returns the path.
  std::string Write(const std::string& name, const std::string& text) const {
    const std::string path = dir_ + "/" + name;
    std::filesystem::create_directories(DirName(path));
    std::ofstream(path) << text;
    return path;
  }
  std::string ErrorOf(const std::string& path, const std::vector<std::string>& sets = {}) const {
    try {
      LoadTaskConfig(path, sets);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "(no error)";
  }
  std::string dir_;
};

TEST_F(TaskInherit, MergesKeyByKeyAndTakesTheClassFromTheBase) {
  const TaskConfig base = LoadTaskConfig("lift_cube");
  const TaskConfig c = LoadTaskConfig(Write("tall.yaml",
                                            "base: lift_cube\n"
                                            "horizon_steps: 80\n"
                                            "robot: {home_position_m: [0.0, 0.0, 0.25]}\n"
                                            "pointcloud: {num_points: 128}\n"));
  EXPECT_EQ(c.name, "tall");  // no name: the file's
  EXPECT_EQ(c.task_class, "lift_cube");
  EXPECT_EQ(c.base_files, std::vector<std::string>{RepoRoot() + "/tasks/configs/lift_cube.yaml"});
  EXPECT_EQ(c.horizon_steps, 80);
  EXPECT_EQ(c.robot.home_position_m, (std::array<double, 3>{0.0, 0.0, 0.25}));
  EXPECT_EQ(c.robot.max_delta_pos_m, base.robot.max_delta_pos_m);
  EXPECT_EQ(c.robot.actions, base.robot.actions);
  EXPECT_EQ(c.pointcloud.num_points, 128);
  EXPECT_EQ(c.pointcloud.crop_min_m, base.pointcloud.crop_min_m);
  EXPECT_EQ(c.cameras.size(), base.cameras.size());
}

TEST_F(TaskInherit, MergesObjectsByNameAndAppendsNewOnes) {
  const TaskConfig base = LoadTaskConfig("lift_cube");
  const TaskConfig c = LoadTaskConfig(Write("heavy.yaml",
                                            "base: lift_cube\n"
                                            "name: lift_heavy\n"
                                            "objects:\n"
                                            "  - {name: cube, mass_kg: 0.3}\n"
                                            "  - {name: marker, shape: box, size_m: [0.02, 0.02, 0.001], "
                                            "collision: false}\n"));
  ASSERT_EQ(c.objects.size(), 3u);
  EXPECT_EQ(c.objects[0].name, "table");
  EXPECT_EQ(c.objects[1].name, "cube");
  EXPECT_EQ(c.objects[2].name, "marker");
  EXPECT_EQ(c.objects[1].mass_kg, 0.3);
  EXPECT_EQ(c.objects[1].geometry.size_m, base.FindObject("cube")->geometry.size_m);
  EXPECT_EQ(c.objects[1].rgba, base.FindObject("cube")->rgba);
  EXPECT_FALSE(c.objects[2].collision);
  EXPECT_EQ(ToYaml(c.objects[0]), ToYaml(base.objects[0]));
}

TEST_F(TaskInherit, ReplacesOtherListsAndReplaceTaggedOnes) {
  const TaskConfig c = LoadTaskConfig(Write("side.yaml",
                                            "base: lift_cube\n"
                                            "observations: [state]\n"
                                            "randomization: {cube_xy_m: {low: [0.0, 0.0], high: [0.05, 0.05]}}\n"
                                            "cameras: !replace\n"
                                            "  - {name: side, position_m: [0.1, -0.6, 0.4], look_at_m: [0, 0, 0]}\n"));
  EXPECT_EQ(c.observations, std::vector<std::string>{"state"});
  EXPECT_EQ(c.randomization.at("cube_xy_m").low, (std::vector<double>{0.0, 0.0}));
  EXPECT_EQ(c.randomization.at("cube_yaw_rad").low, LoadTaskConfig("lift_cube").randomization.at("cube_yaw_rad").low);
  ASSERT_EQ(c.cameras.size(), 1u);
  EXPECT_EQ(c.cameras[0].name, "side");
  // Without the tag, a camera of a new name is added to the base's.
  const TaskConfig both = LoadTaskConfig(Write("two.yaml", "base: lift_cube\ncameras:\n  - {name: side}\n"));
  ASSERT_EQ(both.cameras.size(), 2u);
  EXPECT_EQ(both.cameras[0].name, "front");
}

TEST_F(TaskInherit, BasesChainAndAPathIsRelativeToTheVariantsFile) {
  Write("bases/mid.yaml", "base: lift_cube\nname: mid\nhorizon_steps: 70\n");
  const TaskConfig c = LoadTaskConfig(Write("variants/top.yaml", "base: ../bases/mid.yaml\ncontrol_hz: 20\n"));
  EXPECT_EQ(c.name, "top");
  EXPECT_EQ(c.task_class, "lift_cube");
  EXPECT_EQ(c.horizon_steps, 70);
  EXPECT_EQ(c.control_hz, 20.0);
  EXPECT_EQ(c.base_files.size(), 2u);
}

TEST_F(TaskInherit, ACycleIsAnErrorNamingTheChain) {
  const std::string a = Write("a.yaml", "base: b.yaml\n");
  Write("b.yaml", "name: b\nbase: a.yaml\n");
  const std::string e = ErrorOf(a);
  EXPECT_THAT(e, StartsWith(dir_ + "/b.yaml:2:1: the bases form a cycle: " + dir_ + "/a.yaml -> " + dir_ +
                            "/b.yaml -> " + dir_ + "/a.yaml"));
  EXPECT_THAT(ErrorOf(Write("self.yaml", "base: self.yaml\n")), HasSubstr("cycle"));
}

TEST_F(TaskInherit, AnUnknownBaseIsLocatedAtItsKey) {
  EXPECT_THAT(ErrorOf(Write("v.yaml", "name: v\nbase: lift_cubez\n")),
              StartsWith(dir_ + "/v.yaml:2:7: unknown base task 'lift_cubez' (shipped: lift_cube, push_t"));
  EXPECT_THAT(ErrorOf(Write("w.yaml", "base: nothere/base.yaml\n")),
              StartsWith(dir_ + "/w.yaml:1:7: base 'nothere/base.yaml': no such file (looked for " + dir_ +
                         "/nothere/base.yaml"));
}

TEST_F(TaskInherit, ErrorsNameTheFileThatWroteTheKey) {
  // A bad key and a bad value written by the variant: the variant's file, line and column.
  EXPECT_THAT(ErrorOf(Write("v1.yaml", "base: lift_cube\nobjects:\n  - {name: cube, mas_kg: 1}\n")),
              StartsWith(dir_ + "/v1.yaml:3:18: unknown key 'mas_kg' in task.objects[1]"));
  EXPECT_THAT(ErrorOf(Write("v2.yaml", "base: lift_cube\nobjects:\n  - name: cube\n    friction: -1\n")),
              StartsWith(dir_ + "/v2.yaml:4:5: 'friction' in task.objects[1] = -1.0 is out of range"));
  // The same mistakes in the base: the base's file, also when the variant merges into that object.
  Write("base.yaml", ReadFile(RepoRoot() + "/tasks/configs/lift_cube.yaml") + "horizon_step: 5\n");
  const std::string v3 = Write("v3.yaml", "base: base.yaml\nobjects:\n  - {name: cube, mass_kg: 0.2}\n");
  EXPECT_THAT(ErrorOf(v3), StartsWith(dir_ + "/base.yaml:"));
  EXPECT_THAT(ErrorOf(v3), HasSubstr("unknown key 'horizon_step' in task"));
  std::string bad_cube = ReadFile(RepoRoot() + "/tasks/configs/lift_cube.yaml");
  bad_cube.replace(bad_cube.find("mass_kg: 0.1"), 12, "mass_kg: -0.1");
  Write("bad_cube.yaml", bad_cube);
  const std::string e = ErrorOf(Write("v4.yaml", "base: bad_cube.yaml\nobjects:\n  - {name: cube, friction: 0.5}\n"));
  EXPECT_THAT(e, StartsWith(dir_ + "/bad_cube.yaml:26:5: 'mass_kg' in task.objects[1] = -0.1 is out of range"));
  // A check of a merged map as a whole is located in the variant that changed it.
  EXPECT_THAT(ErrorOf(Write("v6.yaml", "base: lift_cube\neval: {seed_start: 10}\n")),
              StartsWith(dir_ + "/v6.yaml:1:1: in task: demos and eval seed ranges overlap"));
  // A class check that involves the merged whole is located in the variant when it wrote the key.
  EXPECT_THAT(ErrorOf(Write("v5.yaml", "base: lift_cube\nsuccess: {lift_height_mm: 1}\n")),
              StartsWith(dir_ + "/v5.yaml:2:11: unknown success parameter 'lift_height_mm'"));
}

TEST_F(TaskInherit, MeshesStayRelativeToTheFileThatNamedThem) {
  Write("assets_base/tri.obj", "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n");
  std::string base = ReadFile(RepoRoot() + "/tasks/configs/lift_cube.yaml");
  const std::string box = "    shape: box\n    size_m: [0.04, 0.04, 0.04]";
  base.replace(base.find(box), box.size(), "    shape: mesh\n    mesh: tri.obj");
  Write("assets_base/base.yaml", base);
  const TaskConfig c = LoadTaskConfig(Write("elsewhere/v.yaml", "base: ../assets_base/base.yaml\nhorizon_steps: 30\n"));
  EXPECT_EQ(c.FindObject("cube")->geometry.mesh, "tri.obj");
  EXPECT_EQ(c.FindObject("cube")->geometry.source_dir, dir_ + "/elsewhere/../assets_base");
  // A mesh the variant names is relative to the variant.
  EXPECT_THAT(ErrorOf(Write("elsewhere/w.yaml", "base: ../assets_base/base.yaml\nobjects: [{name: cube, mesh: tri.obj}]\n")),
              HasSubstr("tri.obj"));
}

TEST_F(TaskInherit, OpenDrawerStiffChangesOnlyTheFrictionAndTheName) {
  const TaskConfig stiff = LoadTaskConfig("open_drawer_stiff");
  TaskConfig expected = LoadTaskConfig("open_drawer");
  EXPECT_EQ(stiff.name, "open_drawer_stiff");
  EXPECT_EQ(stiff.task_class, "open_drawer");
  ASSERT_NE(stiff.FindObject("drawer"), nullptr);
  EXPECT_GT(stiff.FindObject("drawer")->joint->friction_n, expected.FindObject("drawer")->joint->friction_n);
  EXPECT_GE(stiff.randomization.at("joint_friction_n").low[0], expected.randomization.at("joint_friction_n").high[0]);
  // Everything else equals open_drawer's resolved config.
  expected.name = stiff.name;
  for (ObjectConfig& o : expected.objects) {
    if (o.name == "drawer") o.joint->friction_n = stiff.FindObject("drawer")->joint->friction_n;
  }
  expected.randomization["joint_friction_n"] = stiff.randomization.at("joint_friction_n");
  expected.description = stiff.description;
  EXPECT_EQ(ToYaml(stiff), ToYaml(expected));
}

TEST_F(TaskInherit, SetOverridesTheMergedTreeBeforeItIsChecked) {
  const TaskConfig c = LoadTaskConfig("open_drawer", {"task.objects.drawer.joint.friction_n=2.5", "task.horizon_steps=40",
                                                      "task.randomization.cabinet_yaw_rad.low=[-0.1]",
                                                      "policy.train.steps=3"});
  EXPECT_EQ(c.FindObject("drawer")->joint->friction_n, 2.5);
  EXPECT_EQ(c.horizon_steps, 40);
  EXPECT_EQ(c.randomization.at("cabinet_yaw_rad").low, std::vector<double>{-0.1});
  EXPECT_EQ(c.overrides, (std::vector<std::string>{"task.objects.drawer.joint.friction_n=2.5", "task.horizon_steps=40",
                                                   "task.randomization.cabinet_yaw_rad.low=[-0.1]"}));
  EXPECT_THAT(RecordedTaskYaml(c), StartsWith("# --set task.objects.drawer.joint.friction_n=2.5\n# --set "
                                              "task.horizon_steps=40\n"));
  // On a variant too, after its base is merged in.
  EXPECT_EQ(LoadTaskConfig("open_drawer_stiff", {"task.objects.drawer.joint.friction_n=9.0"})
                .FindObject("drawer")
                ->joint->friction_n,
            9.0);
  // Without overrides the recorded config is exactly the resolved one.
  EXPECT_EQ(RecordedTaskYaml(LoadTaskConfig("open_drawer")), ToYaml(LoadTaskConfig("open_drawer")));
}

TEST_F(TaskInherit, BadSetPathsAndValuesNameTheFlag) {
  EXPECT_EQ(ErrorOf("open_drawer", {"task.objects.drawr.joint.friction_n=2.0"}),
            "--set task.objects.drawr.joint.friction_n=2.0: no object named 'drawr' (objects: table, cabinet, drawer)");
  EXPECT_EQ(ErrorOf("open_drawer", {"task.horizon_steps=abc"}),
            "--set task.horizon_steps=abc: 'horizon_steps' in task: expected an integer, found 'abc'");
  EXPECT_EQ(ErrorOf("open_drawer", {"task.objects.drawer.joint.friction_n=-1"}),
            "--set task.objects.drawer.joint.friction_n=-1: 'friction_n' in task.objects[2].joint = -1.0 is out of "
            "range: expected friction_n >= 0.0");
  EXPECT_THAT(ErrorOf("open_drawer", {"task.objects.drawer.joint.frction=1"}),
              StartsWith("--set task.objects.drawer.joint.frction=1: unknown key 'frction' in task.objects[2].joint"));
  EXPECT_THAT(ErrorOf("open_drawer", {"task.success.open_fraction=2"}),
              StartsWith("--set task.success.open_fraction=2: success.open_fraction = 2.0 is out of range"));
  EXPECT_THAT(ErrorOf("open_drawer", {"task.horizon_steps.max=1"}),
              StartsWith("--set task.horizon_steps.max=1: 'task.horizon_steps' is a value ('50'), not a map"));
}

}  // namespace
}  // namespace difftop
