// core/json_io.h: the exact text DumpJson writes, round trips, and the reader's located errors (invalid
// JSON at its line and column, duplicate keys, values that do not convert at their JSON Lines line).
#include "core/json_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "core/errors.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop {
namespace {

using testing::ErrorOf;
using ::testing::HasSubstr;
using ::testing::StartsWith;

TEST(JsonIo, DumpsCompactTextInInsertionOrder) {
  Json line;
  line["task"] = "lift_cube";
  line["seed"] = uint64_t{100000};
  line["success_once"] = true;
  line["lift_height_m"] = 0.125;
  line["failure"] = StringOrNull("");
  line["list"] = Json::array({1, 2.5});
  line["seed"] = uint64_t{100001};  // replaced in place
  EXPECT_EQ(DumpJson(line),
            R"({"task":"lift_cube","seed":100001,"success_once":true,"lift_height_m":0.125,"failure":null,)"
            R"("list":[1,2.5]})");
}

TEST(JsonIo, NumbersAsNlohmannPrintsThem) {
  auto dump = [](double x) { return DumpJson(Json(x)); };
  EXPECT_EQ(dump(1.0), "1.0");  // an integral double keeps its ".0"
  EXPECT_EQ(dump(0.0), "0.0");
  EXPECT_EQ(dump(100000.0), "100000.0");
  EXPECT_EQ(dump(0.1), "0.1");
  EXPECT_EQ(dump(0.0001), "0.0001");
  EXPECT_EQ(dump(1e-5), "1e-05");
  EXPECT_EQ(dump(1e15), "1e+15");
  EXPECT_EQ(dump(std::numeric_limits<double>::quiet_NaN()), "null");
  EXPECT_EQ(dump(-std::numeric_limits<double>::infinity()), "null");
  EXPECT_EQ(DumpJson(Json(int64_t{-3})), "-3");
  EXPECT_EQ(DumpJson(Json(~uint64_t{0})), "18446744073709551615");
  for (double x : {0.1 + 0.2, 1.0 / 3.0, 6.02214076e23, 1e-300, -123456.789, 5e-324}) {
    EXPECT_EQ(ParseJson(dump(x)).get<double>(), x) << dump(x);
  }
  EXPECT_TRUE(std::isnan(NumberOrNaN(ParseJson("null"))));
  EXPECT_EQ(NumberOrNaN(ParseJson("2")), 2.0);
}

TEST(JsonIo, EscapesStringsAndReplacesInvalidUtf8) {
  const std::string s = "a\"b\\c\n\t\x01/\xc3\xa9";
  EXPECT_EQ(DumpJson(Json(s)), R"("a\"b\\c\n\t\u0001/)"
                               "\xc3\xa9\"");
  EXPECT_EQ(ParseJson(DumpJson(Json(s))).get<std::string>(), s);
  EXPECT_EQ(ParseJson(R"("\u00e9\/\ud83d\ude00")").get<std::string>(), "\xc3\xa9/\xf0\x9f\x98\x80");
  EXPECT_EQ(DumpJson(Json(std::string("x\xff"))), "\"x\xef\xbf\xbd\"");  // U+FFFD
  EXPECT_EQ(StringOrEmpty(ParseJson("null")), "");
  EXPECT_EQ(StringOrEmpty(StringOrNull("base")), "base");
}

TEST(JsonIo, RejectsNonStrictTextAtItsLineAndColumn) {
  const struct {
    const char* text;
    const char* message;
  } cases[] = {
      {R"({"a": 1,})", "<json>:1:9: invalid JSON: syntax error while parsing object key"},
      {"[1, 2", "<json>:1:6: invalid JSON: syntax error while parsing array - unexpected end of input"},
      {"01", "<json>:1:2: invalid JSON: "},
      {"NaN", "<json>:1:1: invalid JSON: "},
      {"// comment\n1", "<json>:1:1: invalid JSON: "},
      {"\"a\tb\"",
       "<json>:1:3: invalid JSON: syntax error while parsing value - invalid string: control character"},
      {R"("\ud800")", "<json>:1:8: invalid JSON: "},
      {"{} x", "<json>:1:4: invalid JSON: "},
      {"{\n  \"a\": 1,\n}", "<json>:3:1: invalid JSON: "},
      {"", "<json>:1:1: invalid JSON: "},
  };
  for (const auto& c : cases) {
    EXPECT_THAT(ErrorOf<DataError>([&] { ParseJson(c.text); }), StartsWith(c.message)) << c.text;
  }
  EXPECT_THAT(ErrorOf<DataError>([] { ParseJson("[1,", "episodes.jsonl", 7); }),
              StartsWith("episodes.jsonl:7:4: "));
}

TEST(JsonIo, RejectsDuplicateKeys) {
  EXPECT_THAT(ErrorOf<DataError>([] { ParseJson(R"({"seed": 1, "seed": 2})", "e.jsonl", 3); }),
              StartsWith(R"(e.jsonl:3: invalid JSON: duplicate key "seed" in an object)"));
  EXPECT_THAT(ErrorOf<DataError>([] { ParseJson(R"({"a": {"b": 1, "b": 2}})"); }),
              HasSubstr(R"(duplicate key "b")"));
  EXPECT_THAT(ErrorOf<DataError>([] { ParseJson("{\"a\": 1,\n \"a\": 2}\n", "r.json"); }),
              StartsWith("r.json: invalid JSON: duplicate key"));  // the line is not known
  // The same key in sibling or nested objects is fine.
  const Json ok = ParseJson(R"({"a": {"b": 1}, "c": [{"b": 2}, {"b": 3}], "b": {"b": 4}})");
  EXPECT_EQ(ok.at("c").at(1).at("b").get<int>(), 3);
  EXPECT_EQ(ok.at("b").at("b").get<int>(), 4);
}

TEST(JsonIo, AccessErrorsNameThePlace) {
  const Json v = ParseJson(R"({"train": {"steps": "many"}, "s": "x"})");
  try {
    (void)v.at("train").at("steps").get<int64_t>();
    ADD_FAILURE() << "expected a type error";
  } catch (const nlohmann::json::exception& e) {
    EXPECT_EQ(JsonErrorMessage(e), "(/train/steps) type must be number, but is string");
  }
  try {
    (void)v.at("seed");
    ADD_FAILURE() << "expected a missing key";
  } catch (const nlohmann::json::exception& e) {
    EXPECT_EQ(JsonErrorMessage(e), "key 'seed' not found");
  }
  EXPECT_EQ(JsonErrorMessage(std::runtime_error("[json.exception.x] not ours")),
            "[json.exception.x] not ours");
}

class JsonLinesTest : public testing::ScratchDirTest {};

TEST_F(JsonLinesTest, ReadsOneValuePerLineAndLocatesErrorsAtTheirLine) {
  const std::string path = Path("episodes.jsonl");
  std::ofstream(path) << "{\"seed\": 1}\n\n  \r\n{\"seed\": 2}\r\n";
  const std::vector<Json> lines = ReadJsonLines(path);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[1].at("seed").get<int>(), 2);

  std::vector<int> numbers;
  ForEachJsonLine(path, "a seed", [&](const Json&, int line) { numbers.push_back(line); });
  EXPECT_EQ(numbers, (std::vector<int>{1, 4}));  // blank lines are skipped but counted

  std::ofstream(path) << "{\"seed\": 1}\n\n{\"seed\": \"two\"}\n";
  auto seeds = [&] {
    return ReadJsonLinesAs<int64_t>(path, "a seed record",
                                    [](const Json& j) { return j.at("seed").get<int64_t>(); });
  };
  EXPECT_THAT(ErrorOf<DataError>(seeds),
              StartsWith(path + ":3: not a seed record: (/seed) type must be number, but is string"));
  std::ofstream(path) << "{\"seed\": 1}\n{\"seed\": 2";  // truncated last line
  EXPECT_THAT(ErrorOf<DataError>(seeds), StartsWith(path + ":2:11: invalid JSON: "));
  EXPECT_THAT(ErrorOf<DataError>([&] {
                ForEachJsonLine(path, "a record",
                                [](const Json&, int) { throw std::invalid_argument("bad"); });
              }),
              StartsWith(path + ":1: not a record: bad"));
  EXPECT_THAT(ErrorOf<DataError>([&] { ReadJsonLines(Path("missing.jsonl")); }),
              StartsWith(Path("missing.jsonl") + ": cannot open the file"));
}

TEST_F(JsonLinesTest, ReadsAWholeFile) {
  std::ofstream(Path("timing.json")) << "{\"seconds\": 1.5}\n";
  EXPECT_EQ(ReadJsonFile(Path("timing.json")).at("seconds").get<double>(), 1.5);
  std::ofstream(Path("bad.json")) << "{\"seconds\": }\n";
  EXPECT_THAT(ErrorOf<DataError>([&] { ReadJsonFile(Path("bad.json")); }),
              StartsWith(Path("bad.json") + ":1:13: invalid JSON: "));
  EXPECT_THAT(ErrorOf<DataError>([&] { ReadJsonFile(Path("none.json")); }), HasSubstr("none.json"));
}

// EraseKeys removes the named members (absent ones ignored), keeps the others in order, and leaves an
// object that copies cleanly (Json::erase of a middle member does not, with JSON_DIAGNOSTICS and
// assertions on: the sanitizer build aborted in the copy).
TEST(JsonIo, EraseKeysKeepsTheOtherMembersInOrder) {
  Json j = ParseJson(R"({"a": 1, "b": {"x": [1, 2]}, "c": [3], "d": {"y": 4}})");
  EraseKeys(&j, {"b", "missing"});
  EXPECT_EQ(DumpJson(j), DumpJson(ParseJson(R"({"a": 1, "c": [3], "d": {"y": 4}})")));
  std::vector<Json> copies(3, j);
  EXPECT_EQ(copies[2]["d"]["y"], 4);
  EraseKeys(&j, {"a", "c", "d"});
  EXPECT_TRUE(j.is_object());
  EXPECT_TRUE(j.empty());
}

}  // namespace
}  // namespace difftop
