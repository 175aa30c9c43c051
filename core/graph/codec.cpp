// Payload codec registry and the built-in codecs of cathflow's port types (see codec.hpp).
#include "core/graph/codec.hpp"

#include <algorithm>
#include <map>
#include <mutex>

#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/signals.hpp"

namespace cathflow {

// ---------------------------------------------------------------------------------------------
// ByteWriter / ByteReader

void ByteWriter::str(std::string_view s) {
  u32(static_cast<std::uint32_t>(s.size()));
  bytes(s.data(), s.size());
}

void ByteWriter::bytes(const void* data, std::size_t n) {
  const auto* p = static_cast<const std::uint8_t*>(data);
  out_.insert(out_.end(), p, p + n);
}

void ByteWriter::u16_array(std::span<const std::uint16_t> v) {
  u64(v.size());
  if constexpr (std::endian::native == std::endian::little) {
    bytes(v.data(), v.size() * sizeof(std::uint16_t));
  } else {
    for (auto x : v) u16(x);
  }
}

void ByteWriter::f32_array(std::span<const float> v) {
  u64(v.size());
  if constexpr (std::endian::native == std::endian::little) {
    bytes(v.data(), v.size() * sizeof(float));
  } else {
    for (auto x : v) f32(x);
  }
}

void ByteWriter::u8_array(std::span<const std::uint8_t> v) {
  u64(v.size());
  bytes(v.data(), v.size());
}

void ByteReader::fail(const std::string& message) const {
  throw CodecError(what_ + ": " + message + " (at byte " + std::to_string(pos_) + " of " +
                   std::to_string(d_.size()) + ")");
}

void ByteReader::need(std::size_t n) const {
  if (n > d_.size() - pos_)
    fail("truncated: needs " + std::to_string(n) + " more bytes, only " +
         std::to_string(d_.size() - pos_) + " left");
}

std::uint8_t ByteReader::u8() {
  need(1);
  return d_[pos_++];
}

bool ByteReader::boolean() {
  const std::uint8_t b = u8();
  if (b > 1) fail("expected a boolean 0 or 1, found " + std::to_string(b));
  return b == 1;
}

std::string ByteReader::str() {
  const std::uint32_t n = u32();
  need(n);
  std::string s(reinterpret_cast<const char*>(d_.data() + pos_), n);
  pos_ += n;
  return s;
}

std::size_t ByteReader::count(std::size_t elem) {
  const std::uint64_t n = u64();
  if (n > (d_.size() - pos_) / elem)
    fail("array of " + std::to_string(n) + " elements of " + std::to_string(elem) +
         " bytes does not fit in the " + std::to_string(d_.size() - pos_) + " bytes left");
  return static_cast<std::size_t>(n);
}

std::vector<std::uint16_t> ByteReader::u16_array() {
  const std::size_t n = count(2);
  std::vector<std::uint16_t> v(n);
  if constexpr (std::endian::native == std::endian::little) {
    if (n) std::memcpy(v.data(), d_.data() + pos_, n * 2);
    pos_ += n * 2;
  } else {
    for (auto& x : v) x = u16();
  }
  return v;
}

std::vector<float> ByteReader::f32_array() {
  const std::size_t n = count(4);
  std::vector<float> v(n);
  if constexpr (std::endian::native == std::endian::little) {
    if (n) std::memcpy(v.data(), d_.data() + pos_, n * 4);
    pos_ += n * 4;
  } else {
    for (auto& x : v) x = f32();
  }
  return v;
}

std::vector<std::uint8_t> ByteReader::u8_array() {
  const std::size_t n = count(1);
  std::vector<std::uint8_t> v(d_.begin() + static_cast<std::ptrdiff_t>(pos_),
                              d_.begin() + static_cast<std::ptrdiff_t>(pos_ + n));
  pos_ += n;
  return v;
}

void ByteReader::expect_end() const {
  if (pos_ != d_.size())
    fail(std::to_string(d_.size() - pos_) + " unexpected trailing bytes after the payload");
}

// ---------------------------------------------------------------------------------------------
// Built-in codecs

namespace {

void check_version(ByteReader& r, const char* type, std::uint32_t got, std::uint32_t max) {
  if (got == 0 || got > max)
    r.fail(std::string("unsupported ") + type + " codec version " + std::to_string(got) +
           " (this build reads 1.." + std::to_string(max) + ")");
}

void put_mat4(ByteWriter& w, const Mat4& m) {
  for (double v : m.m) w.f64(v);
}
Mat4 get_mat4(ByteReader& r) {
  Mat4 m;
  for (double& v : m.m) v = r.f64();
  return m;
}
void put_transform(ByteWriter& w, const Transform& t) {
  put_mat4(w, t.matrix);
  w.str(t.from);
  w.str(t.to);
}
Transform get_transform(ByteReader& r) {
  Transform t;
  t.matrix = get_mat4(r);
  t.from = r.str();
  t.to = r.str();
  return t;
}

int get_dim(ByteReader& r, const char* what) {
  const std::int32_t v = r.i32();
  if (v < 0) r.fail(std::string(what) + " must be >= 0, found " + std::to_string(v));
  return v;
}

void register_builtins(CodecRegistry& reg) {
  reg.add<std::int64_t>(
      "Int", 1, [](const std::int64_t& v, ByteWriter& w) { w.i64(v); },
      [](ByteReader& r, std::uint32_t ver) {
        check_version(r, "Int", ver, 1);
        return r.i64();
      });
  reg.add<double>(
      "Float", 1, [](const double& v, ByteWriter& w) { w.f64(v); },
      [](ByteReader& r, std::uint32_t ver) {
        check_version(r, "Float", ver, 1);
        return r.f64();
      });
  reg.add<std::string>(
      "String", 1, [](const std::string& v, ByteWriter& w) { w.str(v); },
      [](ByteReader& r, std::uint32_t ver) {
        check_version(r, "String", ver, 1);
        return r.str();
      });
  reg.add<EcgSamples>(
      "EcgSamples", 1,
      [](const EcgSamples& e, ByteWriter& w) {
        w.f64(e.sample_rate_hz);
        w.u64(e.first_sample);
        w.i64(e.t0_ns);
        w.u32(static_cast<std::uint32_t>(e.leads.size()));
        for (const auto& l : e.leads) w.str(l);
        w.u32(static_cast<std::uint32_t>(e.samples.size()));
        for (const auto& s : e.samples) w.f32_array(s);
      },
      [](ByteReader& r, std::uint32_t ver) {
        check_version(r, "EcgSamples", ver, 1);
        EcgSamples e;
        e.sample_rate_hz = r.f64();
        e.first_sample = r.u64();
        e.t0_ns = r.i64();
        const std::uint32_t nl = r.u32();
        if (nl > r.remaining() / 4) r.fail("lead count " + std::to_string(nl) + " is impossible");
        for (std::uint32_t i = 0; i < nl; ++i) e.leads.push_back(r.str());
        const std::uint32_t ns = r.u32();
        if (ns > r.remaining() / 8)
          r.fail("sample row count " + std::to_string(ns) + " is impossible");
        for (std::uint32_t i = 0; i < ns; ++i) e.samples.push_back(r.f32_array());
        return e;
      });
  reg.add<RPeak>(
      "RPeak", 1,
      [](const RPeak& p, ByteWriter& w) {
        w.i64(p.time_ns);
        w.i64(p.decision_time_ns);
        w.u64(p.sample);
        w.f64(p.rr_s);
      },
      [](ByteReader& r, std::uint32_t ver) {
        check_version(r, "RPeak", ver, 1);
        RPeak p;
        p.time_ns = r.i64();
        p.decision_time_ns = r.i64();
        p.sample = r.u64();
        p.rr_s = r.f64();
        return p;
      });
  reg.add<CardiacPhase>(
      "CardiacPhase", 1,
      [](const CardiacPhase& p, ByteWriter& w) {
        w.i32(p.phase_index);
        w.i32(p.phase_count);
        w.f64(p.cycle_fraction);
        w.f64(p.time_since_r_ms);
        w.boolean(p.stale);
        w.i64(p.frame_time_ns);
      },
      [](ByteReader& r, std::uint32_t ver) {
        check_version(r, "CardiacPhase", ver, 1);
        CardiacPhase p;
        p.phase_index = r.i32();
        p.phase_count = r.i32();
        p.cycle_fraction = r.f64();
        p.time_since_r_ms = r.f64();
        p.stale = r.boolean();
        p.frame_time_ns = r.i64();
        return p;
      });
  reg.add<XrayFrame>(
      "XrayFrame", 1,
      [](const XrayFrame& f, ByteWriter& w) {
        w.i32(f.width);
        w.i32(f.height);
        w.i32(f.bits);
        w.u64(f.frame_number);
        w.i64(f.timestamp_ns);
        w.u16_array(f.pixels);
      },
      [](ByteReader& r, std::uint32_t ver) {
        check_version(r, "XrayFrame", ver, 1);
        XrayFrame f;
        f.width = get_dim(r, "XrayFrame width");
        f.height = get_dim(r, "XrayFrame height");
        f.bits = r.i32();
        if (f.bits < 1 || f.bits > 16)
          r.fail("XrayFrame bits must be 1..16, found " + std::to_string(f.bits));
        f.frame_number = r.u64();
        f.timestamp_ns = r.i64();
        f.pixels = r.u16_array();
        if (f.pixels.size() !=
            static_cast<std::size_t>(f.width) * static_cast<std::size_t>(f.height))
          r.fail("XrayFrame of " + std::to_string(f.width) + " x " + std::to_string(f.height) +
                 " pixels carries " + std::to_string(f.pixels.size()) + " pixel values");
        return f;
      });
  reg.add<Image2D>(
      "Image2D", 1,
      [](const Image2D& im, ByteWriter& w) {
        w.i32(im.width);
        w.i32(im.height);
        w.i32(im.channels);
        w.u8_array(im.pixels);
      },
      [](ByteReader& r, std::uint32_t ver) {
        check_version(r, "Image2D", ver, 1);
        Image2D im;
        im.width = get_dim(r, "Image2D width");
        im.height = get_dim(r, "Image2D height");
        im.channels = r.i32();
        if (im.channels != 1 && im.channels != 3 && im.channels != 4)
          r.fail("Image2D channels must be 1, 3 or 4, found " + std::to_string(im.channels));
        im.pixels = r.u8_array();
        if (im.pixels.size() != static_cast<std::size_t>(im.width) *
                                    static_cast<std::size_t>(im.height) *
                                    static_cast<std::size_t>(im.channels))
          r.fail("Image2D of " + std::to_string(im.width) + " x " + std::to_string(im.height) +
                 " x " + std::to_string(im.channels) + " carries " +
                 std::to_string(im.pixels.size()) + " bytes");
        return im;
      });
  reg.add<Transform>(
      "Transform", 1, [](const Transform& t, ByteWriter& w) { put_transform(w, t); },
      [](ByteReader& r, std::uint32_t ver) {
        check_version(r, "Transform", ver, 1);
        return get_transform(r);
      });
  reg.add<Pose>(
      "Pose", 1,
      [](const Pose& p, ByteWriter& w) {
        put_transform(w, p.transform);
        w.boolean(p.valid);
        w.i64(p.timestamp_ns);
        w.str(p.tool);
      },
      [](ByteReader& r, std::uint32_t ver) {
        check_version(r, "Pose", ver, 1);
        Pose p;
        p.transform = get_transform(r);
        p.valid = r.boolean();
        p.timestamp_ns = r.i64();
        p.tool = r.str();
        return p;
      });
  reg.add<Projection>(
      "Projection", 1,
      [](const Projection& p, ByteWriter& w) {
        for (double v : p.P) w.f64(v);
        w.str(p.from);
        w.i32(p.width);
        w.i32(p.height);
        for (double v : p.pixel_spacing) w.f64(v);
        for (double v : p.principal_point) w.f64(v);
        w.f64(p.source_to_image_mm);
        w.f64(p.source_to_isocentre_mm);
      },
      [](ByteReader& r, std::uint32_t ver) {
        check_version(r, "Projection", ver, 1);
        Projection p;
        for (double& v : p.P) v = r.f64();
        p.from = r.str();
        p.width = get_dim(r, "Projection width");
        p.height = get_dim(r, "Projection height");
        for (double& v : p.pixel_spacing) v = r.f64();
        for (double& v : p.principal_point) v = r.f64();
        p.source_to_image_mm = r.f64();
        p.source_to_isocentre_mm = r.f64();
        return p;
      });
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Registry

struct CodecRegistry::Impl {
  mutable std::mutex mutex;
  std::map<std::string, PayloadCodec, std::less<>> codecs;
};

CodecRegistry& CodecRegistry::instance() {
  static CodecRegistry r;
  return r;
}

CodecRegistry::CodecRegistry() : impl_(new Impl) {
  register_builtins(*this);
}

void CodecRegistry::add(PayloadCodec codec) {
  if (codec.type_name.empty() || !codec.encode || !codec.decode || codec.version == 0)
    throw std::logic_error(
        "CodecRegistry::add: a codec needs a type name, version >= 1, an "
        "encoder and a decoder");
  std::lock_guard lock(impl_->mutex);
  if (impl_->codecs.count(codec.type_name))
    throw std::logic_error("CodecRegistry::add: a codec for port type '" + codec.type_name +
                           "' is already registered");
  std::string name = codec.type_name;
  impl_->codecs.emplace(std::move(name), std::move(codec));
}

const PayloadCodec* CodecRegistry::find(std::string_view type_name) const {
  std::lock_guard lock(impl_->mutex);
  auto it = impl_->codecs.find(type_name);
  return it == impl_->codecs.end() ? nullptr : &it->second;
}

const PayloadCodec& CodecRegistry::require(std::string_view type_name) const {
  if (const PayloadCodec* c = find(type_name)) return *c;
  std::string known;
  for (const auto& n : names()) known += (known.empty() ? "" : ", ") + n;
  throw CodecError("port type '" + std::string(type_name) +
                   "' has no payload codec, so it cannot be recorded or replayed (types with a "
                   "codec: " +
                   known + ")");
}

std::vector<std::string> CodecRegistry::names() const {
  std::lock_guard lock(impl_->mutex);
  std::vector<std::string> v;
  for (const auto& [k, c] : impl_->codecs) v.push_back(k);
  return v;
}

std::vector<std::uint8_t> encode_payload(const Message& m, std::uint32_t* version) {
  if (m.empty()) throw CodecError("cannot encode an empty message");
  const PayloadCodec& c = CodecRegistry::instance().require(m.type_name());
  std::vector<std::uint8_t> out;
  ByteWriter w(out);
  c.encode(m.payload.get(), w);
  if (version) *version = c.version;
  return out;
}

Message decode_payload(std::string_view type_name, std::uint32_t version,
                       std::span<const std::uint8_t> bytes) {
  const PayloadCodec& c = CodecRegistry::instance().require(type_name);
  const PortType* pt = PortTypeRegistry::instance().find(type_name);
  if (pt == nullptr)
    throw CodecError("port type '" + std::string(type_name) + "' is not registered");
  ByteReader r(bytes, std::string(type_name) + " payload");
  if (version > c.version)
    r.fail("written with codec version " + std::to_string(version) + ", newer than this build's " +
           std::to_string(c.version));
  Message m;
  m.payload = c.decode(r, version);
  r.expect_end();
  m.type = pt;
  return m;
}

}  // namespace cathflow
