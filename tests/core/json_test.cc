// core/json.h: exact output text, round trips, and the strict reader's located errors.
#include "core/json.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>

#include "core/errors.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop {
namespace {

using testing::ErrorOf;
using ::testing::HasSubstr;

TEST(Json, DumpsCompactTextInInsertionOrder) {
  Json line = Json::Object();
  line.Set("task", "lift_cube").Set("seed", int64_t{100000}).Set("success_once", true).Set("ms", 0.25);
  line.Set("failure", "").Set("none", Json()).Set("list", Json::Array().push_back(1).push_back(2.5));
  EXPECT_EQ(
      line.Dump(),
      R"({"task":"lift_cube","seed":100000,"success_once":true,"ms":0.25,"failure":"","none":null,"list":[1,2.5]})");
  line.Set("seed", 7);  // replaces in place
  EXPECT_EQ(line.members()[1].first, "seed");
  EXPECT_EQ(line.at("seed").as_int64(), 7);
  line.Erase("ms");
  EXPECT_FALSE(line.has("ms"));
}

TEST(Json, NumbersUseTheShortestRoundTripText) {
  EXPECT_EQ(Json(0.1).Dump(), "0.1");
  EXPECT_EQ(Json(1e-7).Dump(), "1e-07");
  EXPECT_EQ(Json(100000.0).Dump(), "100000");
  EXPECT_EQ(Json(-3).Dump(), "-3");
  EXPECT_EQ(Json(std::numeric_limits<double>::quiet_NaN()).Dump(), "null");
  EXPECT_EQ(Json(std::numeric_limits<double>::infinity()).Dump(), "null");
  for (double x : {0.1, 1.0 / 3.0, 6.02214076e23, -2.5e-308, 123456789.125}) {
    EXPECT_EQ(ParseJson(Json(x).Dump()).as_double(), x);
  }
  EXPECT_EQ(Json(uint64_t{9007199254740993}).Dump(), "9007199254740993");
  EXPECT_THROW(Json(~uint64_t{0}), std::invalid_argument);
}

TEST(Json, EscapesAndUnescapesStrings) {
  const std::string s = "quote \" backslash \\ newline \n tab \t bell \x07 caf\xc3\xa9";
  const std::string text = Json(s).Dump();
  EXPECT_EQ(text, "\"quote \\\" backslash \\\\ newline \\n tab \\t bell \\u0007 caf\xc3\xa9\"");
  EXPECT_EQ(ParseJson(text).as_string(), s);
  EXPECT_EQ(ParseJson(R"("\u00e9\/\ud83d\ude00")").as_string(), "\xc3\xa9/\xf0\x9f\x98\x80");
}

TEST(Json, ParsesNestedValuesAndRoundTrips) {
  const std::string text = R"( {"a": [1, -0.5, 2e3, true, false, null], "b": {"c": "d", "e": {}}, "f": []} )";
  const Json v = ParseJson(text);
  ASSERT_TRUE(v.is_object());
  EXPECT_EQ(v.at("a").size(), 6u);
  EXPECT_TRUE(v.at("a")[0].is_int());
  EXPECT_FALSE(v.at("a")[2].is_int());
  EXPECT_EQ(v.at("a")[2].as_int64(), 2000);
  EXPECT_EQ(v.at("a")[1].as_double(), -0.5);
  EXPECT_TRUE(v.at("a")[5].is_null());
  EXPECT_EQ(v.at("b").at("c").as_string(), "d");
  EXPECT_EQ(ParseJson(v.Dump()), v);
  EXPECT_EQ(v.Dump(), R"({"a":[1,-0.5,2000,true,false,null],"b":{"c":"d","e":{}},"f":[]})");
  EXPECT_EQ(ParseJson("123456789012345678").as_int64(), 123456789012345678);
}

TEST(Json, RejectsNonStrictTextWithTheLocation) {
  struct Case {
    const char* text;
    const char* message;
  };
  const Case cases[] = {
      {"{\"a\": 1,}", "<json>:1:9: invalid JSON: expected a string key"},
      {"[1, 2,]", "1:7: invalid JSON: unexpected ']', expected a value"},
      {"01", "1:1: invalid JSON: leading zeros are not allowed"},
      {"+1", "1:1: invalid JSON: unexpected '+'"},
      {"{'a': 1}", "expected a string key"},
      {"\"tab\there\"", "raw control character"},
      {"{\"a\": 1} x", "1:10: invalid JSON: unexpected 'x' after the JSON value"},
      {"{\"a\": 1, \"a\": 2}", "1:10: invalid JSON: duplicate key 'a'"},
      {"\"\\x\"", "invalid escape '\\x'"},
      {"\"\\ud800\"", "unpaired high surrogate"},
      {"[1,\n  tru]", "2:3: invalid JSON: expected 'true'"},
      {"1.", "expected a digit after '.'"},
      {"1e999", "number out of range"},
      {"", "unexpected end of input"},
      {"// comment\n1", "unexpected '/'"},
  };
  for (const Case& c : cases) {
    EXPECT_THAT(ErrorOf<DataError>([&] { ParseJson(c.text); }), HasSubstr(c.message)) << c.text;
  }
  EXPECT_THAT(ErrorOf<DataError>([] { ParseJson(std::string(600, '[') + std::string(600, ']')); }),
              HasSubstr("nesting deeper than 512"));
}

TEST(Json, AccessorsNameTheExpectedTypeAndMissingKeys) {
  const Json v = ParseJson(R"({"n": 1.5, "s": "x"})");
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { v.at("s").as_double(); }),
              HasSubstr("expected a number, found a string"));
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { v.at("n").as_int64(); }),
              HasSubstr("1.5 is not an integer"));
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { v.at("seed"); }),
              HasSubstr("no member 'seed' (members: n, s)"));
}

class JsonLinesTest : public testing::ScratchDirTest {};

TEST_F(JsonLinesTest, ReadsOneValuePerLineAndLocatesErrors) {
  const std::string path = Path("episodes.jsonl");
  {
    std::ofstream out(path);
    out << "{\"seed\":1}\n\n{\"seed\":2}\r\n";
  }
  const std::vector<Json> lines = ReadJsonLines(path);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[1].at("seed").as_int64(), 2);
  {
    std::ofstream out(path);
    out << "{\"seed\":1}\n{\"seed\":}\n";
  }
  EXPECT_THAT(ErrorOf<DataError>([&] { ReadJsonLines(path); }), HasSubstr(path + ":2:9: invalid JSON"));
  EXPECT_THAT(ErrorOf<DataError>([&] { ReadJsonLines(Path("missing.jsonl")); }), HasSubstr("cannot open"));
}

}  // namespace
}  // namespace difftop
