// core/yaml_checks.h through ParseYamlFile / ParseYamlString: duplicate keys are errors naming both lines
// (yaml-cpp kept the first value silently), a directory or an oversized file is refused before parsing
// (a directory used to parse as an empty config, a 200 MB file was read whole), and aliases are walked once.
#include "core/yaml_checks.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/errors.h"
#include "core/yaml_io.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop {
namespace {

using testing::ErrorOf;
using ::testing::HasSubstr;

struct Body {
  double mass_kg = 1.0;
  std::vector<double> size = {1.0};
  template <class A>
  void Serialize(A* a) {
    a->Visit("mass_kg", &mass_kg);
    a->Visit("size", &size);
  }
};

struct Scene {
  std::string name;
  Body body;
  std::vector<Body> parts;
  template <class A>
  void Serialize(A* a) {
    a->Visit("name", &name);
    a->Visit("body", &body);
    a->Visit("parts", &parts);
  }
};

TEST(YamlChecks, DuplicateTopLevelKeyNamesBothLines) {
  const std::string e = ErrorOf<ConfigError>(
      [] { LoadYamlString<Scene>("name: a\nbody: {mass_kg: 2}\nname: b\n", "scene.yaml", "scene"); });
  EXPECT_EQ(e, "scene.yaml:3:1: duplicate key 'name' (first at line 1): YAML keeps only the first value; remove "
               "one of them");
}

TEST(YamlChecks, DuplicateNestedKeysAreFoundInMapsAndSequences) {
  EXPECT_THAT(ErrorOf<ConfigError>([] {
                LoadYamlString<Scene>("body:\n  mass_kg: 2\n  mass_kg: 3\n", "scene.yaml", "scene");
              }),
              HasSubstr("scene.yaml:3:3: duplicate key 'mass_kg' (first at line 2)"));
  EXPECT_THAT(ErrorOf<ConfigError>([] {
                LoadYamlString<Scene>("parts:\n  - {mass_kg: 1}\n  - {size: [1], mass_kg: 2, size: [2]}\n",
                                      "scene.yaml", "scene");
              }),
              HasSubstr("scene.yaml:3:29: duplicate key 'size' (first at line 3)"));
  // The same key in different maps is fine.
  const Scene s = LoadYamlString<Scene>("body: {mass_kg: 2}\nparts: [{mass_kg: 3}, {mass_kg: 4}]\n", "s.yaml", "scene");
  EXPECT_EQ(s.parts[1].mass_kg, 4.0);
}

TEST(YamlChecks, AliasesAreWalkedOnce) {
  // 20 levels of 4 aliases each would be 4^20 maps if expanded; the walk visits each anchor once.
  std::string yaml = "l0: &l0 {mass_kg: 1}\n";
  for (int i = 1; i <= 20; ++i) {
    const std::string p = "*l" + std::to_string(i - 1);
    yaml += "l" + std::to_string(i) + ": &l" + std::to_string(i) + " [" + p + ", " + p + ", " + p + ", " + p + "]\n";
  }
  EXPECT_NO_THROW(ParseYamlString(yaml, "alias.yaml"));
  EXPECT_THAT(ErrorOf<ConfigError>([] { ParseYamlString("a: &x {k: 1, k: 2}\nb: *x\n", "alias.yaml"); }),
              HasSubstr("alias.yaml:1:14: duplicate key 'k'"));
}

class YamlFileChecks : public testing::ScratchDirTest {};

TEST_F(YamlFileChecks, ADirectoryIsNotAnEmptyConfig) {
  const std::string dir = Path("configs");
  std::filesystem::create_directories(dir);
  EXPECT_EQ(ErrorOf<ConfigError>([&] { LoadYamlFile<Scene>(dir, "scene"); }),
            dir + ": is a directory, expected a YAML file (give the path of the .yaml file)");
}

TEST_F(YamlFileChecks, AFileOverTheLimitIsRefusedBeforeReading) {
  const std::string big = Path("big.yaml");
  { std::ofstream(big) << "name: a\n"; }
  std::filesystem::resize_file(big, 200u << 20);  // 200 MiB, sparse: nothing is written
  EXPECT_EQ(ErrorOf<ConfigError>([&] { LoadYamlFile<Scene>(big, "scene"); }),
            big + ": the file is 200.0 MiB, more than the limit of 16.0 MiB for a YAML config: is this the right "
                  "file?");
  std::filesystem::resize_file(big, kMaxYamlFileBytes + 1);
  EXPECT_THAT(ErrorOf<ConfigError>([&] { LoadYamlFile<Scene>(big, "scene"); }), HasSubstr("more than the limit"));
  const std::string ok = Path("ok.yaml");
  { std::ofstream(ok) << "name: a\n"; }
  EXPECT_EQ(LoadYamlFile<Scene>(ok, "scene").name, "a");
}

}  // namespace
}  // namespace difftop
