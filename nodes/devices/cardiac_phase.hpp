// nodes/devices/cardiac_phase.hpp — which phase of a cine MRI mesh series matches a moment of the
// live cardiac cycle, from R-peak times; independent of the graph (devices.CardiacPhase wraps it).
//
// The rule, for a frame at time t:
// 1. The last R-peak at or before t gives the elapsed time d = t - R. R-peaks reach the detector's
//    consumers ~0.2 s late, and a beat may be missed: when d is at least the current RR estimate,
//    the beats that must have happened since are predicted at R + k·RR, so d = (t - R) mod RR.
// 2. The current RR is the median of the last 8 accepted R-R intervals; an interval is accepted
//    when it lies within 70–140 % of the median so far (the first ones: within 0.25–2.5 s), so a
//    missed beat (about 2 RR) or an ectopic beat's short-long pair does not disturb it. Before
//    two R-peaks are known the RPeak's own running RR (rr_s) stands in, then the series'
//    nominal interval.
// 3. RR scaling: when the series has a nominal interval (the RR during the MRI acquisition),
//    d is scaled linearly to it, d' = d × nominal / RR, so the same fraction of the cycle maps
//    to the same phase at any heart rate; without a nominal interval d' = d.
// 4. The phase is the last one whose trigger time is at or before d' (each cine phase covers the
//    time from its trigger time to the next one's); before the first trigger time it is the
//    last phase of the previous cycle.
// 5. No R-peak within `timeout_s` before t (or none yet): the fallback phase (default 0, end-
//    diastole, the R-wave trigger), marked stale.
#pragma once

#include <cstdint>
#include <deque>
#include <vector>

#include "core/types/signals.hpp"

namespace cathflow::devices {

struct CardiacPhaseConfig {
  double timeout_s = 2.0;
  int fallback_phase = 0;
};

class CardiacPhaseEstimator {
 public:
  explicit CardiacPhaseEstimator(CardiacPhaseConfig config = {}) : cfg_(config) {}

  /// The series' trigger times (ms after the R wave, ascending) and nominal RR (0 = unknown).
  /// Throws std::invalid_argument for an empty or unsorted list.
  void set_series(std::vector<double> trigger_times_ms, double nominal_interval_ms);
  /// An R-peak (fiducial time). Peaks must come in time order; a repeat of the last is ignored.
  void add_rpeak(std::int64_t time_ns, double rr_hint_s = 0);
  /// The phase at time t (frames after the last R-peak, or earlier ones still in the history).
  CardiacPhase phase_at(std::int64_t t_ns) const;

  /// The current RR estimate in seconds (0 when unknown).
  double rr_estimate_s() const;
  int phase_count() const { return static_cast<int>(triggers_.size()); }

 private:
  CardiacPhaseConfig cfg_;
  std::vector<double> triggers_;
  double nominal_ms_ = 0;
  std::deque<std::int64_t> peaks_;  // recent R-peak times (ns), ascending
  std::deque<double> rr_;           // accepted R-R intervals (s)
  double rr_hint_s_ = 0;
};

}  // namespace cathflow::devices
