// Payload codecs (core/graph/codec.hpp): a round trip of every built-in codec, fixed little-endian
// bytes, and malformed bytes (every truncation, trailing bytes, newer versions, unknown types)
// rejected with a clear CodecError — never a crash.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <random>

#include "core/graph/codec.hpp"
#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "core/types/signals.hpp"
#include "support/test_support.hpp"

using namespace cathflow;

namespace {

template <class T>
std::shared_ptr<const T> round_trip(const T& v, std::vector<std::uint8_t>* bytes_out = nullptr) {
  const Message m = make_message<T>(std::make_shared<const T>(v));
  std::uint32_t version = 0;
  const std::vector<std::uint8_t> bytes = encode_payload(m, &version);
  REQUIRE(version >= 1);
  const Message back = decode_payload(m.type_name(), version, bytes);
  REQUIRE(back.type == m.type);
  if (bytes_out) *bytes_out = bytes;
  return back.as<T>();
}

Transform sample_transform() {
  Transform t;
  for (int i = 0; i < 16; ++i) t.matrix.m[static_cast<std::size_t>(i)] = 0.5 * i - 3.25;
  t.from = "mri_image";
  t.to = "patient";
  return t;
}

/// Every strict prefix of a valid payload is rejected with CodecError, as is one extra byte.
void require_truncations_rejected(const std::string& type, const std::vector<std::uint8_t>& bytes) {
  INFO(type);
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    std::span<const std::uint8_t> prefix(bytes.data(), n);
    REQUIRE_THROWS_AS(decode_payload(type, 1, prefix), CodecError);
  }
  auto longer = bytes;
  longer.push_back(0);
  REQUIRE_THROWS_WITH(decode_payload(type, 1, longer), Catch::Contains("trailing"));
}

}  // namespace

TEST_CASE("every built-in codec round-trips its payload exactly", "[record]") {
  const std::vector<std::string> expected = {"CardiacPhase", "EcgSamples", "Float",      "Image2D",
                                             "Int",          "Pose",       "Projection", "RPeak",
                                             "String",       "Transform",  "XrayFrame"};
  for (const auto& name : expected) {
    INFO(name);
    REQUIRE(CodecRegistry::instance().find(name) != nullptr);
  }
  std::vector<std::uint8_t> b;

  REQUIRE(*round_trip<std::int64_t>(-1234567890123LL, &b) == -1234567890123LL);
  require_truncations_rejected("Int", b);
  REQUIRE(b == std::vector<std::uint8_t>{0x35, 0xfb, 0x04, 0x8e, 0xe0, 0xfe, 0xff, 0xff});  // LE

  REQUIRE(*round_trip<double>(-0.1, &b) == -0.1);
  require_truncations_rejected("Float", b);
  REQUIRE(std::isnan(*round_trip<double>(std::nan(""))));

  REQUIRE(*round_trip<std::string>(std::string("ECG lost\0x", 10), &b) ==
          std::string("ECG lost\0x", 10));
  require_truncations_rejected("String", b);
  REQUIRE(round_trip<std::string>("")->empty());

  EcgSamples e;
  e.sample_rate_hz = 500;
  e.first_sample = 123456789012ULL;
  e.t0_ns = -5;
  e.leads = {"I", "II", "V1"};
  e.samples = {{0.1f, -0.2f, 1.5f}, {0.f, 0.f, 0.f}, {}};
  auto e2 = round_trip(e, &b);
  require_truncations_rejected("EcgSamples", b);
  REQUIRE(e2->sample_rate_hz == e.sample_rate_hz);
  REQUIRE(e2->first_sample == e.first_sample);
  REQUIRE(e2->t0_ns == e.t0_ns);
  REQUIRE(e2->leads == e.leads);
  REQUIRE(e2->samples == e.samples);

  RPeak rp{1'000'000'007, 1'020'000'000, 4242, 0.857};
  auto rp2 = round_trip(rp, &b);
  require_truncations_rejected("RPeak", b);
  REQUIRE(rp2->time_ns == rp.time_ns);
  REQUIRE(rp2->decision_time_ns == rp.decision_time_ns);
  REQUIRE(rp2->sample == rp.sample);
  REQUIRE(rp2->rr_s == rp.rr_s);

  CardiacPhase cp{7, 20, 0.35, 281.5, true, 99};
  auto cp2 = round_trip(cp, &b);
  require_truncations_rejected("CardiacPhase", b);
  REQUIRE(cp2->phase_index == 7);
  REQUIRE(cp2->phase_count == 20);
  REQUIRE(cp2->cycle_fraction == 0.35);
  REQUIRE(cp2->time_since_r_ms == 281.5);
  REQUIRE(cp2->stale);
  REQUIRE(cp2->frame_time_ns == 99);

  XrayFrame f;
  f.width = 5;
  f.height = 3;
  f.bits = 12;
  for (int i = 0; i < 15; ++i) f.pixels.push_back(static_cast<std::uint16_t>(i * 271 % 4096));
  f.frame_number = 77;
  f.timestamp_ns = 33'333'333;
  auto f2 = round_trip(f, &b);
  require_truncations_rejected("XrayFrame", b);
  REQUIRE(f2->width == 5);
  REQUIRE(f2->height == 3);
  REQUIRE(f2->bits == 12);
  REQUIRE(f2->pixels == f.pixels);
  REQUIRE(f2->frame_number == 77);
  REQUIRE(f2->timestamp_ns == f.timestamp_ns);

  Image2D im;
  im.width = 2;
  im.height = 2;
  im.channels = 3;
  im.pixels = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 255};
  auto im2 = round_trip(im, &b);
  require_truncations_rejected("Image2D", b);
  REQUIRE(im2->width == 2);
  REQUIRE(im2->channels == 3);
  REQUIRE(im2->pixels == im.pixels);

  const Transform t = sample_transform();
  auto t2 = round_trip(t, &b);
  require_truncations_rejected("Transform", b);
  REQUIRE(t2->matrix.m == t.matrix.m);
  REQUIRE(t2->from == "mri_image");
  REQUIRE(t2->to == "patient");

  Pose p{t, false, 123, "carm"};
  auto p2 = round_trip(p, &b);
  require_truncations_rejected("Pose", b);
  REQUIRE(p2->transform.matrix.m == t.matrix.m);
  REQUIRE(p2->transform.to == "patient");
  REQUIRE_FALSE(p2->valid);
  REQUIRE(p2->timestamp_ns == 123);
  REQUIRE(p2->tool == "carm");

  Projection pr;
  for (int i = 0; i < 12; ++i) pr.P[static_cast<std::size_t>(i)] = i * 1.5 - 2;
  pr.from = "carm";
  pr.width = 1024;
  pr.height = 768;
  pr.pixel_spacing = {0.3, 0.31};
  pr.principal_point = {511.5, 383.5};
  pr.source_to_image_mm = 1200;
  pr.source_to_isocentre_mm = 750;
  auto pr2 = round_trip(pr, &b);
  require_truncations_rejected("Projection", b);
  REQUIRE(pr2->P == pr.P);
  REQUIRE(pr2->from == "carm");
  REQUIRE(pr2->width == 1024);
  REQUIRE(pr2->height == 768);
  REQUIRE(pr2->pixel_spacing == pr.pixel_spacing);
  REQUIRE(pr2->principal_point == pr.principal_point);
  REQUIRE(pr2->source_to_image_mm == 1200);
  REQUIRE(pr2->source_to_isocentre_mm == 750);
}

TEST_CASE("a large X-ray frame round-trips (bulk pixel copy)", "[record]") {
  XrayFrame f;
  f.width = 1024;
  f.height = 1024;
  f.pixels.resize(1024 * 1024);
  for (std::size_t i = 0; i < f.pixels.size(); ++i)
    f.pixels[i] = static_cast<std::uint16_t>(i * 2654435761u >> 16);
  std::vector<std::uint8_t> b;
  auto f2 = round_trip(f, &b);
  REQUIRE(b.size() == 4 * 3 + 8 + 8 + 8 + 2 * f.pixels.size());
  REQUIRE(f2->pixels == f.pixels);
}

TEST_CASE("malformed payload bytes are a clear CodecError, never a crash", "[record]") {
  SECTION("types without a codec are named") {
    REQUIRE_THROWS_WITH(
        CodecRegistry::instance().require("Volume"),
        Catch::Contains("'Volume' has no payload codec") && Catch::Contains("XrayFrame"));
    Mesh mesh;
    const Message m = make_message<Mesh>(std::make_shared<const Mesh>(mesh));
    REQUIRE_THROWS_WITH(encode_payload(m), Catch::Contains("'Mesh' has no payload codec"));
    REQUIRE_THROWS_AS(decode_payload("NoSuchType", 1, {}), CodecError);
  }
  SECTION("a newer codec version than this build's is refused") {
    std::vector<std::uint8_t> b(8, 0);
    REQUIRE_THROWS_WITH(decode_payload("Int", 2, b), Catch::Contains("newer"));
    REQUIRE_THROWS_WITH(decode_payload("Int", 0, b), Catch::Contains("unsupported"));
  }
  SECTION("inconsistent sizes are refused") {
    XrayFrame f;
    f.width = 4;
    f.height = 4;
    f.pixels.resize(15);  // one short
    const Message m = make_message<XrayFrame>(std::make_shared<const XrayFrame>(f));
    const auto b = encode_payload(m);
    REQUIRE_THROWS_WITH(decode_payload("XrayFrame", 1, b),
                        Catch::Contains("4 x 4") && Catch::Contains("15"));
    // An array count far beyond the bytes present (no huge allocation).
    std::vector<std::uint8_t> s = {0xff, 0xff, 0xff, 0xff};
    REQUIRE_THROWS_WITH(decode_payload("String", 1, s), Catch::Contains("truncated"));
  }
  SECTION("random bytes for every type: decoded or rejected, nothing else") {
    std::mt19937 rng(42);
    for (const auto& name : CodecRegistry::instance().names()) {
      for (int i = 0; i < 300; ++i) {
        std::vector<std::uint8_t> b(rng() % 80);
        for (auto& x : b) x = static_cast<std::uint8_t>(rng());
        try {
          (void)decode_payload(name, 1, b);
        } catch (const CodecError&) {
        }
      }
    }
  }
}
