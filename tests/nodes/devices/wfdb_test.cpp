// tests/nodes/devices/wfdb_test.cpp — WFDB header, signal and annotation readers.
#include "nodes/devices/wfdb.hpp"

#include <catch2/catch.hpp>

#include "support/test_support.hpp"

using namespace cathflow::devices::wfdb;

namespace {
std::vector<std::uint8_t> bytes_of(std::initializer_list<int> v) {
  std::vector<std::uint8_t> b;
  for (int x : v) b.push_back(static_cast<std::uint8_t>(x));
  return b;
}
void put_word(std::vector<std::uint8_t>& b, unsigned w) {
  b.push_back(static_cast<std::uint8_t>(w & 0xFF));
  b.push_back(static_cast<std::uint8_t>(w >> 8));
}
}  // namespace

TEST_CASE("WFDB header: comments, blank lines, several signals, gain/baseline/units") {
  const std::string text =
      "# a comment first\n"
      "rec 3 500/1000(10) 1200 10:00:00 01/02/2003\n"
      "\n"
      "rec.dat 16 100(-5)/uV 16 0 12 345 0 lead I\n"
      "rec.dat 16 0 16 7 0 0 0 II\n"
      "other.dat 212+16 400 12 2048\n"
      "#trailing comment\n";
  const Header h = parse_header(text, "rec.hea");
  CHECK(h.record_name == "rec");
  CHECK(h.num_signals == 3);
  CHECK(h.sampling_frequency == 500);
  CHECK(h.counter_frequency == 1000);
  CHECK(h.base_counter == 10);
  CHECK(h.num_samples == 1200);
  CHECK(h.base_time == "10:00:00");
  REQUIRE(h.comments.size() == 2);
  CHECK(h.comments[0] == "a comment first");
  REQUIRE(h.signals.size() == 3);
  CHECK(h.signals[0].gain == 100);
  CHECK(h.signals[0].baseline == -5);
  CHECK(h.signals[0].units == "uV");
  CHECK(h.signals[0].description == "lead I");
  CHECK(h.signals[0].has_checksum);
  CHECK(h.signals[0].checksum == 345);
  CHECK(h.signals[0].to_millivolts(95) == Approx(1e-3));  // (95 - -5) / 100 uV
  CHECK(h.signals[1].gain == 200);                        // 0 = uncalibrated: 200 assumed
  CHECK_FALSE(h.signals[1].gain_given);
  CHECK(h.signals[1].baseline == 7);  // baseline defaults to ADC zero
  CHECK(h.signals[2].format == 212);
  CHECK(h.signals[2].byte_offset == 16);
  CHECK(h.find_signal("II") == 1);
  CHECK(h.find_signal("V5") == -1);
}

TEST_CASE("WFDB header errors name file, line, field, expected and found") {
  auto error_of = [](const std::string& text) -> std::string {
    try {
      parse_header(text, "bad.hea");
    } catch (const WfdbError& e) {
      return e.what();
    }
    return "no error";
  };
  CHECK_THAT(error_of("# c\nrec two 360\n"), Catch::Contains("bad.hea:2") &&
                                                 Catch::Contains("number of signals") &&
                                                 Catch::Contains("'two'"));
  CHECK_THAT(error_of("rec 1 360\nrec.dat 311 200\n"), Catch::Contains("bad.hea:2") &&
                                                           Catch::Contains("format") &&
                                                           Catch::Contains("212, 16 or 80"));
  CHECK_THAT(error_of("rec 2 360\nrec.dat 212 200\n"),
             Catch::Contains("2 signal lines") && Catch::Contains("found 1"));
  CHECK_THAT(error_of("rec 1 -5\n"), Catch::Contains("sampling frequency"));
  CHECK_THAT(error_of("rec 1 360\nrec.dat 212 abc\n"), Catch::Contains("gain"));
  CHECK_THAT(error_of("rec 1 360\nrec.dat 212 200 11 0 x\n"), Catch::Contains("initial value"));
  CHECK_THAT(error_of("rec/2 1 360\n"), Catch::Contains("multi-segment"));
  CHECK_THAT(error_of("# only comments\n"), Catch::Contains("record line"));
  CHECK_THAT(error_of("rec 1 360\na.dat 16\nb.dat 16\n"), Catch::Contains("bad.hea:3"));
  CHECK_THAT(error_of("rec 2 360\na.dat 16\na.dat 212\n"),
             Catch::Contains("format 16 like the other signals"));
  CHECK_THAT(error_of(std::string("rec 1 360\0", 10)), Catch::Contains("NUL"));
}

TEST_CASE("WFDB signal formats 16, 212 and 80 decode, initial values and checksums verified") {
  // Two signals, three samples each: s0 = 1, -2, 2047; s1 = -2048, 5, 100.
  const std::vector<int> s0 = {1, -2, 2047}, s1 = {-2048, 5, 100};
  auto sum16 = [](const std::vector<int>& v) {
    std::uint16_t s = 0;
    for (int x : v) s = static_cast<std::uint16_t>(s + static_cast<std::uint16_t>(x));
    return static_cast<int>(static_cast<std::int16_t>(s));
  };
  const std::string sig = std::to_string(s0[0]) + " " + std::to_string(sum16(s0));
  const std::string sig1 = std::to_string(s1[0]) + " " + std::to_string(sum16(s1));
  SECTION("format 16") {
    const Header h = parse_header(
        "r 2 100 3\nr.dat 16 200 16 0 " + sig + "\nr.dat 16 200 16 0 " + sig1 + "\n", "r.hea");
    std::vector<std::uint8_t> b;
    for (int i = 0; i < 3; ++i) {
      put_word(b, static_cast<std::uint16_t>(s0[i]));
      put_word(b, static_cast<std::uint16_t>(s1[i]));
    }
    const std::vector<int> group = {0, 1};
    const auto out = decode_signal_file(h, group, b, "r.dat");
    CHECK(out[0] == s0);
    CHECK(out[1] == s1);
    b[0] ^= 1;  // corrupt: first sample changes -> initial value mismatch
    CHECK_THROWS_WITH(decode_signal_file(h, group, b, "r.dat"),
                      Catch::Contains("r.dat") && Catch::Contains("initial value"));
    b[0] ^= 1;
    b[4] ^= 1;  // second sample of s0 -> checksum mismatch
    CHECK_THROWS_WITH(decode_signal_file(h, group, b, "r.dat"),
                      Catch::Contains("checksum") && Catch::Contains("r.hea line 2"));
    b.resize(10);  // truncated
    CHECK_THROWS_WITH(decode_signal_file(h, group, b, "r.dat"),
                      Catch::Contains("3 samples per signal") && Catch::Contains("found 2"));
  }
  SECTION("format 212") {
    const Header h = parse_header(
        "r 2 100 3\nr.dat 212 200 12 0 " + sig + "\nr.dat 212 200 12 0 " + sig1 + "\n", "r.hea");
    std::vector<std::uint8_t> b;
    std::vector<int> inter;
    for (int i = 0; i < 3; ++i) {
      inter.push_back(s0[i]);
      inter.push_back(s1[i]);
    }
    for (std::size_t i = 0; i < inter.size(); i += 2) {
      const unsigned a = static_cast<unsigned>(inter[i]) & 0xFFF,
                     c = static_cast<unsigned>(inter[i + 1]) & 0xFFF;
      b.push_back(static_cast<std::uint8_t>(a & 0xFF));
      b.push_back(static_cast<std::uint8_t>(((a >> 8) & 0x0F) | ((c >> 4) & 0xF0)));
      b.push_back(static_cast<std::uint8_t>(c & 0xFF));
    }
    const std::vector<int> group = {0, 1};
    const auto out = decode_signal_file(h, group, b, "r.dat");
    CHECK(out[0] == s0);
    CHECK(out[1] == s1);
  }
  SECTION("format 80 and a byte offset") {
    const Header h = parse_header("r 1 100 2\nr.dat 80+2 10 8 0 -128\n", "r.hea");
    const auto b = bytes_of({9, 9, 0, 255});
    const std::vector<int> group = {0};
    const auto out = decode_signal_file(h, group, b, "r.dat");
    CHECK(out[0] == std::vector<int>{-128, 127});
  }
}

TEST_CASE("WFDB annotations: codes, SKIP, NUM/CHN/SUB/AUX modifiers") {
  std::vector<std::uint8_t> b;
  put_word(b, (28u << 10) | 5);  // RHYTHM at 5
  put_word(b, (63u << 10) | 3);  // AUX, 3 bytes + pad
  b.insert(b.end(), {'(', 'N', 0, 0});
  put_word(b, (1u << 10) | 100);  // N at 105
  put_word(b, (61u << 10) | 2);   // SUB 2
  put_word(b, 59u << 10);         // SKIP 70000
  put_word(b, 70000u >> 16);
  put_word(b, 70000u & 0xFFFF);
  put_word(b, (5u << 10) | 0);   // V at 70105
  put_word(b, (62u << 10) | 1);  // CHN 1
  put_word(b, 0);
  const auto a = parse_annotations(b, "x.atr");
  REQUIRE(a.size() == 3);
  CHECK(a[0].sample == 5);
  CHECK(a[0].aux == "(N");
  CHECK_FALSE(is_beat(a[0].code));
  CHECK(a[1].sample == 105);
  CHECK(code_mnemonic(a[1].code) == "N");
  CHECK(a[1].subtype == 2);
  CHECK(a[2].sample == 70105);
  CHECK(code_mnemonic(a[2].code) == "V");
  CHECK(a[2].chan == 1);
  // Truncated AUX and SKIP are clear errors.
  std::vector<std::uint8_t> t;
  put_word(t, (1u << 10) | 1);
  put_word(t, (63u << 10) | 9);
  t.push_back('x');
  CHECK_THROWS_WITH(parse_annotations(t, "t.atr"), Catch::Contains("t.atr") &&
                                                       Catch::Contains("AUX") &&
                                                       Catch::Contains("9 bytes"));
  std::vector<std::uint8_t> s;
  put_word(s, 59u << 10);
  CHECK_THROWS_WITH(parse_annotations(s, "s.atr"), Catch::Contains("SKIP"));
}

TEST_CASE("WFDB readers survive arbitrary bytes without crashing") {
  std::uint32_t state = 12345;
  auto rnd = [&] { return (state = state * 1664525u + 1013904223u) >> 24; };
  for (int round = 0; round < 2000; ++round) {
    std::vector<std::uint8_t> b(rnd() % 64);
    for (auto& x : b) x = static_cast<std::uint8_t>(rnd());
    try {
      parse_annotations(b, "fuzz.atr");
    } catch (const WfdbError&) {
    }
    std::string text = "r 1 360 4\nr.dat 212 200 12 0\n";
    for (auto x : b) text += static_cast<char>(x % 2 ? ' ' + (x % 90) : '\n');
    try {
      const Header h = parse_header(text, "fuzz.hea");
      const std::vector<int> group = {0};
      decode_signal_file(h, group, b, "fuzz.dat");
    } catch (const WfdbError&) {
    }
  }
  SUCCEED("no crash");
}

TEST_CASE("MIT-BIH record 100: header, signals and annotations") {
  CATHFLOW_REQUIRE_SHARED_DATA(dir, "ecg/mitbih/100.hea");
  const Record r = read_record(dir);
  CHECK(r.header.num_signals == 2);
  CHECK(r.header.sampling_frequency == 360);
  CHECK(r.length() == 650000);
  CHECK(r.adc[0][0] == 995);
  CHECK(r.adc[1][0] == 1011);
  CHECK(r.header.signals[0].description == "MLII");
  CHECK(r.header.signals[1].description == "V5");
  CHECK(r.header.comments.size() == 3);
  const auto atr = read_annotation_file(dir.parent_path() / "100.atr");
  int beats = 0, n = 0, a = 0, v = 0;
  for (const auto& x : atr) {
    beats += is_beat(x.code);
    n += code_mnemonic(x.code) == "N";
    a += code_mnemonic(x.code) == "A";
    v += code_mnemonic(x.code) == "V";
  }
  CHECK(beats == 2273);
  CHECK(n == 2239);
  CHECK(a == 33);
  CHECK(v == 1);
  CHECK(atr.size() == 2274);  // plus one rhythm mark
  CHECK(atr[0].aux == "(N");
}
