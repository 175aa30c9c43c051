// cathflow/core/graph/codec.hpp — payload codecs: how a message payload of a given port type is
// turned into bytes and back, so any stream can be recorded and replayed (nodes/io io.Recorder,
// io.Replayer) or sent elsewhere.
//
// One codec per port type name. Encodings are little-endian whatever the host, and versioned: a
// codec writes its current `version`, and its decoder receives the version the bytes were written
// with (so a decoder can keep reading old recordings after a type grows a field). Decoding checks
// every length against the bytes present and throws CodecError naming the type and what was
// expected and found — never reads past the buffer.
//
// Built-in codecs (registered by the registry itself): Int, Float, String, EcgSamples, RPeak,
// CardiacPhase, XrayFrame, Image2D, Pose, Transform, Projection. Add one for another type with
//   CodecRegistry::instance().add<MyType>("MyType", 1, encode_fn, decode_fn);
#pragma once

#include <bit>
#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "core/graph/message.hpp"

namespace cathflow {

class CodecError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Appends little-endian values to a byte vector.
class ByteWriter {
 public:
  explicit ByteWriter(std::vector<std::uint8_t>& out) : out_(out) {}
  void u8(std::uint8_t v) { out_.push_back(v); }
  void u16(std::uint16_t v) { le(v); }
  void u32(std::uint32_t v) { le(v); }
  void u64(std::uint64_t v) { le(v); }
  void i32(std::int32_t v) { le(static_cast<std::uint32_t>(v)); }
  void i64(std::int64_t v) { le(static_cast<std::uint64_t>(v)); }
  void f32(float v) { le(std::bit_cast<std::uint32_t>(v)); }
  void f64(double v) { le(std::bit_cast<std::uint64_t>(v)); }
  void boolean(bool v) { u8(v ? 1 : 0); }
  /// u32 length, then the bytes.
  void str(std::string_view s);
  void bytes(const void* data, std::size_t n);
  /// u64 count, then the elements little-endian (bulk copy on little-endian hosts).
  void u16_array(std::span<const std::uint16_t> v);
  void f32_array(std::span<const float> v);
  void u8_array(std::span<const std::uint8_t> v);
  std::size_t size() const { return out_.size(); }

 private:
  template <class U>
  void le(U v) {
    for (std::size_t i = 0; i < sizeof(U); ++i)
      out_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  std::vector<std::uint8_t>& out_;
};

/// Reads little-endian values from a buffer; every read is bounds-checked and throws CodecError
/// ("<what>: needs N bytes at offset O, only M left").
class ByteReader {
 public:
  ByteReader(std::span<const std::uint8_t> data, std::string what)
      : d_(data), what_(std::move(what)) {}
  std::uint8_t u8();
  std::uint16_t u16() { return le<std::uint16_t>(); }
  std::uint32_t u32() { return le<std::uint32_t>(); }
  std::uint64_t u64() { return le<std::uint64_t>(); }
  std::int32_t i32() { return static_cast<std::int32_t>(le<std::uint32_t>()); }
  std::int64_t i64() { return static_cast<std::int64_t>(le<std::uint64_t>()); }
  float f32() { return std::bit_cast<float>(le<std::uint32_t>()); }
  double f64() { return std::bit_cast<double>(le<std::uint64_t>()); }
  bool boolean();
  std::string str();
  std::vector<std::uint16_t> u16_array();
  std::vector<float> f32_array();
  std::vector<std::uint8_t> u8_array();
  std::size_t offset() const { return pos_; }
  std::size_t remaining() const { return d_.size() - pos_; }
  /// Throws unless every byte was consumed (trailing garbage is an error too).
  void expect_end() const;
  [[noreturn]] void fail(const std::string& message) const;

 private:
  void need(std::size_t n) const;
  /// The element count of an array of `elem`-byte elements, checked against the bytes left.
  std::size_t count(std::size_t elem);
  template <class U>
  U le() {
    need(sizeof(U));
    U v = 0;
    for (std::size_t i = 0; i < sizeof(U); ++i)
      v |= static_cast<U>(static_cast<U>(d_[pos_ + i]) << (8 * i));
    pos_ += sizeof(U);
    return v;
  }
  std::span<const std::uint8_t> d_;
  std::size_t pos_ = 0;
  std::string what_;
};

struct PayloadCodec {
  std::string type_name;  // port type name, e.g. "XrayFrame"
  std::uint32_t version = 1;
  /// Appends the payload's bytes (the payload is a `const T*` of the port type's C++ type).
  std::function<void(const void* payload, ByteWriter& out)> encode;
  /// Rebuilds a payload from bytes written with codec version `version`.
  std::function<std::shared_ptr<const void>(ByteReader& in, std::uint32_t version)> decode;
};

class CodecRegistry {
 public:
  static CodecRegistry& instance();

  /// Registers a codec. The type must be a registered port type; a second codec for the same type
  /// name throws std::logic_error (a programming error).
  void add(PayloadCodec codec);
  template <class T>
  void add(std::string type_name, std::uint32_t version,
           std::function<void(const T&, ByteWriter&)> enc,
           std::function<T(ByteReader&, std::uint32_t)> dec) {
    PayloadCodec c;
    c.type_name = std::move(type_name);
    c.version = version;
    c.encode = [enc = std::move(enc)](const void* p, ByteWriter& w) {
      enc(*static_cast<const T*>(p), w);
    };
    c.decode = [dec = std::move(dec)](ByteReader& r,
                                      std::uint32_t v) -> std::shared_ptr<const void> {
      return std::make_shared<const T>(dec(r, v));
    };
    add(std::move(c));
  }
  /// nullptr when no codec is registered for the type.
  const PayloadCodec* find(std::string_view type_name) const;
  /// The codec for the type, or a CodecError naming the type and the types that have codecs.
  const PayloadCodec& require(std::string_view type_name) const;
  /// Type names with a codec, sorted.
  std::vector<std::string> names() const;

 private:
  CodecRegistry();
  struct Impl;
  Impl* impl_;
};

/// The bytes of a message's payload; `version` receives the codec version used. Throws
/// CodecError when the message's type has no codec or the message is empty.
std::vector<std::uint8_t> encode_payload(const Message& m, std::uint32_t* version = nullptr);
/// A message (payload and type only; no timestamp/seq/set) from bytes of type `type_name`
/// written with codec version `version`. Throws CodecError on unknown types, a version newer than
/// the codec's, or malformed bytes.
Message decode_payload(std::string_view type_name, std::uint32_t version,
                       std::span<const std::uint8_t> bytes);

}  // namespace cathflow
