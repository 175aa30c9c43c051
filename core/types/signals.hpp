// cathflow/core/types/signals.hpp — ECG and cardiac timing
// (port types `EcgSamples`, `RPeak`, `CardiacPhase`).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace cathflow {

/// A block of consecutive ECG samples of one or more leads.
struct EcgSamples {
  double sample_rate_hz = 0;
  std::uint64_t first_sample = 0;           // index of samples[0] in the record
  std::int64_t t0_ns = 0;                   // time of the first sample (run clock)
  std::vector<std::string> leads;           // lead names
  std::vector<std::vector<float>> samples;  // [lead][i], millivolts
};

struct RPeak {
  std::int64_t time_ns = 0;           // the R-wave's own time (back-dated fiducial)
  std::int64_t decision_time_ns = 0;  // when the detector decided
  std::uint64_t sample = 0;           // sample index of the fiducial
  double rr_s = 0;                    // running RR estimate, 0 until known
};

struct CardiacPhase {
  int phase_index = 0;  // index into the MeshSeries
  int phase_count = 0;
  double cycle_fraction = 0;  // 0..1 position in the cardiac cycle
  double time_since_r_ms = 0;
  bool stale = false;  // no ECG within the timeout: fallback phase
  std::int64_t frame_time_ns = 0;
};

}  // namespace cathflow
