// rivulet archives: the binary form of a run's state in a checkpoint. Values are
// stored as the machine holds them (a checkpoint is read back by the same build on
// the same kind of machine); each part of the state opens with a tag, so that a file
// of another version or a damaged one is refused naming the part where it broke.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "rivulet/core.h"

namespace rivulet {

/// FNV-1a, 64 bits, over n bytes, continuing from h.
uint64_t fnv1a(const void* data, size_t n, uint64_t h = 14695981039346656037ull);

/// Appends values to a byte string.
class ArchiveWriter {
 public:
  /// Opens a part of the state: the reader checks the same name at the same place.
  void tag(const char* name) { str(name); }
  template <typename T>
  void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>, "pod() stores plain values");
    bytes(&v, sizeof v);
  }
  template <typename T>
  void vec(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>, "vec() stores vectors of plain values");
    pod<uint64_t>(v.size());
    bytes(v.data(), v.size() * sizeof(T));
  }
  void str(const std::string& s) {
    pod<uint64_t>(s.size());
    bytes(s.data(), s.size());
  }
  /// n raw bytes (the reader reads them back with bytes()).
  void bytes(const void* p, size_t n) { buf_.append(static_cast<const char*>(p), n); }
  const std::string& data() const { return buf_; }

 private:
  std::string buf_;
};

/// Reads back what an ArchiveWriter wrote, in the same order. Every read is checked
/// against the bytes left: a short or damaged archive throws UserError naming the
/// source (its file) and the part being read.
class ArchiveReader {
 public:
  ArchiveReader(const std::string& data, std::string source) : data_(data), source_(std::move(source)) {}
  /// Checks that the next part is `name`.
  void tag(const char* name);
  template <typename T>
  void pod(T& v) {
    static_assert(std::is_trivially_copyable_v<T>, "pod() reads plain values");
    bytes(&v, sizeof v);
  }
  template <typename T>
  T get() {
    T v{};
    pod(v);
    return v;
  }
  template <typename T>
  void vec(std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>, "vec() reads vectors of plain values");
    const uint64_t n = get<uint64_t>();
    check_left(n, sizeof(T));
    v.resize(n);
    bytes(v.data(), n * sizeof(T));
  }
  void str(std::string& s) {
    const uint64_t n = get<uint64_t>();
    if (n > data_.size() - at_) fail("a text longer than the bytes left");
    s.assign(data_.data() + at_, n);
    at_ += n;
  }
  std::string str() {
    std::string s;
    str(s);
    return s;
  }
  /// n raw bytes into p.
  void bytes(void* p, size_t n) {
    if (n > data_.size() - at_) fail("ends early");
    if (n) std::memcpy(p, data_.data() + at_, n);
    at_ += n;
  }
  /// Throws unless n items of `size` bytes are left.
  void check_left(uint64_t n, size_t size) const {
    if (n > (data_.size() - at_) / size) fail("a list longer than the bytes left");
  }
  /// Whether every byte was read.
  bool done() const { return at_ == data_.size(); }
  /// Throws the UserError of a damaged archive: "source: damaged checkpoint (part P): what".
  [[noreturn]] void fail(const std::string& what) const;

 private:
  const std::string& data_;
  std::string source_;
  std::string part_ = "header";
  size_t at_ = 0;
};

}  // namespace rivulet
