#pragma once
/// JSON of the results files (episodes.jsonl, cells.jsonl, train_log.jsonl, result.json, timing.json)
/// through nlohmann-json. `Json` is nlohmann::ordered_json: object members keep their insertion order, so
/// equal values give byte-identical text.
///
///   Json line;
///   line["task"] = "lift_cube";
///   line["seed"] = uint64_t{100000};
///   line["lift_height_m"] = 0.125;
///   out << DumpJson(line) << "\n";          // {"task":"lift_cube","seed":100000,"lift_height_m":0.125}
///   std::vector<EpisodeRecord> records =
///       ReadJsonLinesAs<EpisodeRecord>("episodes.jsonl", "an episode record", EpisodeFromJson);
///
/// Writing (DumpJson): compact (no spaces), members in insertion order. Integers (values of integer
/// types) print as integers; doubles print as nlohmann prints them: round-trip digits (Grisu2), an
/// integral double with ".0" ("1.0", "0.0"), plain notation for 1e-4 <= |x| < 1e15, else exponent
/// notation ("1e-05", "1e+15"). JSON has no NaN or infinity: a non-finite double is written as null
/// (read it back with NumberOrNaN). Invalid UTF-8 in a string is written as U+FFFD.
///
/// Reading (ParseJson, ReadJsonFile, ReadJsonLines): strict RFC 8259 as nlohmann parses it (no comments,
/// no trailing commas, no leading zeros, no NaN, no raw control characters in strings, valid UTF-8 and
/// surrogate pairs, nothing after the value), and duplicate object keys are rejected (nlohmann alone
/// would keep the last one). Errors throw DataError located at the offending character,
/// "<file>:<line>:<col>: invalid JSON: <what nlohmann expected>", or for a duplicate key at its line.
///
/// Accessing values: nlohmann's at(key) and get<T>() throw nlohmann::json::exception (a std::exception);
/// difftop builds with JSON_DIAGNOSTICS, so its messages name the place ("(/train/steps) type must be
/// number, but is string"). JsonErrorMessage gives such a message without nlohmann's
/// "[json.exception.type_error.302] " prefix. Note that get<int64_t>() of a number with a fraction
/// truncates it: our files write counts as integers.

#include <functional>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace difftop {

using Json = nlohmann::ordered_json;

/// Compact text of `value` (see the file comment), without a trailing newline.
std::string DumpJson(const Json& value);

/// Parses one JSON text; `file` names it in errors, whose line numbers count from `first_line`.
Json ParseJson(const std::string& text, const std::string& file = "<json>", int first_line = 1);
/// Parses the whole file at `path` (DataError when it cannot be read or is not JSON).
Json ReadJsonFile(const std::string& path);

/// Reads a JSON Lines file: one value per non-empty line. DataError located at the line on a parse
/// error, and when the file cannot be read.
std::vector<Json> ReadJsonLines(const std::string& path);

/// Calls `visit` with each value of a JSON Lines file (as ReadJsonLines) and the value's line number.
/// When `visit` throws std::invalid_argument or nlohmann::json::exception, throws DataError
/// "<path>:<line>: not <what>: <message>".
void ForEachJsonLine(const std::string& path, const std::string& what,
                     const std::function<void(const Json& value, int line)>& visit);

/// Every value of a JSON Lines file converted by `convert`, with errors located as ForEachJsonLine's.
template <class T>
std::vector<T> ReadJsonLinesAs(const std::string& path, const std::string& what,
                               const std::function<T(const Json&)>& convert) {
  std::vector<T> out;
  ForEachJsonLine(path, what, [&](const Json& value, int) { out.push_back(convert(value)); });
  return out;
}

/// null as NaN (what DumpJson writes for a non-finite double), else the number.
double NumberOrNaN(const Json& value);
/// An empty string as null, else the string; StringOrEmpty reads it back.
Json StringOrNull(const std::string& s);
std::string StringOrEmpty(const Json& value);

/// Removes `keys` from the object `*j` (absent keys are ignored) by rebuilding it. Use this, not
/// Json::erase: nlohmann 3.11.2's ordered_map::erase moves the later members without updating the
/// parent pointers that JSON_DIAGNOSTICS keeps, so a later copy of the object fails its invariant
/// assertion (seen under the sanitizer build, which keeps assertions on).
void EraseKeys(Json* j, std::initializer_list<const char*> keys);

/// The message of `e` without nlohmann's "[json.exception.<kind>.<id>] " prefix (other exceptions:
/// what()).
std::string JsonErrorMessage(const std::exception& e);

}  // namespace difftop
