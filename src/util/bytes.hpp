// Byte (de)serialisation for checkpoints and task states: raw little-endian
// PODs and length-prefixed blobs appended to a std::string. They are read back
// by the same build on the same kind of machine, so raw host bytes are enough;
// the reader checks every length so a truncated or foreign file is an error,
// not garbage. Used by env (task states) and algo (agent checkpoints).
#pragma once

#include <cstdint>
#include <cstring>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>

namespace depaint::util {

class ByteWriter {
 public:
  template <typename T>
  void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out_.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  template <typename T>
  void array(const T* data, std::size_t count) {
    static_assert(std::is_trivially_copyable_v<T>);
    pod<std::uint64_t>(count);
    out_.append(reinterpret_cast<const char*>(data), count * sizeof(T));
  }
  void blob(std::string_view bytes) { array(bytes.data(), bytes.size()); }
  // The standard fixes mt19937_64's text form, so this round-trips exactly.
  void rng(const std::mt19937_64& g) {
    std::ostringstream s;
    s << g;
    blob(s.str());
  }
  std::string take() { return std::move(out_); }

 private:
  std::string out_;
};

class ByteReader {
 public:
  explicit ByteReader(std::string_view in, std::string what) : in_(in), what_(std::move(what)) {}
  template <typename T>
  T pod() {
    T v;
    need(sizeof v);
    std::memcpy(&v, in_.data() + pos_, sizeof v);
    pos_ += sizeof v;
    return v;
  }
  // Reads an array written by ByteWriter::array into `data`, which must hold exactly `count`.
  template <typename T>
  void array(T* data, std::size_t count) {
    const auto stored = pod<std::uint64_t>();
    if (stored != count)
      throw std::runtime_error(what_ + ": expected " + std::to_string(count) + " values, found " +
                               std::to_string(stored));
    need(count * sizeof(T));
    std::memcpy(data, in_.data() + pos_, count * sizeof(T));
    pos_ += count * sizeof(T);
  }
  std::string blob() {
    const auto size = pod<std::uint64_t>();
    need(size);
    std::string s(in_.substr(pos_, size));
    pos_ += size;
    return s;
  }
  void rng(std::mt19937_64& g) {
    std::istringstream s(blob());
    s >> g;
    if (!s) throw std::runtime_error(what_ + ": bad random generator state");
  }
  void expect_end() const {
    if (pos_ != in_.size())
      throw std::runtime_error(what_ + ": " + std::to_string(in_.size() - pos_) + " trailing bytes");
  }

 private:
  void need(std::size_t n) const {
    if (in_.size() - pos_ < n) throw std::runtime_error(what_ + ": truncated");
  }
  std::string_view in_;
  std::size_t pos_ = 0;
  std::string what_;
};

}  // namespace depaint::util
