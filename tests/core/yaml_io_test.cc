#include "core/yaml_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace difftop {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

struct Inner {
  double x = 1.5;
  std::array<double, 3> p = {0.0, 0.0, 1.0};
  template <class A>
  void Serialize(A* a) {
    a->Visit("x", &x, Constraint::Range(0.0, 10.0));
    a->Visit("p", &p);
  }
};

struct Outer {
  std::string name = "default";
  int count = 3;
  bool flag = false;
  std::string mode = "world";
  std::vector<Inner> items;
  std::optional<double> maybe;
  std::map<std::string, Inner> named;
  std::vector<int> ids = {1, 2};
  SourceLocation where;
  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("name", &name, Constraint::NonEmpty());
    a->Visit("count", &count, Constraint::Positive());
    a->Visit("flag", &flag);
    a->Visit("mode", &mode, Constraint::OneOf({"world", "gripper"}));
    a->Visit("items", &items);
    a->Visit("maybe", &maybe);
    a->Visit("named", &named);
    a->Visit("ids", &ids, Constraint::NonNegative());
    a->Require(count < 100 || flag, "count >= 100 needs flag: true");
  }
};

std::string ErrorOf(const std::string& yaml) {
  try {
    LoadYamlString<Outer>(yaml, "cfg.yaml", "outer");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(YamlIo, DefaultsLiveInTheStruct) {
  const Outer o = LoadYamlString<Outer>("name: a\n", "cfg.yaml", "outer");
  EXPECT_EQ(o.name, "a");
  EXPECT_EQ(o.count, 3);
  EXPECT_FALSE(o.maybe.has_value());
  EXPECT_EQ(o.ids, (std::vector<int>{1, 2}));
  EXPECT_EQ(o.where.file, "cfg.yaml");
  EXPECT_EQ(o.where.line, 1);
}

TEST(YamlIo, EmptyDocumentGivesDefaults) {
  const Outer o = LoadYamlString<Outer>("", "cfg.yaml", "outer");
  EXPECT_EQ(o.name, "default");
}

TEST(YamlIo, ReadsNestedValues) {
  const Outer o = LoadYamlString<Outer>(
      "count: 7\nflag: true\nitems:\n  - {x: 2.5, p: [1, 2, 3]}\n  - x: 0\nmaybe: 0.25\n"
      "named: {a: {x: 4}}\nids: [5]\n",
      "cfg.yaml", "outer");
  EXPECT_EQ(o.count, 7);
  EXPECT_TRUE(o.flag);
  ASSERT_EQ(o.items.size(), 2u);
  EXPECT_EQ(o.items[0].x, 2.5);
  EXPECT_EQ(o.items[0].p[2], 3.0);
  EXPECT_EQ(o.items[1].x, 0.0);
  EXPECT_EQ(o.items[1].p[2], 1.0);  // default kept for the missing key
  EXPECT_EQ(*o.maybe, 0.25);
  EXPECT_EQ(o.named.at("a").x, 4.0);
  EXPECT_EQ(o.ids, std::vector<int>{5});
}

TEST(YamlIo, UnknownKeyListsValidKeys) {
  const std::string e = ErrorOf("name: a\ncuont: 3\n");
  EXPECT_THAT(e, StartsWith("cfg.yaml:2:1: "));
  EXPECT_THAT(e, HasSubstr("unknown key 'cuont' in outer"));
  EXPECT_THAT(e, HasSubstr("valid: name, count, flag, mode, items, maybe, named, ids"));
}

TEST(YamlIo, UnknownKeyInNestedSequenceIsLocated) {
  const std::string e = ErrorOf("items:\n  - x: 1\n  - y: 2\n");
  EXPECT_THAT(e, StartsWith("cfg.yaml:3:5: "));
  EXPECT_THAT(e, HasSubstr("unknown key 'y' in outer.items[1] (valid: x, p)"));
}

TEST(YamlIo, WrongTypeNamesExpectationAndValue) {
  EXPECT_THAT(ErrorOf("count: many\n"), HasSubstr("cfg.yaml:1:1: 'count' in outer: expected an integer, found 'many'"));
  EXPECT_THAT(ErrorOf("count: 1.5\n"), HasSubstr("expected an integer, found '1.5'"));
  EXPECT_THAT(ErrorOf("flag: maybe\n"), HasSubstr("expected true or false"));
  EXPECT_THAT(ErrorOf("items: 3\n"), HasSubstr("'items' in outer: expected a sequence, found '3'"));
  EXPECT_THAT(ErrorOf("items:\n  - {p: [1, 2]}\n"), HasSubstr("expected a sequence of 3 values"));
  EXPECT_THAT(ErrorOf("items:\n  - {x: abc}\n"), HasSubstr("'x' in outer.items[0]: expected a number, found 'abc'"));
}

TEST(YamlIo, OutOfRangeNamesTheConstraint) {
  EXPECT_THAT(ErrorOf("count: 0\n"), HasSubstr("'count' in outer = 0.0 is out of range: expected count > 0.0"));
  EXPECT_THAT(ErrorOf("items:\n  - {x: 11}\n"), HasSubstr("expected 0.0 <= x <= 10.0"));
  EXPECT_THAT(ErrorOf("ids: [1, -2]\n"), HasSubstr("outer.ids[1] = -2.0 is out of range: expected ids >= 0.0"));
  EXPECT_THAT(ErrorOf("mode: hand\n"), HasSubstr("'mode' in outer = 'hand': expected mode to be one of: world, gripper"));
  EXPECT_THAT(ErrorOf("name: ''\n"), HasSubstr("expected a non-empty string"));
}

TEST(YamlIo, CrossFieldRequirement) {
  EXPECT_THAT(ErrorOf("count: 200\n"), HasSubstr("count >= 100 needs flag: true"));
}

TEST(YamlIo, SyntaxErrorIsLocated) {
  EXPECT_THAT(ErrorOf("name: [a, b\ncount: 3\n"), HasSubstr("YAML syntax error"));
  EXPECT_THAT(ErrorOf("name: [a, b\ncount: 3\n"), StartsWith("cfg.yaml:"));
}

TEST(YamlIo, MissingFileNamesThePath) {
  try {
    LoadYamlFile<Outer>("/nonexistent/x.yaml", "outer");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), StartsWith("/nonexistent/x.yaml: cannot open the file"));
  }
}

TEST(YamlIo, RoundTripsThroughToYaml) {
  Outer o;
  o.items.push_back(Inner{0.1, {1, 2, 3}});
  o.maybe = 3.0;
  o.named["k"] = Inner{};
  const std::string text = ToYaml(o);
  const Outer back = LoadYamlString<Outer>(text, "resolved.yaml", "outer");
  EXPECT_EQ(ToYaml(back), text);
  EXPECT_EQ(back.items[0].x, 0.1);
  EXPECT_THAT(text, HasSubstr("x: 0.1\n"));
}

}  // namespace
}  // namespace difftop

namespace difftop {
namespace {

enum class Shade { kLight, kDark };
DIFFTOP_ENUM_NAMES(Shade, {Shade::kLight, "light"}, {Shade::kDark, "dark"})

struct Painted {
  Shade shade = Shade::kLight;
  std::vector<Shade> layers;
  double alpha = 0.5;
  Inner inner;
  template <class A>
  void Serialize(A* a) {
    a->Visit("shade", &shade);
    a->Visit("layers", &layers);
    a->Visit("alpha", &alpha, Constraint::Range(0.0, 1.0));
    a->Visit("inner", &inner);
    a->Require(shade != Shade::kDark || alpha > 0.1, "a dark shade needs alpha > 0.1");
  }
};

TEST(YamlIoEnum, ReadsAndWritesNames) {
  const Painted p = LoadYamlString<Painted>("shade: dark\nlayers: [light, dark]\n", "p.yaml", "painted");
  EXPECT_EQ(p.shade, Shade::kDark);
  ASSERT_EQ(p.layers.size(), 2u);
  EXPECT_EQ(p.layers[1], Shade::kDark);
  EXPECT_THAT(ToYaml(p), HasSubstr("shade: dark"));
  EXPECT_THAT(ToYaml(p), HasSubstr("layers: [light, dark]"));
  EXPECT_STREQ(EnumName(Shade::kLight), "light");
  EXPECT_EQ(ParseEnum<Shade>("dark"), Shade::kDark);
  EXPECT_FALSE(ParseEnum<Shade>("grey").has_value());
  EXPECT_THAT(EnumNames<Shade>(), ::testing::ElementsAre("light", "dark"));
}

TEST(YamlIoEnum, UnknownNameListsTheValidOnes) {
  try {
    LoadYamlString<Painted>("alpha: 0.3\nshade: grey\n", "p.yaml", "painted");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), StartsWith("p.yaml:2:1: "));
    EXPECT_THAT(e.what(), HasSubstr("'grey'"));
    EXPECT_THAT(e.what(), HasSubstr("expected shade to be one of: light, dark"));
  }
}

TEST(YamlIoValidate, AStructBuiltInCodeIsHeldToItsSerializeConstraints) {
  Painted p;
  std::string error;
  EXPECT_TRUE(IsValid(p, &error)) << error;
  EXPECT_TRUE(error.empty());

  p.alpha = 1.5;
  EXPECT_FALSE(IsValid(p, &error));
  EXPECT_THAT(error, HasSubstr("alpha = 1.5 is out of range: expected 0.0 <= alpha <= 1.0"));

  p = Painted{};
  p.inner.x = -1.0;  // nested struct
  EXPECT_FALSE(IsValid(p, &error));
  EXPECT_THAT(error, HasSubstr("inner.x = -1.0 is out of range"));

  p = Painted{};
  p.shade = Shade::kDark;
  p.alpha = 0.0;  // cross-field Require
  EXPECT_FALSE(IsValid(p, &error));
  EXPECT_THAT(error, HasSubstr("a dark shade needs alpha > 0.1"));

  p = Painted{};
  p.shade = static_cast<Shade>(7);  // a cast integer is not a value of the enum
  EXPECT_FALSE(IsValid(p, &error));
  EXPECT_THAT(error, HasSubstr("shade = 7: not a valid value (valid: light, dark)"));

  p = Painted{};
  p.layers = {Shade::kLight, static_cast<Shade>(9)};
  EXPECT_FALSE(IsValid(p, &error));
  EXPECT_THAT(error, HasSubstr("layers[1] = 9"));
}

TEST(YamlIoValidate, CheckValidThrowsNamingTheOwnerAndField) {
  Outer o;
  o.mode = "sideways";
  try {
    CheckValid(o, "Widget");
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), StartsWith("Widget: invalid config: mode = 'sideways': expected mode to be one of: world, gripper"));
  }
  o = Outer{};
  o.items.resize(2);
  o.items[1].x = 11.0;
  EXPECT_THAT([&] {
    try { CheckValid(o, "Widget"); } catch (const std::invalid_argument& e) { return std::string(e.what()); }
    return std::string();
  }(), HasSubstr("items[1].x = 11.0 is out of range"));
  o = Outer{};
  o.count = 200;  // Require: count >= 100 needs flag
  EXPECT_THROW(CheckValid(o, "Widget"), std::invalid_argument);
  o.flag = true;
  EXPECT_NO_THROW(CheckValid(o, "Widget"));
}

}  // namespace
}  // namespace difftop
