// nodes/devices/ecgsyn.hpp — a synthetic ECG from a dynamical model in the style of McSharry et
// al., "A dynamical model for generating synthetic electrocardiogram signals" (IEEE TBME 2003,
// ECGSYN), independent of the node graph (devices.EcgSynthetic wraps it).
//
// State (x, y, z): (x, y) turns on the unit circle with angular speed ω = 2π / RR of the current
// beat; z follows
//     dz/dt = -Σ_i a_i Δθ_i ω exp(-Δθ_i² / (2 b_i²)) - (z - z0(t)),   Δθ_i = (θ - θ_i) mod 2π,
// for the P, Q, R, S and T events (θ_i, a_i, b_i as in the paper, widths scaled with √(HR/60)),
// integrated with 4th-order Runge–Kutta at an internal rate of at least 1 kHz. z0(t) is the
// baseline wander (respiration, `wander_hz`). The RR tachogram carries heart-rate variability as
// the sum of a Mayer wave (0.1 Hz) and respiratory sinus arrhythmia (0.25 Hz) with random phases,
// with LF/HF ratio `lf_hf`, plus a small white part. Ectopic beats (premature ventricular beats)
// come `ectopic_prematurity` early, wide, without a P wave and with an inverted T, followed by a
// compensatory pause. Output: millivolts, scaled so a normal R wave is `r_amplitude_mv` high, plus
// white measurement noise of `noise_mv` (standard deviation) and optional mains hum.
//
// The true R-peak time of each beat is the maximum of the noise-free signal near the moment θ
// crosses the R event (θ_R = 0; exact, ω is constant within a beat), refined to sub-sample
// precision with a parabola; the crossing itself is kept too. A beat is listed once the signal
// 50 ms past its crossing has been generated.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

namespace cathflow::devices {

struct EcgSynConfig {
  double sample_rate_hz = 500;
  double heart_rate_bpm = 70;
  double hrv_std_s = 0.02;  // standard deviation of RR (s)
  double lf_hf = 0.5;       // LF/HF power ratio of the variability
  double noise_mv = 0.01;   // white noise, standard deviation
  double wander_mv = 0.1;   // baseline wander amplitude
  double wander_hz = 0.25;  // baseline wander (respiration) frequency
  double mains_mv = 0;      // mains hum amplitude
  double mains_hz = 50;
  double ectopic_rate = 0;            // probability that a beat is a premature ventricular beat
  double ectopic_prematurity = 0.35;  // the ectopic beat comes this fraction of an RR early
  double r_amplitude_mv = 1.2;
  std::uint64_t seed = 1;
};

struct SynBeat {
  double r_time_s = 0;      // true R-peak time (maximum of the noise-free signal)
  double theta_time_s = 0;  // when the model's phase crossed the R event
  bool ectopic = false;
};

class EcgSynthesizer {
 public:
  /// Throws std::invalid_argument naming the setting when a value is out of range.
  explicit EcgSynthesizer(EcgSynConfig config);

  /// Appends the next `count` samples (millivolts) to `out`.
  void generate(std::size_t count, std::vector<float>& out);
  /// Beats whose R peak lies in the samples produced so far (those within 50 ms of the end may
  /// still be missing).
  const std::vector<SynBeat>& beats() const { return beats_; }
  std::uint64_t samples_generated() const { return produced_; }
  const EcgSynConfig& config() const { return cfg_; }

 private:
  void start_beat();
  double dz(double theta, double z, double t) const;

  EcgSynConfig cfg_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  double phase_lf_ = 0, phase_hf_ = 0;
  double sigma_lf_ = 0, sigma_hf_ = 0, sigma_white_ = 0;
  // Integration state.
  double t_ = 0;      // model time (s)
  double theta_ = 0;  // angle in (-π, π]
  double z_ = 0;
  double h_ = 0;                    // internal step
  int substeps_ = 1;                // internal steps per output sample
  double omega_ = 0;                // of the current beat
  bool beat_ectopic_ = false;       // the beat at the end of the current R-R interval
  bool last_beat_ectopic_ = false;  // the beat at its start
  bool next_compensatory_ = false;
  double scale_ = 1;  // model units -> mV
  std::uint64_t produced_ = 0;
  std::vector<SynBeat> beats_;
  std::vector<SynBeat> pending_;  // crossings whose maximum is not located yet
  std::vector<float> clean_;      // ring of noise-free samples
  std::uint64_t clean_mask_ = 0;
  void finalize_beats();
  double rr_mean_ = 1;
};

}  // namespace cathflow::devices
