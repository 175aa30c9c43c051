// bench/rpeak/rpeak_bench.cpp — speed and accuracy of the streaming R-peak detector on MIT-BIH
// record 100 (both leads, 0.04 s blocks as devices.EcgFile sends them), against the vectorised
// NumPy/SciPy Pan-Tompkins peer (peer_pan_tompkins.py) run on the same samples in the same run.
//
// usage: bench_rpeak [RECORD.hea] [repetitions]
// Prints samples per second, times real time, Se/P+ against 100.atr (150 ms window) for both,
// and the speed ratio. The machine may be shared with other builds: figures vary.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "nodes/devices/beat_match.hpp"
#include "nodes/devices/qrs_detector.hpp"
#include "nodes/devices/wfdb.hpp"

using namespace cathflow::devices;

int main(int argc, char** argv) {
  const std::filesystem::path hea =
      argc > 1 ? std::filesystem::path(argv[1])
               : std::filesystem::path(CATHFLOW_SOURCE_DIR) / "../shared/data/ecg/mitbih/100.hea";
  const int reps = argc > 2 ? std::max(1, std::atoi(argv[2])) : 5;
  if (!std::filesystem::exists(hea)) {
    std::printf("bench_rpeak: %s is absent; nothing to measure\n", hea.string().c_str());
    return 0;
  }
  const wfdb::Record rec = wfdb::read_record(hea);
  const double fs = rec.header.sampling_frequency;
  const std::filesystem::path atr = std::filesystem::path(hea).replace_extension(".atr");
  std::vector<std::int64_t> ref;
  if (std::filesystem::exists(atr))
    for (const auto& a : wfdb::read_annotation_file(atr))
      if (wfdb::is_beat(a.code)) ref.push_back(a.sample);
  const auto tol = static_cast<std::int64_t>(0.150 * fs);
  std::printf("bench_rpeak: %s, %zu leads, %zu samples at %g Hz (%.0f s), %d repetitions\n",
              hea.string().c_str(), rec.adc.size(), rec.length(), fs, rec.length() / fs, reps);

  for (std::size_t lead = 0; lead < rec.adc.size(); ++lead) {
    std::vector<float> x(rec.length());
    for (std::size_t i = 0; i < x.size(); ++i)
      x[i] = static_cast<float>(rec.header.signals[lead].to_millivolts(rec.adc[lead][i]));
    const std::size_t block = static_cast<std::size_t>(0.04 * fs);
    double best = 1e300;
    std::vector<QrsDetection> out;
    for (int r = 0; r < reps; ++r) {
      out.clear();
      out.reserve(4096);
      QrsDetectorConfig c;
      c.sample_rate_hz = fs;
      const auto t0 = std::chrono::steady_clock::now();
      QrsDetector det(c);
      for (std::size_t i = 0; i < x.size(); i += block)
        det.push(std::span<const float>(x.data() + i, std::min(block, x.size() - i)), out);
      det.finish(out);
      best = std::min(best,
                      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    std::vector<std::int64_t> got;
    for (const auto& d : out) got.push_back(static_cast<std::int64_t>(d.sample));
    const BeatMatch m = match_beats(ref, got, tol);
    const double rt = x.size() / fs / best;

    // The peer on the same samples.
    const auto tmp = std::filesystem::temp_directory_path() /
                     ("bench_rpeak_" + std::to_string(::getpid()) + ".f32");
    {
      std::ofstream f(tmp, std::ios::binary);
      f.write(reinterpret_cast<const char*>(x.data()),
              static_cast<std::streamsize>(x.size() * sizeof(float)));
    }
    const std::string script =
        (std::filesystem::path(CATHFLOW_SOURCE_DIR) / "bench/rpeak/peer_pan_tompkins.py").string();
    double peer_best = 1e300;
    std::vector<std::int64_t> peer;
    for (int r = 0; r < std::min(reps, 3); ++r) {
      const std::string cmd = "/usr/bin/python3 '" + script + "' '" + tmp.string() + "' " +
                              std::to_string(fs) + " 2>&1";
      FILE* p = ::popen(cmd.c_str(), "r");
      if (!p) break;
      std::string text;
      char buf[4096];
      std::size_t n;
      while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) text.append(buf, n);
      const int rc = ::pclose(p);
      std::istringstream in(text);
      std::string word;
      double secs = 0;
      in >> word >> secs;
      if (rc != 0 || word != "seconds") {
        std::printf("  peer failed (rc %d): %s\n", rc, text.substr(0, 300).c_str());
        break;
      }
      peer_best = std::min(peer_best, secs);
      peer.clear();
      std::int64_t s;
      while (in >> s) peer.push_back(s);
    }
    std::filesystem::remove(tmp);
    std::printf("  lead %zu (%s):\n", lead, rec.header.signals[lead].description.c_str());
    std::printf(
        "    cathflow streaming detector: %.4f s, %.3g samples/s, %.0f x real time; "
        "Se %.2f %% P+ %.2f %% (TP %zu FN %zu FP %zu)\n",
        best, x.size() / best, rt, m.sensitivity() * 100, m.positive_predictivity() * 100,
        m.true_positives, m.false_negatives, m.false_positives);
    if (peer_best < 1e300) {
      const BeatMatch pm = match_beats(ref, peer, tol);
      std::printf(
          "    peer NumPy/SciPy batch Pan-Tompkins: %.4f s, %.0f x real time; Se %.2f %% "
          "P+ %.2f %%\n",
          peer_best, x.size() / fs / peer_best, pm.sensitivity() * 100,
          pm.positive_predictivity() * 100);
      std::printf("    ratio: cathflow is %.2f x the peer's speed\n", peer_best / best);
    }
  }
  return 0;
}
