// A byte stream of a run's dynamic state, for the SHPB rig's shared start (scenes/bar_rig.cpp): the
// world's and the bars' arrays and scalars written in a fixed order and read back in the same
// order into a world and bars built from the same scene. Values are copied as their bytes (the
// file is read back only by the build that wrote it, whose identity its header carries), so a
// restored state is the written one to the bit. A reader that runs out of bytes, or meets an
// array of a length other than the one it must fill, throws StateStreamError: the caller then
// runs from the start instead.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace shpb::solver {

// Plain data copied as its bytes: trivially copyable types, and Eigen's fixed-size vectors (and the
// records holding them), which declare a copy constructor but hold nothing but their numbers.
template <class T>
constexpr bool kBytewise = std::is_trivially_destructible_v<T>&& std::is_standard_layout_v<T>;

struct StateStreamError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class StateWriter {
 public:
  template <class T>
  void put(const T& value) {
    static_assert(kBytewise<T>);
    bytes_.append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  template <class T>
  void put(const std::vector<T>& values) {
    static_assert(kBytewise<T>);
    put(static_cast<std::uint64_t>(values.size()));
    bytes_.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
  }
  void put(const std::string& text) {
    put(static_cast<std::uint64_t>(text.size()));
    bytes_.append(text);
  }
  // The one list of a state's fields, for both directions (World::state_fields): io() writes here,
  // reads in StateReader.
  template <class T>
  void io(const T& value) {
    put(value);
  }
  template <class T>
  void io_same_size(const std::vector<T>& values, const char*) {
    put(values);
  }
  const std::string& bytes() const { return bytes_; }
  void clear() { bytes_.clear(); }  // keeps the capacity: the next state is written in place

 private:
  std::string bytes_;
};

class StateReader {
 public:
  StateReader(const char* data, std::size_t size) : at_(data), end_(data + size) {}

  template <class T>
  void get(T& value) {
    static_assert(kBytewise<T>);
    need(sizeof(T), "a value");
    std::memcpy(static_cast<void*>(&value), at_, sizeof(T));
    at_ += sizeof(T);
  }
  // An array of any length (the reader's vector takes it).
  template <class T>
  void get(std::vector<T>& values) {
    static_assert(kBytewise<T>);
    const std::size_t n = length(sizeof(T));
    values.resize(n);
    std::memcpy(static_cast<void*>(values.data()), at_, n * sizeof(T));
    at_ += n * sizeof(T);
  }
  // An array that must have the length `values` has (the world's particles, its bonds).
  template <class T>
  void get_same_size(std::vector<T>& values, const char* what) {
    std::uint64_t n = 0;
    const char* mark = at_;
    get(n);
    if (n != values.size())
      throw StateStreamError(std::string("the stored ") + what + " has " + std::to_string(n) + " entries, this run " +
                             std::to_string(values.size()));
    at_ = mark;
    get(values);
  }
  void get(std::string& text) {
    const std::size_t n = length(1);
    text.assign(at_, n);
    at_ += n;
  }
  template <class T>
  void io(T& value) {
    get(value);
  }
  template <class T>
  void io_same_size(std::vector<T>& values, const char* what) {
    get_same_size(values, what);
  }
  bool done() const { return at_ == end_; }
  std::size_t remaining() const { return static_cast<std::size_t>(end_ - at_); }

 private:
  void need(std::size_t bytes, const char* what) const {
    if (static_cast<std::size_t>(end_ - at_) < bytes)
      throw StateStreamError(std::string("the stored state ends inside ") + what);
  }
  std::size_t length(std::size_t element) {
    std::uint64_t n = 0;
    get(n);
    if (n > static_cast<std::uint64_t>(end_ - at_) / element)
      throw StateStreamError("the stored state ends inside an array");
    return static_cast<std::size_t>(n);
  }
  const char* at_;
  const char* end_;
};

}  // namespace shpb::solver
