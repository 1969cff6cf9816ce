// runner/bounded_json.hpp: JSON from outside (scene and study files, HTTP bodies) parsed with its
// nesting bounded, duplicate keys refused and out-of-range numbers refused by their JSON pointer.
//
// Why a SAX builder instead of json::parse: (1) nlohmann's parser is iterative, but a document nested
// 10^5 deep is then destroyed, copied and printed recursively and overflows the stack (a study with
// "max_attempts": [[[...]]] crashed `shpb study submit` and `shpb serve`); the parse stops at the
// first value deeper than kMaxJsonDepth, before it is built. No scene or study needs more than 6.
// (2) json::parse keeps the last of two equal keys silently; a scene with "seed" twice ran with the
// second. (3) `1e309` is a json::out_of_range there (an internal error to its callers); here it is a
// parse error naming the key. Every refusal is a json::parse_error, so callers keep one catch.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace shpb::runner {

constexpr int kMaxJsonDepth = 64;

// `path`: the JSON pointer of the value that went past the bound (cut to its first 200 characters at
// a "/", so the pointer of a value it is under).
class JsonTooDeep : public std::runtime_error {
 public:
  explicit JsonTooDeep(std::string path = "")
      : std::runtime_error("nested deeper than " + std::to_string(kMaxJsonDepth) + " levels"),
        path_(cut(std::move(path))) {}
  const std::string& path() const { return path_; }

 private:
  static std::string cut(std::string p) {
    if (p.size() <= 200) return p;
    const std::size_t slash = p.rfind('/', 200);
    return p.substr(0, slash == 0 || slash == std::string::npos ? 200 : slash);
  }
  std::string path_;
};

// One JSON-pointer reference token for `s` (RFC 6901: "~" as "~0", "/" as "~1").
inline std::string pointer_token(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '~') out += "~0";
    else if (c == '/') out += "~1";
    else out += c;
  }
  return out;
}

namespace detail {

// Builds the document like nlohmann's DOM parser, tracking the JSON pointer of the value in progress.
class BoundedSax {
 public:
  using json = nlohmann::json;
  BoundedSax(json& root, std::string* bad_path) : root_(root), bad_path_(bad_path) {}

  bool null() { return add(nullptr); }
  bool boolean(bool v) { return add(v); }
  bool number_integer(json::number_integer_t v) { return add(v); }
  bool number_unsigned(json::number_unsigned_t v) { return add(v); }
  bool number_float(json::number_float_t v, const json::string_t&) { return add(v); }
  bool string(json::string_t& v) { return add(v); }
  bool binary(json::binary_t& v) { return add(json::binary(v)); }
  bool start_object(std::size_t) { return open(json::object()); }
  bool start_array(std::size_t) { return open(json::array()); }
  bool end_object() { return close(); }
  bool end_array() { return close(); }
  bool key(json::string_t& k) {
    if (stack_.back()->contains(k)) {
      keys_.back() = k;
      fail(pointer(true), "duplicate key (each key may appear once in an object)");
    }
    keys_.back() = k;
    return true;
  }
  bool parse_error(std::size_t position, const std::string&, const nlohmann::detail::exception& ex) {
    // 406: a number outside the range of a double ("1e309").
    if (ex.id == 406) fail(pointer(true), "number out of range (beyond +-1.8e308)");
    if (const auto* p = dynamic_cast<const json::parse_error*>(&ex)) throw *p;
    throw json::parse_error::create(101, position, ex.what(), nullptr);
  }

 private:
  // The pointer of the value being read; `pending` when it has not been added to its parent yet.
  std::string pointer(bool pending) const {
    std::string p;
    for (std::size_t i = 0; i < stack_.size(); ++i) {
      const bool last = i + 1 == stack_.size();
      if (stack_[i]->is_object()) p += "/" + pointer_token(keys_[i]);
      else p += "/" + std::to_string(stack_[i]->size() - (last && pending ? 0 : 1));
    }
    return p;
  }
  [[noreturn]] void fail(const std::string& path, const std::string& what) {
    if (bad_path_) *bad_path_ = path;
    throw json::parse_error::create(101, 0, (path.empty() ? std::string("/") : path) + ": " + what, nullptr);
  }
  template <class V>
  json* place(V&& v) {
    if (stack_.empty()) {
      root_ = json(std::forward<V>(v));
      return &root_;
    }
    json& top = *stack_.back();
    if (top.is_array()) {
      top.push_back(json(std::forward<V>(v)));
      return &top.back();
    }
    json& slot = top[keys_.back()];
    slot = json(std::forward<V>(v));
    return &slot;
  }
  template <class V>
  bool add(V&& v) {
    place(std::forward<V>(v));
    return true;
  }
  bool open(json&& container) {
    if (stack_.size() > static_cast<std::size_t>(kMaxJsonDepth))
      throw JsonTooDeep(pointer(true));  // the root is depth 0
    stack_.push_back(place(std::move(container)));
    keys_.emplace_back();
    return true;
  }
  bool close() {
    stack_.pop_back();
    keys_.pop_back();
    return true;
  }

  json& root_;
  std::string* bad_path_;
  std::vector<json*> stack_;
  std::vector<std::string> keys_;  // per open container: its key in progress (objects only)
};

}  // namespace detail

// Throws nlohmann::json::parse_error for text that is not JSON, for a duplicate key and for a number
// out of range (both naming the key's JSON pointer, also stored in *bad_path when given), and
// JsonTooDeep for nesting past the bound.
template <class Input>
nlohmann::json parse_bounded_json(Input&& input, std::string* bad_path = nullptr) {
  nlohmann::json root;
  detail::BoundedSax sax(root, bad_path);
  nlohmann::json::sax_parse(std::forward<Input>(input), &sax);
  return root;
}

}  // namespace shpb::runner
