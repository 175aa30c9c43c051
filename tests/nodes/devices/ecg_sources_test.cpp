// tests/nodes/devices/ecg_sources_test.cpp — ECG record loading (CSV, DICOM Waveform, WFDB) and
// the source nodes devices.EcgFile, devices.EcgSynthetic and devices.XaPlayback, driven through
// the one-node harness.
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>

#include "core/types/image.hpp"
#include "core/types/signals.hpp"
#include "nodes/devices/ecg_record.hpp"
#include "nodes/devices/ecgsyn.hpp"
#include "nodes/devices/qrs_detector.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::devices;

TEST_CASE("CSV ECG: names, time column, sample rate, errors with line and column") {
  const EcgRecord r =
      parse_csv_ecg("# exported\ntime,I,II\n0,0.1,0.2\n0.002,0.3,0.4\n0.004,0.5,0.6\n", "a.csv", 0);
  CHECK(r.sample_rate_hz == Approx(500));
  REQUIRE(r.leads == std::vector<std::string>{"I", "II"});
  CHECK(r.samples[1][2] == Approx(0.6f));
  CHECK(r.lead_index("II") == 1);
  CHECK(r.lead_index("0") == 0);
  CHECK_THROWS_WITH(r.lead_index("V9"), Catch::Contains("a.csv") && Catch::Contains("'V9'") &&
                                            Catch::Contains("0 'I', 1 'II'"));
  const EcgRecord n = parse_csv_ecg("1\n2\n3\n", "b.csv", 250);
  CHECK(n.sample_rate_hz == 250);
  CHECK(n.leads == std::vector<std::string>{"lead 0"});
  CHECK_THROWS_WITH(parse_csv_ecg("1\n2\n", "b.csv", 0), Catch::Contains("sample rate"));
  CHECK_THROWS_WITH(parse_csv_ecg("x,y\n1,2\n3\n", "c.csv", 100),
                    Catch::Contains("c.csv:3") && Catch::Contains("expected 2 columns"));
  CHECK_THROWS_WITH(parse_csv_ecg("x,y\n1,2\n3,abc\n", "c.csv", 100),
                    Catch::Contains("c.csv:3: column 2") && Catch::Contains("'abc'"));
  CHECK_THROWS_WITH(parse_csv_ecg("t,a\n0,1\n0.1,1\n0.3,1\n", "d.csv", 0),
                    Catch::Contains("uniform"));
}

TEST_CASE("DICOM 12-lead ECG Waveform: leads, rate, and R-peaks near the vendor's fiducials") {
  CATHFLOW_REQUIRE_SHARED_DATA(dcm, "dicom/pydicom/waveform_ecg.dcm");
  const EcgRecord r = load_dicom_ecg(dcm);
  CHECK(r.sample_rate_hz == 1000);
  CHECK(r.length() == 10000);
  REQUIRE(r.leads.size() == 12);
  CHECK(r.leads[0] == "I");
  CHECK(r.leads[1] == "II");
  CHECK(r.leads[3] == "aVR");
  CHECK(r.lead_index("V6") == 11);
  QrsDetectorConfig c;
  c.sample_rate_hz = 1000;
  QrsDetector det(c);
  std::vector<QrsDetection> out;
  det.push(r.samples[1], out);
  det.finish(out);
  // The file's first fiducial point (Waveform Annotation Sequence) is at sample 527; its RR
  // interval annotation says 982 ms: 10 beats in 10 s.
  REQUIRE(out.size() == 10);
  CHECK(std::llabs(static_cast<long long>(out[0].sample) - 527) <= 20);
  CHECK(out[5].rr_s == Approx(0.982).margin(0.03));
  // Not a DICOM file / not an ECG.
  CHECK_THROWS_WITH(load_dicom_ecg(dcm.parent_path() / "MR_small.dcm"),
                    Catch::Contains("Waveform Sequence"));
  CHECK_THROWS_WITH(load_dicom_ecg(dcm.parent_path() / "MR_truncated.dcm"),
                    Catch::Contains("MR_truncated.dcm"));
}

TEST_CASE("devices.EcgFile plays a CSV record in timed blocks forming one set") {
  const auto dir = test::temp_dir("ecgfile_csv");
  {
    std::ofstream f(dir / "e.csv");
    f << "a,b\n";
    for (int i = 0; i < 1000; ++i) f << i << "," << -i << "\n";
  }
  auto t = test::make_node("devices.EcgFile", json{{"path", (dir / "e.csv").string()},
                                                   {"lead", "b"},
                                                   {"sample_rate_hz", 250.0},
                                                   {"block_s", 0.1},
                                                   {"start_s", 2.0}});
  int calls = 0;
  while (t.node->generate(*t.ctx)) ++calls;
  const auto blocks = t.ctx->take("ecg");
  REQUIRE(blocks.size() == 40);
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    const auto b = blocks[i].as<EcgSamples>();
    CHECK(b->first_sample == i * 25);
    CHECK(b->t0_ns == 2'000'000'000 + static_cast<std::int64_t>(i) * 100'000'000);
    CHECK(blocks[i].timestamp_ns == b->t0_ns);
    CHECK(b->leads == std::vector<std::string>{"b"});
    CHECK(b->samples[0][0] == -static_cast<float>(i * 25));
    CHECK(blocks[i].set.index == static_cast<int>(i));
    CHECK(blocks[i].set.size == 40);
  }
  CHECK_THROWS_WITH(test::make_node("devices.EcgFile", json{{"path", (dir / "none.hea").string()}}),
                    Catch::Contains("none.hea") && Catch::Contains("no such file"));
}

TEST_CASE("devices.EcgSynthetic: deterministic, with its true R-peaks on `truth`") {
  const json p{{"duration_s", 20.0}, {"heart_rate_bpm", 75.0}, {"seed", 3}};
  auto a = test::make_node("devices.EcgSynthetic", p);
  auto b = test::make_node("devices.EcgSynthetic", p);
  while (a.node->generate(*a.ctx)) {
  }
  while (b.node->generate(*b.ctx)) {
  }
  const auto ea = a.ctx->take("ecg"), eb = b.ctx->take("ecg");
  REQUIRE(ea.size() == eb.size());
  for (std::size_t i = 0; i < ea.size(); ++i)
    CHECK(ea[i].as<EcgSamples>()->samples == eb[i].as<EcgSamples>()->samples);
  const auto truth = a.ctx->take("truth");
  // 75 bpm for 20 s: about 25 beats.
  CHECK(truth.size() >= 23);
  CHECK(truth.size() <= 26);
  for (std::size_t i = 1; i < truth.size(); ++i) {
    const auto r0 = truth[i - 1].as<RPeak>(), r1 = truth[i].as<RPeak>();
    CHECK((r1->time_ns - r0->time_ns) * 1e-9 == Approx(0.8).margin(0.12));
    CHECK(r1->decision_time_ns >= r1->time_ns);
  }
  CHECK_THROWS_WITH(EcgSynthesizer(EcgSynConfig{.sample_rate_hz = 500, .heart_rate_bpm = 400}),
                    Catch::Contains("heart rate") && Catch::Contains("20..250"));
}

TEST_CASE("devices.XaPlayback: 96 frames at 33 ms, ECG blocks, R-wave pointers as R-peaks") {
  CATHFLOW_REQUIRE_SHARED_DATA(xa, "xa/angio_0002.dcm");
  auto t = test::make_node("devices.XaPlayback", json{{"path", xa.string()}});
  while (t.node->generate(*t.ctx)) {
  }
  const auto frames = t.ctx->take("frames");
  const auto ecg = t.ctx->take("ecg");
  const auto rp = t.ctx->take("rpeaks");
  REQUIRE(frames.size() == 96);
  const auto f10 = frames[10].as<XrayFrame>();
  CHECK(f10->width == 512);
  CHECK(f10->height == 512);
  CHECK(f10->bits == 8);
  CHECK(f10->timestamp_ns == 330'000'000);
  CHECK(frames[10].set.size == 96);
  std::uint64_t sum = 0;
  for (auto v : f10->pixels) sum += v;
  CHECK(sum > 0);  // decoded from JPEG, not blank
  REQUIRE(ecg.size() == 96);
  CHECK(ecg[0].as<EcgSamples>()->samples[0].size() == 40);
  CHECK(ecg[0].as<EcgSamples>()->sample_rate_hz == Approx(40 / 0.033));
  REQUIRE(rp.size() == 3);
  CHECK(rp[0].as<RPeak>()->time_ns == 19 * 33'000'000);  // frame number 20 (1-based)
  CHECK_THROWS_WITH(test::make_node("devices.XaPlayback",
                                    json{{"path", (xa.parent_path() / "nope.dcm").string()}}),
                    Catch::Contains("nope.dcm"));
}
