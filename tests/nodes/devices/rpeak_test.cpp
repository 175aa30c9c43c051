// tests/nodes/devices/rpeak_test.cpp — the R-peak detector: MIT-BIH record 100 against its
// reference annotations (through the saved graph graphs/ecg_rpeaks.json), synthetic ECGs with
// known R-peaks, the XA cine's embedded ECG against its R-wave pointers, and bad input.
#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <fstream>
#include <sstream>

#include "core/graph/executor.hpp"
#include "core/graph/graph_io.hpp"
#include "nodes/devices/beat_match.hpp"
#include "nodes/devices/ecgsyn.hpp"
#include "nodes/devices/qrs_detector.hpp"
#include "nodes/devices/wfdb.hpp"
#include "support/test_support.hpp"
#include "support/timing.hpp"

using namespace cathflow;
using namespace cathflow::devices;

namespace {

struct CsvPeak {
  std::int64_t sample;
  double time_s, decision_s, rr_s;
};

std::vector<CsvPeak> read_rpeaks_csv(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  REQUIRE(line == "sample,time_s,decision_time_s,rr_s");
  std::vector<CsvPeak> out;
  while (std::getline(in, line)) {
    CsvPeak c{};
    char comma;
    std::istringstream ss(line);
    ss >> c.sample >> comma >> c.time_s >> comma >> c.decision_s >> comma >> c.rr_s;
    REQUIRE(ss);
    out.push_back(c);
  }
  return out;
}

std::vector<std::int64_t> beat_samples(const std::filesystem::path& ann) {
  std::vector<std::int64_t> v;
  for (const auto& a : wfdb::read_annotation_file(ann))
    if (wfdb::is_beat(a.code)) v.push_back(a.sample);
  return v;
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))];
}

RunResult run_saved_graph(const std::filesystem::path& file,
                          const std::vector<std::pair<std::string, std::string>>& sets,
                          const std::filesystem::path& out) {
  LoadResult lr = load_graph(file);
  REQUIRE(lr.ok());
  for (const auto& [k, v] : sets) {
    const auto dot = k.find('.');
    lr.graph.set_param(k.substr(0, dot), k.substr(dot + 1), json(v));
  }
  RunOptions o;
  o.out_dir = out;
  return run_graph(lr.graph, o);
}

}  // namespace

TEST_CASE("record 100 through graphs/ecg_rpeaks.json: Se and P+ >= 99.5 %, latency p95 <= 250 ms") {
  CATHFLOW_REQUIRE_SHARED_DATA(hea, "ecg/mitbih/100.hea");
  const auto out = test::temp_dir("rpeaks_100");
  const auto t0 = std::chrono::steady_clock::now();
  const RunResult r = run_saved_graph(test::source_dir() / "graphs/ecg_rpeaks.json",
                                      {{"ecg.path", hea.string()}, {"ecg.lead", "MLII"}}, out);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);
  const auto peaks = read_rpeaks_csv(out / "rpeaks.csv");
  std::vector<std::int64_t> det;
  std::vector<double> latency;
  for (const auto& p : peaks) {
    det.push_back(p.sample);
    latency.push_back(p.decision_s - p.time_s);
    CHECK(p.time_s == Approx(p.sample / 360.0).margin(1.0 / 360));
  }
  const std::int64_t tol = static_cast<std::int64_t>(0.150 * 360);
  const BeatMatch ours = match_beats(beat_samples(hea.parent_path() / "100.atr"), det, tol);
  const BeatMatch qrs = match_beats(beat_samples(hea.parent_path() / "100.atr"),
                                    beat_samples(hea.parent_path() / "100.qrs"), tol);
  const double p95 = percentile(latency, 0.95);
  const double speed = 650000 / 360.0 / wall;
  WARN("record 100 (MLII) vs 100.atr, 150 ms window:\n"
       << "  cathflow RPeakDetector: Se " << ours.sensitivity() * 100 << " %  P+ "
       << ours.positive_predictivity() * 100 << " %  (TP " << ours.true_positives << ", FN "
       << ours.false_negatives << ", FP " << ours.false_positives << ")\n"
       << "  100.qrs (reference detector): Se " << qrs.sensitivity() * 100 << " %  P+ "
       << qrs.positive_predictivity() * 100 << " %  (TP " << qrs.true_positives << ", FN "
       << qrs.false_negatives << ", FP " << qrs.false_positives << ")\n"
       << "  decision latency p50 " << percentile(latency, 0.5) * 1000 << " ms, p95 " << p95 * 1000
       << " ms, max " << percentile(latency, 1.0) * 1000 << " ms (0.04 s blocks)\n"
       << "  whole graph (read, detect, write CSV): " << speed << " x real time");
  CHECK(ours.sensitivity() >= 0.995);
  CHECK(ours.positive_predictivity() >= 0.995);
  CHECK(p95 <= 0.250);
  for (const auto& p : peaks) CHECK(p.decision_s >= p.time_s);
  CATHFLOW_REQUIRE_TIMING(speed >= 1000);  // generous: the bench measures the detector itself
}

TEST_CASE("record 100, lead V5 by index through --set on the command line") {
  CATHFLOW_REQUIRE_SHARED_DATA(hea, "ecg/mitbih/100.hea");
  const auto out = test::temp_dir("rpeaks_100_v5");
  const auto res = test::cathflow_cli(
      "run " + test::shell_quote((test::source_dir() / "graphs/ecg_rpeaks.json").string()) +
      " --set " + test::shell_quote("ecg.path=" + hea.string()) + " --set ecg.lead=1 --out " +
      test::shell_quote(out.string()));
  INFO(res.output);
  REQUIRE(res.exit_code == 0);
  std::vector<std::int64_t> det;
  for (const auto& p : read_rpeaks_csv(out / "rpeaks.csv")) det.push_back(p.sample);
  const BeatMatch m = match_beats(beat_samples(hea.parent_path() / "100.atr"), det, 54);
  WARN("record 100 lead V5: Se " << m.sensitivity() * 100 << " %, P+ "
                                 << m.positive_predictivity() * 100 << " %");
  CHECK(m.sensitivity() >= 0.99);
  CHECK(m.positive_predictivity() >= 0.99);
}

TEST_CASE("bad lead and bad record are clear errors") {
  CATHFLOW_REQUIRE_SHARED_DATA(hea, "ecg/mitbih/100.hea");
  const auto out = test::temp_dir("rpeaks_bad");
  RunResult r = run_saved_graph(test::source_dir() / "graphs/ecg_rpeaks.json",
                                {{"ecg.path", hea.string()}, {"ecg.lead", "V1"}}, out);
  CHECK(r.status != RunStatus::Ok);
  CHECK_THAT(r.message, Catch::Contains("lead") && Catch::Contains("MLII") &&
                            Catch::Contains("V5") && Catch::Contains("'V1'"));
  r = run_saved_graph(test::source_dir() / "graphs/ecg_rpeaks.json",
                      {{"ecg.path", hea.string()}, {"ecg.lead", "7"}}, out);
  CHECK(r.status != RunStatus::Ok);
  CHECK_THAT(r.message, Catch::Contains("index below 2"));
  // A header whose checksum does not match its data.
  const auto dir = test::temp_dir("rpeaks_badsum");
  std::filesystem::copy_file(hea.parent_path() / "100.dat", dir / "100.dat");
  {
    std::ofstream h(dir / "100.hea");
    h << "100 2 360 650000\n100.dat 212 200 11 1024 995 -22130 0 MLII\n"
         "100.dat 212 200 11 1024 1011 20052 0 V5\n";
  }
  r = run_saved_graph(test::source_dir() / "graphs/ecg_rpeaks.json",
                      {{"ecg.path", (dir / "100.hea").string()}}, out);
  CHECK(r.status != RunStatus::Ok);
  CHECK_THAT(r.message, Catch::Contains("checksum") && Catch::Contains("-22130") &&
                            Catch::Contains("100.hea line 2"));
}

TEST_CASE("synthetic ECGs: every true R-peak found, fiducials within a few ms") {
  struct Case {
    double bpm, ectopic, noise, wander, fs;
  };
  for (const Case c :
       {Case{70, 0, 0.01, 0.1, 500}, Case{70, 0.1, 0.05, 0.3, 500}, Case{130, 0.05, 0.05, 0.2, 360},
        Case{45, 0, 0.1, 0.5, 250}, Case{90, 0, 0.02, 0.1, 1000}}) {
    EcgSynConfig sc;
    sc.sample_rate_hz = c.fs;
    sc.heart_rate_bpm = c.bpm;
    sc.ectopic_rate = c.ectopic;
    sc.noise_mv = c.noise;
    sc.wander_mv = c.wander;
    sc.mains_mv = 0.02;
    sc.seed = 7;
    EcgSynthesizer syn(sc);
    std::vector<float> x;
    syn.generate(static_cast<std::size_t>(120 * c.fs), x);
    QrsDetectorConfig qc;
    qc.sample_rate_hz = c.fs;
    QrsDetector det(qc);
    std::vector<QrsDetection> found;
    for (std::size_t i = 0; i < x.size(); i += 17)
      det.push(std::span<const float>(x.data() + i, std::min<std::size_t>(17, x.size() - i)),
               found);
    det.finish(found);
    std::vector<std::int64_t> ref, got;
    for (const auto& b : syn.beats()) ref.push_back(std::llround(b.r_time_s * c.fs));
    for (const auto& d : found) got.push_back(static_cast<std::int64_t>(d.sample));
    const BeatMatch m = match_beats(ref, got, static_cast<std::int64_t>(0.15 * c.fs));
    INFO("bpm " << c.bpm << " ectopic " << c.ectopic << " noise " << c.noise << " fs " << c.fs);
    CHECK(m.sensitivity() >= 0.995);
    CHECK(m.positive_predictivity() >= 0.995);
    double mean_abs = 0;
    for (auto o : m.offsets) mean_abs += std::abs(static_cast<double>(o));
    mean_abs /= static_cast<double>(m.offsets.size());
    CHECK(mean_abs / c.fs < 0.005);
  }
}

TEST_CASE("a flat or missing signal gives no R-peaks, and finish() is safe") {
  QrsDetectorConfig qc;
  qc.sample_rate_hz = 360;
  QrsDetector det(qc);
  std::vector<QrsDetection> out;
  std::vector<float> flat(3600, 0.5f);
  flat[100] = std::numeric_limits<float>::quiet_NaN();
  det.push(flat, out);
  det.finish(out);
  det.finish(out);
  CHECK(out.empty());
  CHECK_THROWS_WITH(QrsDetector(QrsDetectorConfig{10}), Catch::Contains("sample rate"));
}

TEST_CASE("angio_0002.dcm embedded ECG: R-peaks within one frame of the R-wave pointers") {
  CATHFLOW_REQUIRE_SHARED_DATA(xa, "xa/angio_0002.dcm");
  Graph g;
  g.add_node("xa", "devices.XaPlayback", json{{"path", xa.string()}});
  g.add_node("det", "devices.RPeakDetector");
  g.add_node("w", "devices.RPeakCsvWriter");
  g.add_link("xa.ecg", "det.ecg");
  g.add_link("det.rpeaks", "w.rpeaks");
  const auto out = test::temp_dir("xa_rpeaks");
  RunOptions o;
  o.out_dir = out;
  const RunResult r = run_graph(g, o);
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);
  const auto peaks = read_rpeaks_csv(out / "rpeaks.csv");
  const std::vector<int> pointers = {20, 53, 77};  // 1-based DICOM frame numbers
  REQUIRE(peaks.size() == pointers.size());
  std::ostringstream s;
  for (std::size_t i = 0; i < peaks.size(); ++i) {
    const double frame_number = std::floor(peaks[i].time_s / 0.033) + 1;
    s << "R at " << peaks[i].time_s << " s = frame " << frame_number << " (pointer " << pointers[i]
      << "); ";
    CHECK(std::abs(frame_number - pointers[i]) <= 1);
    // The strip is 3.2 s, shorter than 10 s: learning spans it, decisions at its end.
    CHECK(peaks[i].decision_s == Approx(96 * 0.033 - 1 / 1212.12).margin(0.002));
  }
  WARN(s.str());
}
