#include "core/json.h"

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "core/errors.h"

namespace difftop {
namespace {

const char* TypeName(Json::Type t) {
  switch (t) {
    case Json::Type::kNull:
      return "null";
    case Json::Type::kBool:
      return "a boolean";
    case Json::Type::kNumber:
      return "a number";
    case Json::Type::kString:
      return "a string";
    case Json::Type::kArray:
      return "an array";
    case Json::Type::kObject:
      return "an object";
  }
  return "?";
}

void AppendEscaped(const std::string& s, std::string* out) {
  out->push_back('"');
  for (unsigned char c : s) {
    switch (c) {
      case '"':
        *out += "\\\"";
        break;
      case '\\':
        *out += "\\\\";
        break;
      case '\n':
        *out += "\\n";
        break;
      case '\r':
        *out += "\\r";
        break;
      case '\t':
        *out += "\\t";
        break;
      case '\b':
        *out += "\\b";
        break;
      case '\f':
        *out += "\\f";
        break;
      default:
        if (c < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof(buf), "\\u%04x", c);
          *out += buf;
        } else {
          out->push_back(static_cast<char>(c));
        }
    }
  }
  out->push_back('"');
}

class Parser {
 public:
  Parser(const std::string& text, const std::string& file, int first_line)
      : s_(text), file_(file), first_line_(first_line) {}

  Json ParseDocument() {
    SkipSpace();
    Json v = ParseValue(0);
    SkipSpace();
    if (pos_ != s_.size()) Fail("unexpected '" + std::string(1, s_[pos_]) + "' after the JSON value");
    return v;
  }

 private:
  [[noreturn]] void Fail(const std::string& message) const { FailAt(pos_, message); }
  [[noreturn]] void FailAt(std::size_t at, const std::string& message) const {
    int line = first_line_, col = 1;
    for (std::size_t i = 0; i < at && i < s_.size(); ++i) {
      if (s_[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    throw DataError({file_, line, col}, "invalid JSON: " + message);
  }
  bool AtEnd() const { return pos_ >= s_.size(); }
  void SkipSpace() {
    while (!AtEnd() && (s_[pos_] == ' ' || s_[pos_] == '\t' || s_[pos_] == '\n' || s_[pos_] == '\r')) ++pos_;
  }
  void ExpectLiteral(const char* lit) {
    const std::size_t n = std::strlen(lit);
    if (s_.compare(pos_, n, lit) != 0) Fail(std::string("expected '") + lit + "'");
    pos_ += n;
  }

  Json ParseValue(int depth) {
    if (depth > 512) Fail("nesting deeper than 512 levels");
    if (AtEnd()) Fail("unexpected end of input, expected a value");
    const char c = s_[pos_];
    switch (c) {
      case '{':
        return ParseObject(depth);
      case '[':
        return ParseArray(depth);
      case '"':
        return Json(ParseString());
      case 't':
        ExpectLiteral("true");
        return Json(true);
      case 'f':
        ExpectLiteral("false");
        return Json(false);
      case 'n':
        ExpectLiteral("null");
        return Json();
      default:
        if (c == '-' || (c >= '0' && c <= '9')) return ParseNumber();
        Fail("unexpected '" + std::string(1, c) + "', expected a value");
    }
  }

  Json ParseObject(int depth) {
    ++pos_;  // {
    Json obj = Json::Object();
    SkipSpace();
    if (!AtEnd() && s_[pos_] == '}') {
      ++pos_;
      return obj;
    }
    while (true) {
      SkipSpace();
      if (AtEnd() || s_[pos_] != '"') Fail("expected a string key");
      const std::size_t key_at = pos_;
      std::string key = ParseString();
      if (obj.has(key)) FailAt(key_at, "duplicate key '" + key + "'");
      SkipSpace();
      if (AtEnd() || s_[pos_] != ':') Fail("expected ':' after key '" + key + "'");
      ++pos_;
      SkipSpace();
      obj.Set(key, ParseValue(depth + 1));
      SkipSpace();
      if (AtEnd()) Fail("unexpected end of input in an object");
      if (s_[pos_] == ',') {
        ++pos_;
        continue;
      }
      if (s_[pos_] == '}') {
        ++pos_;
        return obj;
      }
      Fail("expected ',' or '}' in an object");
    }
  }

  Json ParseArray(int depth) {
    ++pos_;  // [
    Json arr = Json::Array();
    SkipSpace();
    if (!AtEnd() && s_[pos_] == ']') {
      ++pos_;
      return arr;
    }
    while (true) {
      SkipSpace();
      arr.push_back(ParseValue(depth + 1));
      SkipSpace();
      if (AtEnd()) Fail("unexpected end of input in an array");
      if (s_[pos_] == ',') {
        ++pos_;
        continue;
      }
      if (s_[pos_] == ']') {
        ++pos_;
        return arr;
      }
      Fail("expected ',' or ']' in an array");
    }
  }

  unsigned ParseHex4() {
    if (pos_ + 4 > s_.size()) Fail("truncated \\u escape");
    unsigned v = 0;
    for (int i = 0; i < 4; ++i) {
      const char c = s_[pos_ + i];
      v <<= 4;
      if (c >= '0' && c <= '9') {
        v |= static_cast<unsigned>(c - '0');
      } else if (c >= 'a' && c <= 'f') {
        v |= static_cast<unsigned>(c - 'a' + 10);
      } else if (c >= 'A' && c <= 'F') {
        v |= static_cast<unsigned>(c - 'A' + 10);
      } else {
        FailAt(pos_ + i, "invalid hex digit in \\u escape");
      }
    }
    pos_ += 4;
    return v;
  }

  static void AppendUtf8(unsigned cp, std::string* out) {
    if (cp < 0x80) {
      out->push_back(static_cast<char>(cp));
    } else if (cp < 0x800) {
      out->push_back(static_cast<char>(0xC0 | (cp >> 6)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    } else if (cp < 0x10000) {
      out->push_back(static_cast<char>(0xE0 | (cp >> 12)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    } else {
      out->push_back(static_cast<char>(0xF0 | (cp >> 18)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    }
  }

  std::string ParseString() {
    ++pos_;  // opening quote
    std::string out;
    while (true) {
      if (AtEnd()) Fail("unterminated string");
      const unsigned char c = static_cast<unsigned char>(s_[pos_]);
      if (c == '"') {
        ++pos_;
        return out;
      }
      if (c < 0x20) Fail("raw control character in a string (escape it)");
      if (c != '\\') {
        out.push_back(static_cast<char>(c));
        ++pos_;
        continue;
      }
      ++pos_;
      if (AtEnd()) Fail("unterminated escape");
      const char e = s_[pos_++];
      switch (e) {
        case '"':
          out.push_back('"');
          break;
        case '\\':
          out.push_back('\\');
          break;
        case '/':
          out.push_back('/');
          break;
        case 'b':
          out.push_back('\b');
          break;
        case 'f':
          out.push_back('\f');
          break;
        case 'n':
          out.push_back('\n');
          break;
        case 'r':
          out.push_back('\r');
          break;
        case 't':
          out.push_back('\t');
          break;
        case 'u': {
          const std::size_t at = pos_ - 2;
          unsigned cp = ParseHex4();
          if (cp >= 0xD800 && cp <= 0xDBFF) {
            if (s_.compare(pos_, 2, "\\u") != 0) FailAt(at, "unpaired high surrogate in \\u escape");
            pos_ += 2;
            const unsigned lo = ParseHex4();
            if (lo < 0xDC00 || lo > 0xDFFF) FailAt(at, "invalid low surrogate in \\u escape");
            cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
          } else if (cp >= 0xDC00 && cp <= 0xDFFF) {
            FailAt(at, "unpaired low surrogate in \\u escape");
          }
          AppendUtf8(cp, &out);
          break;
        }
        default:
          FailAt(pos_ - 2, "invalid escape '\\" + std::string(1, e) + "'");
      }
    }
  }

  Json ParseNumber() {
    const std::size_t start = pos_;
    if (s_[pos_] == '-') ++pos_;
    if (AtEnd() || !std::isdigit(static_cast<unsigned char>(s_[pos_]))) Fail("expected a digit");
    if (s_[pos_] == '0') {
      ++pos_;
      if (!AtEnd() && std::isdigit(static_cast<unsigned char>(s_[pos_])))
        FailAt(start, "leading zeros are not allowed");
    } else {
      while (!AtEnd() && std::isdigit(static_cast<unsigned char>(s_[pos_]))) ++pos_;
    }
    bool integral = true;
    if (!AtEnd() && s_[pos_] == '.') {
      integral = false;
      ++pos_;
      if (AtEnd() || !std::isdigit(static_cast<unsigned char>(s_[pos_]))) Fail("expected a digit after '.'");
      while (!AtEnd() && std::isdigit(static_cast<unsigned char>(s_[pos_]))) ++pos_;
    }
    if (!AtEnd() && (s_[pos_] == 'e' || s_[pos_] == 'E')) {
      integral = false;
      ++pos_;
      if (!AtEnd() && (s_[pos_] == '+' || s_[pos_] == '-')) ++pos_;
      if (AtEnd() || !std::isdigit(static_cast<unsigned char>(s_[pos_])))
        Fail("expected a digit in the exponent");
      while (!AtEnd() && std::isdigit(static_cast<unsigned char>(s_[pos_]))) ++pos_;
    }
    const char* first = s_.data() + start;
    const char* last = s_.data() + pos_;
    if (integral) {
      int64_t v = 0;
      const auto r = std::from_chars(first, last, v);
      if (r.ec == std::errc() && r.ptr == last) return Json(v);
      // Integers beyond int64 fall through to a double.
    }
    double d = 0.0;
    const auto r = std::from_chars(first, last, d);
    if (r.ec != std::errc() || r.ptr != last || !std::isfinite(d)) FailAt(start, "number out of range");
    return Json(d);
  }

  const std::string& s_;
  std::string file_;
  int first_line_;
  std::size_t pos_ = 0;
};

}  // namespace

std::string FormatShortestDouble(double x) {
  // Shortest round-trip digits, in plain notation for magnitudes people read (0.25, 100000), else
  // scientific (1e-07, 6.02214076e+23).
  char buf[400];
  const double a = std::abs(x);
  const bool plain = a == 0.0 || (a >= 1e-4 && a < 1e15);
  const auto r = std::to_chars(buf, buf + sizeof(buf), x,
                               plain ? std::chars_format::fixed : std::chars_format::scientific);
  return std::string(buf, r.ptr);
}

Json::Json(uint64_t v) : Json(static_cast<int64_t>(v)) {
  if (v > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
    throw std::invalid_argument("Json: unsigned value " + std::to_string(v) + " exceeds int64");
  }
}

void Json::Expect(Type t, const char* what) const {
  if (type_ != t)
    throw std::invalid_argument(std::string("Json::") + what + ": expected " + TypeName(t) + ", found " +
                                TypeName(type_));
}

bool Json::as_bool() const {
  Expect(Type::kBool, "as_bool");
  return bool_;
}

double Json::as_double() const {
  Expect(Type::kNumber, "as_double");
  return number_;
}

int64_t Json::as_int64() const {
  Expect(Type::kNumber, "as_int64");
  if (is_int_) return int_;
  if (std::trunc(number_) == number_ && std::abs(number_) < 9.2e18) return static_cast<int64_t>(number_);
  throw std::invalid_argument("Json::as_int64: " + FormatShortestDouble(number_) + " is not an integer");
}

const std::string& Json::as_string() const {
  Expect(Type::kString, "as_string");
  return string_;
}

std::size_t Json::size() const {
  if (type_ == Type::kArray) return array_.size();
  if (type_ == Type::kObject) return object_.size();
  throw std::invalid_argument(std::string("Json::size: expected an array or an object, found ") +
                              TypeName(type_));
}

const Json& Json::operator[](std::size_t i) const {
  Expect(Type::kArray, "operator[]");
  if (i >= array_.size())
    throw std::out_of_range("Json: index " + std::to_string(i) + " past the end of the array");
  return array_[i];
}

Json& Json::push_back(Json value) {
  Expect(Type::kArray, "push_back");
  array_.push_back(std::move(value));
  return *this;
}

const std::vector<std::pair<std::string, Json>>& Json::members() const {
  Expect(Type::kObject, "members");
  return object_;
}

bool Json::has(const std::string& key) const {
  Expect(Type::kObject, "has");
  for (const auto& [k, v] : object_) {
    if (k == key) return true;
  }
  return false;
}

const Json& Json::at(const std::string& key) const {
  Expect(Type::kObject, "at");
  for (const auto& [k, v] : object_) {
    if (k == key) return v;
  }
  std::string keys;
  for (const auto& [k, v] : object_) keys += (keys.empty() ? "" : ", ") + k;
  throw std::invalid_argument("Json::at: no member '" + key +
                              "' (members: " + (keys.empty() ? "none" : keys) + ")");
}

Json& Json::Set(const std::string& key, Json value) {
  Expect(Type::kObject, "Set");
  for (auto& [k, v] : object_) {
    if (k == key) {
      v = std::move(value);
      return *this;
    }
  }
  object_.emplace_back(key, std::move(value));
  return *this;
}

void Json::Erase(const std::string& key) {
  Expect(Type::kObject, "Erase");
  for (auto it = object_.begin(); it != object_.end(); ++it) {
    if (it->first == key) {
      object_.erase(it);
      return;
    }
  }
}

void Json::DumpTo(std::string* out) const {
  switch (type_) {
    case Type::kNull:
      *out += "null";
      return;
    case Type::kBool:
      *out += bool_ ? "true" : "false";
      return;
    case Type::kNumber:
      if (is_int_) {
        *out += std::to_string(int_);
      } else if (!std::isfinite(number_)) {
        *out += "null";
      } else {
        *out += FormatShortestDouble(number_);
      }
      return;
    case Type::kString:
      AppendEscaped(string_, out);
      return;
    case Type::kArray:
      out->push_back('[');
      for (std::size_t i = 0; i < array_.size(); ++i) {
        if (i) out->push_back(',');
        array_[i].DumpTo(out);
      }
      out->push_back(']');
      return;
    case Type::kObject:
      out->push_back('{');
      for (std::size_t i = 0; i < object_.size(); ++i) {
        if (i) out->push_back(',');
        AppendEscaped(object_[i].first, out);
        out->push_back(':');
        object_[i].second.DumpTo(out);
      }
      out->push_back('}');
      return;
  }
}

std::string Json::Dump() const {
  std::string out;
  DumpTo(&out);
  return out;
}

bool Json::operator==(const Json& o) const {
  if (type_ != o.type_) return false;
  switch (type_) {
    case Type::kNull:
      return true;
    case Type::kBool:
      return bool_ == o.bool_;
    case Type::kNumber:
      if (is_int_ && o.is_int_) return int_ == o.int_;
      return number_ == o.number_;
    case Type::kString:
      return string_ == o.string_;
    case Type::kArray:
      return array_ == o.array_;
    case Type::kObject:
      return object_ == o.object_;
  }
  return false;
}

Json ParseJson(const std::string& text, const std::string& file, int first_line) {
  return Parser(text, file, first_line).ParseDocument();
}

std::vector<Json> ReadJsonLines(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DataError({path, 0, 0}, "cannot open the file");
  std::vector<Json> out;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    bool blank = true;
    for (char c : line) blank = blank && (c == ' ' || c == '\t');
    if (blank) continue;
    out.push_back(ParseJson(line, path, number));
  }
  return out;
}

}  // namespace difftop
