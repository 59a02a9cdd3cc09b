#include "core/json_io.h"

#include <algorithm>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "core/errors.h"
#include "core/paths.h"

namespace difftop {
namespace {

// Thrown by the parse callback for a repeated key (nlohmann itself keeps the last value).
struct DuplicateKey {
  std::string key;
};

// Rejects a key that its object already has. One set of keys per open object.
class DuplicateKeyCheck {
 public:
  bool operator()(int /*depth*/, Json::parse_event_t event, Json& parsed) {
    if (event == Json::parse_event_t::object_start) {
      open_.emplace_back();
    } else if (event == Json::parse_event_t::object_end) {
      open_.pop_back();
    } else if (event == Json::parse_event_t::key) {
      std::string key = parsed.get<std::string>();
      std::vector<std::string>& keys = open_.back();
      if (std::find(keys.begin(), keys.end(), key) != keys.end()) throw DuplicateKey{std::move(key)};
      keys.push_back(std::move(key));
    }
    return true;
  }

 private:
  std::vector<std::vector<std::string>> open_;
};

// The place of character `index` (0-based) of `text`, whose first line is `first_line`.
SourceLocation LocationOf(const std::string& text, std::size_t index, const std::string& file,
                          int first_line) {
  index = std::min(index, text.size());
  const auto newlines = std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(index), '\n');
  const std::size_t newline = index == 0 ? std::string::npos : text.rfind('\n', index - 1);
  const std::size_t column = newline == std::string::npos ? index + 1 : index - newline;
  return {file, first_line + static_cast<int>(newlines), static_cast<int>(column)};
}

// nlohmann's parse message without its prefix and position: what was expected and found.
std::string ParseErrorText(const nlohmann::json::parse_error& e) {
  const std::string what = e.what();
  const std::size_t column = what.find(", column ");
  const std::size_t colon = column == std::string::npos ? std::string::npos : what.find(": ", column);
  return colon == std::string::npos ? JsonErrorMessage(e) : what.substr(colon + 2);
}

bool IsBlank(const std::string& line) { return line.find_first_not_of(" \t") == std::string::npos; }

}  // namespace

std::string DumpJson(const Json& value) { return value.dump(-1, ' ', false, Json::error_handler_t::replace); }

Json ParseJson(const std::string& text, const std::string& file, int first_line) {
  try {
    return Json::parse(text, DuplicateKeyCheck());
  } catch (const nlohmann::json::parse_error& e) {
    const std::size_t index = e.byte == 0 ? 0 : e.byte - 1;
    throw DataError(LocationOf(text, index, file, first_line), "invalid JSON: " + ParseErrorText(e));
  } catch (const DuplicateKey& d) {
    // The callback does not know the position: name the line when the text has only one.
    const std::size_t last = text.find_last_not_of(" \t\r\n");
    const bool one_line = last == std::string::npos || text.find('\n') > last;
    throw DataError({file, one_line ? first_line : 0, 0},
                    "invalid JSON: duplicate key \"" + d.key + "\" in an object");
  }
}

Json ReadJsonFile(const std::string& path) { return ParseJson(ReadFile(path), path); }

std::vector<Json> ReadJsonLines(const std::string& path) {
  std::vector<Json> out;
  ForEachJsonLine(path, "", [&](const Json& value, int) { out.push_back(value); });
  return out;
}

void ForEachJsonLine(const std::string& path, const std::string& what,
                     const std::function<void(const Json& value, int line)>& visit) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DataError({path}, "cannot open the file");
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (IsBlank(line)) continue;
    const Json value = ParseJson(line, path, number);
    try {
      visit(value, number);
    } catch (const std::invalid_argument& e) {
      throw DataError({path, number}, "not " + what + ": " + e.what());
    } catch (const nlohmann::json::exception& e) {
      throw DataError({path, number}, "not " + what + ": " + JsonErrorMessage(e));
    }
  }
}

void EraseKeys(Json* j, std::initializer_list<const char*> keys) {
  Json kept = Json::object();
  for (auto it = j->begin(); it != j->end(); ++it) {
    bool drop = false;
    for (const char* k : keys) drop = drop || it.key() == k;
    if (!drop) kept[it.key()] = it.value();
  }
  *j = std::move(kept);
}

double NumberOrNaN(const Json& value) {
  return value.is_null() ? std::numeric_limits<double>::quiet_NaN() : value.get<double>();
}

Json StringOrNull(const std::string& s) { return s.empty() ? Json() : Json(s); }

std::string StringOrEmpty(const Json& value) { return value.is_null() ? "" : value.get<std::string>(); }

std::string JsonErrorMessage(const std::exception& e) {
  const std::string what = e.what();
  if (dynamic_cast<const nlohmann::json::exception*>(&e) == nullptr ||
      what.rfind("[json.exception.", 0) != 0) {
    return what;
  }
  const std::size_t end = what.find("] ");
  return end == std::string::npos ? what : what.substr(end + 2);
}

}  // namespace difftop
