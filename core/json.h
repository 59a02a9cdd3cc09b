#pragma once
/// A small, strict JSON value with a writer and a reader (RFC 8259), for results files: one JSON object
/// per line of episodes.jsonl and train_log.jsonl, which the benchmark runner reads back to rebuild
/// tables.
///
///   Json line = Json::Object();
///   line.Set("task", "lift_cube").Set("seed", int64_t{100000}).Set("success_once", true);
///   out << line.Dump() << "\n";                 // {"task":"lift_cube","seed":100000,"success_once":true}
///   Json back = ParseJson(text, "episodes.jsonl:3");
///   int64_t seed = back.at("seed").as_int64();
///
/// Writer: compact (no spaces), object members in insertion order, so equal values give byte-identical
/// text. Integers (values built from integer types, or parsed without fraction and exponent) print as
/// integers; other numbers print as the shortest decimal that reads back to the same double
/// (FormatShortestDouble). JSON has no
/// NaN or infinity: a non-finite double is written as null.
/// Reader: exactly RFC 8259: no comments, no trailing commas, no leading zeros or '+', no single quotes,
/// no raw control characters in strings, \uXXXX escapes with surrogate pairs (to UTF-8), nothing but
/// whitespace after the value, nesting at most 512 deep, duplicate object keys rejected. Errors throw
/// DataError "<file>:<line>:<col>: ..." at the offending character.
/// Access: at()/as_*() throw std::invalid_argument naming the expected type or the missing key.

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace difftop {

class Json {
 public:
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject };

  Json() = default;  // null
  Json(std::nullptr_t) {}
  Json(bool b) : type_(Type::kBool), bool_(b) {}
  Json(int v) : Json(static_cast<int64_t>(v)) {}
  Json(int64_t v) : type_(Type::kNumber), is_int_(true), int_(v), number_(static_cast<double>(v)) {}
  Json(uint64_t v);  // std::invalid_argument above INT64_MAX
  Json(double v) : type_(Type::kNumber), number_(v) {}
  Json(const char* s) : type_(Type::kString), string_(s) {}
  Json(std::string s) : type_(Type::kString), string_(std::move(s)) {}
  static Json Array() { return Json(Type::kArray); }
  static Json Object() { return Json(Type::kObject); }

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::kNull; }
  bool is_bool() const { return type_ == Type::kBool; }
  bool is_number() const { return type_ == Type::kNumber; }
  /// A number that is integral (see the file comment).
  bool is_int() const { return type_ == Type::kNumber && is_int_; }
  bool is_string() const { return type_ == Type::kString; }
  bool is_array() const { return type_ == Type::kArray; }
  bool is_object() const { return type_ == Type::kObject; }

  bool as_bool() const;
  double as_double() const;
  /// An integral number (also a double with an exact int64 value).
  int64_t as_int64() const;
  const std::string& as_string() const;

  /// Arrays: elements; objects: members.
  std::size_t size() const;
  /// Array element i (std::out_of_range past the end).
  const Json& operator[](std::size_t i) const;
  Json& push_back(Json value);
  /// Object members in insertion order.
  const std::vector<std::pair<std::string, Json>>& members() const;
  bool has(const std::string& key) const;
  /// The member `key`; std::invalid_argument naming it when missing.
  const Json& at(const std::string& key) const;
  /// Sets (replacing in place, or appending) member `key`; returns *this for chaining.
  Json& Set(const std::string& key, Json value);
  /// Removes member `key` if present.
  void Erase(const std::string& key);

  /// Compact text of the value.
  std::string Dump() const;
  /// Deep equality (numbers by value; integers and doubles compare by their double value).
  bool operator==(const Json& other) const;

 private:
  explicit Json(Type t) : type_(t) {}
  void Expect(Type t, const char* what) const;
  void DumpTo(std::string* out) const;

  Type type_ = Type::kNull;
  bool bool_ = false;
  bool is_int_ = false;
  int64_t int_ = 0;
  double number_ = 0.0;
  std::string string_;
  std::vector<Json> array_;
  std::vector<std::pair<std::string, Json>> object_;
};

/// Parses one JSON text; `file` names it in errors (e.g. "episodes.jsonl", with line numbers counted
/// from `first_line`).
Json ParseJson(const std::string& text, const std::string& file = "<json>", int first_line = 1);

/// Reads a JSON Lines file: one value per non-empty line. DataError (located at the line) on a parse
/// error or a missing file.
std::vector<Json> ReadJsonLines(const std::string& path);

/// Shortest decimal text that reads back to the same double: plain for 1e-4 <= |x| < 1e15 and 0
/// ("0.1", "100000"), scientific otherwise ("1e-07", "6.02214076e+23").
std::string FormatShortestDouble(double x);

}  // namespace difftop
