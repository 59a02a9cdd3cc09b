// core/yaml_merge.h: the merge rules of variants, `--set` overrides and their errors, and YamlSources
// (the file of every node of a merged tree, and the flag of an overridden one).
#include "core/yaml_merge.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

std::string Emit(const YAML::Node& n) {
  YAML::Emitter out;
  out.SetMapFormat(YAML::Flow);
  out.SetSeqFormat(YAML::Flow);
  out << n;
  return out.c_str();
}

std::string Merged(const std::string& base, const std::string& variant) {
  return Emit(MergeYaml(YAML::Load(base), YAML::Load(variant)));
}

TEST(YamlMerge, MapsMergeKeyByKeyInTheBasesOrder) {
  EXPECT_EQ(Merged("{a: 1, b: {x: 1, y: 2}, c: 3}", "{b: {y: 5, z: 6}, a: 2, d: 4}"),
            "{a: 2, b: {x: 1, y: 5, z: 6}, c: 3, d: 4}");
}

TEST(YamlMerge, NamedListsMergeByNameAndAppendNewNames) {
  EXPECT_EQ(Merged("{objects: [{name: table, size: 1}, {name: cube, mass: 0.1, rgba: [1, 0]}]}",
                   "{objects: [{name: lid}, {name: cube, mass: 0.2}]}"),
            "{objects: [{name: table, size: 1}, {name: cube, mass: 0.2, rgba: [1, 0]}, {name: lid}]}");
}

TEST(YamlMerge, OtherListsAndValuesAreReplaced) {
  EXPECT_EQ(Merged("{modes: [state, rgb], low: [0, 0], n: 1, m: {a: 1}}", "{modes: [state], low: [1], m: 3}"),
            "{modes: [state], low: [1], n: 1, m: 3}");
  // A list that is not all named maps replaces a named one, and the other way round.
  EXPECT_EQ(Merged("{objects: [{name: a}]}", "{objects: [1, 2]}"), "{objects: [1, 2]}");
  EXPECT_EQ(Merged("{objects: [1]}", "{objects: [{name: a}]}"), "{objects: [{name: a}]}");
  // `!replace` replaces a named list (or a map) whole.
  const YAML::Node b = MergeYaml(YAML::Load("{cameras: [{name: front, w: 1}], m: {a: 1, b: 2}}"),
                                 YAML::Load("{cameras: !replace [{name: side}], m: !replace {c: 3}}"));
  EXPECT_EQ(b["cameras"].size(), 1u);
  EXPECT_EQ(b["cameras"][0]["name"].Scalar(), "side");
  EXPECT_FALSE(b["m"]["a"]);
  EXPECT_EQ(b["m"]["c"].Scalar(), "3");
}

TEST(YamlMerge, SourcesNameTheFileOfEveryMergedNode) {
  YAML::Node base = YAML::Load("a: 1\nb:\n  x: 1\n  y: 2\n");
  YAML::Node variant = YAML::Load("\n\nb:\n  y: 5\n");
  YamlSources sources("variant.yaml");
  sources.AddFile(base, "base.yaml");
  sources.AddFile(variant, "variant.yaml");
  const YAML::Node merged = MergeYaml(base, variant);
  EXPECT_EQ(sources.Locate(merged["b"]["x"]).ToString(), "base.yaml:3:6");
  EXPECT_EQ(sources.Locate(merged["b"]["y"]).ToString(), "variant.yaml:4:6");
  EXPECT_EQ(sources.FileOf(merged["a"]), "base.yaml");
  // A merged map is the variant's (a check of the whole is located where it was changed).
  EXPECT_EQ(sources.Locate(merged["b"]).ToString(), "variant.yaml:4:3");
}

std::string Overridden(const std::string& yaml, const std::vector<std::string>& sets) {
  YAML::Node root = YAML::Load(yaml);
  ApplyOverrides(sets, "task", &root, nullptr);
  return Emit(root);
}

std::string OverrideError(const std::string& yaml, const std::string& set) {
  try {
    Overridden(yaml, {set});
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

std::string ErrorOfCheck(const std::vector<std::string>& sets) {
  try {
    CheckOverrides(sets, {"task", "policy"});
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(YamlOverride, SetsPathsIntoMapsAndNamedLists) {
  const std::string task = "{n: 1, objects: [{name: table}, {name: drawer, joint: {friction_n: 1.0}}], modes: [a, b]}";
  EXPECT_EQ(Overridden(task, {"task.objects.drawer.joint.friction_n=2.5", "task.n=[0.1, 0.2]", "task.modes.1=c",
                              "task.new.key=x", "policy.n=7"}),
            "{n: [0.1, 0.2], objects: [{name: table}, {name: drawer, joint: {friction_n: 2.5}}], modes: [a, c], new: "
            "{key: x}}");
}

TEST(YamlOverride, BadPathsAndValuesNameTheFlag) {
  const std::string task = "{n: 1, objects: [{name: table}, {name: cabinet}, {name: drawer}], modes: [a]}";
  EXPECT_EQ(OverrideError(task, "task.objects.drawr.mass_kg=1"),
            "--set task.objects.drawr.mass_kg=1: no object named 'drawr' (objects: table, cabinet, drawer)");
  EXPECT_EQ(OverrideError(task, "task.n.x=1"),
            "--set task.n.x=1: 'task.n' is a value ('1'), not a map: it has no 'x'");
  EXPECT_THAT(OverrideError(task, "task.modes.3=b"), HasSubstr("'task.modes' is a list of 1 (index it with 0..0)"));
  EXPECT_THAT(OverrideError(task, "task.n=[1, 2"), HasSubstr("--set task.n=[1, 2: the value '[1, 2' is not YAML"));
  EXPECT_THAT(OverrideError(task, "task.n"), HasSubstr("--set task.n: expected <scope>.<key.path>=<value>"));
  EXPECT_THAT(OverrideError(task, "task.n="), HasSubstr("--set task.n=: needs a value after '='"));
  EXPECT_THAT(OverrideError(task, "task..n=1"), HasSubstr("empty key in 'task..n'"));
  EXPECT_EQ(ErrorOfCheck({"tsk.n=1"}), "--set tsk.n=1: 'tsk' is not a config this command takes: start the "
                                       "path with task, policy (e.g. task.<key>=<value>)");
}

}  // namespace
}  // namespace difftop
