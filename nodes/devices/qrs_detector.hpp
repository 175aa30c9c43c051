// nodes/devices/qrs_detector.hpp — a streaming QRS (R-peak) detector of the Pan–Tompkins family,
// independent of the node graph (devices.RPeakDetector wraps it; tests and benches use it
// directly).
//
// Per sample: band-pass 5–15 Hz (2nd-order Butterworth high-pass and low-pass, bilinear
// transform, so any sample rate works), five-point derivative (spaced ~5 ms), squaring, and a
// moving-window integration over 150 ms. Peaks of the integrated signal are classified with
// adaptive signal and noise levels (SPKI, NPKI; threshold I1 = NPKI + 0.25 (SPKI - NPKI),
// I2 = I1 / 2):
// - refractory period: peaks within 200 ms of the last QRS are ignored;
// - T-wave discrimination: a peak within 360 ms of the last QRS whose maximal slope is below half
//   that QRS's slope is a T wave (counted as noise);
// - search-back: when no QRS follows the last one within 1.66 × the regular RR average, the
//   largest noise peak above I2 since then is taken as a QRS.
// The fiducial (the R wave's own sample) is back-dated: the extreme of the band-passed signal in
// the integration window locates the QRS; the fiducial is the raw sample within ±60 ms of it that
// deviates most from the local mean (the dominant deflection, the R wave in the usual leads),
// refined to sub-sample precision by a least-squares parabola through ±4 ms around it.
//
// Learning phase: the first `learning_s` seconds (default 2 s) initialise the levels (SPKI = 1/3
// of the largest integrated value, NPKI = 1/2 of its mean); the peaks found during learning are
// then classified with those levels, so no beat is lost, but their decisions are made at the end
// of learning. For a record shorter than the learning phase (or when the caller knows the whole
// record is short — devices.RPeakDetector does this for records shorter than 10 s, such as the
// 3.2 s ECG strip embedded in an X-ray cine), the learning phase spans the whole record and
// finish() makes the decisions at its end.
//
// Gaps (an ECG lead unplugged, a device that drops out): resume_after_gap() skips the samples
// that never came and restarts the filters, the integration and the peak finder from the next
// sample, as at the start of a stream, but keeps the learned signal/noise levels and RR averages
// (same patient, same lead), so beats are detected again from the first QRS after the gap, with
// no new learning phase. No R-R interval is measured across the gap.
#pragma once

#include <cstdint>
#include <deque>
#include <span>
#include <vector>

namespace cathflow::devices {

struct QrsDetectorConfig {
  double sample_rate_hz = 360;
  double learning_s = 2.0;
  double refractory_s = 0.2;
  double t_wave_window_s = 0.36;
  double searchback_factor = 1.66;
  double mwi_window_s = 0.15;
  double band_low_hz = 5;
  double band_high_hz = 15;
  /// Largest time between a peak of the integrated signal and its declaration.
  double peak_timeout_s = 0.095;
};

struct QrsDetection {
  std::uint64_t sample = 0;           // the R wave's own sample (back-dated fiducial)
  double position = 0;                // the same with sub-sample precision (quadratic fit)
  std::uint64_t decision_sample = 0;  // the sample at which the detector decided
  double rr_s = 0;                    // running RR average after this beat, 0 until known
  bool search_back = false;           // found by search-back
};

/// A direct-form-II transposed biquad.
struct Biquad {
  double b0 = 1, b1 = 0, b2 = 0, a1 = 0, a2 = 0;
  double z1 = 0, z2 = 0;
  double step(double x) {
    const double y = b0 * x + z1;
    z1 = b1 * x - a1 * y + z2;
    z2 = b2 * x - a2 * y;
    return y;
  }
  static Biquad butter_lowpass(double fc, double fs);
  static Biquad butter_highpass(double fc, double fs);
};

class QrsDetector {
 public:
  /// Throws std::invalid_argument for a sample rate outside [50, 20000] Hz or bad settings.
  explicit QrsDetector(QrsDetectorConfig config);

  /// Feeds consecutive samples (millivolts); appends the detections decided meanwhile.
  void push(std::span<const float> samples, std::vector<QrsDetection>& out);
  /// End of the stream: completes a learning phase that has not ended yet.
  void finish(std::vector<QrsDetection>& out);
  /// `missing` samples never came (a gap): the next pushed sample is sample samples_seen() +
  /// missing. Restarts the filters from it but keeps the learned levels and RR averages (see the
  /// file comment). Only after the learning phase (learning() false); throws std::logic_error
  /// otherwise.
  void resume_after_gap(std::uint64_t missing);

  std::uint64_t samples_seen() const { return n_; }
  bool learning() const { return learning_; }
  const QrsDetectorConfig& config() const { return cfg_; }

 private:
  struct Peak {
    std::uint64_t index;  // sample of the integrated signal's maximum
    double value;
    double slope;
    std::uint64_t fid;  // fiducial, computed when the peak is declared
    double fid_pos;     // sub-sample fiducial
  };
  void step(double x, std::vector<QrsDetection>& out);
  void end_learning(std::vector<QrsDetection>& out);
  void classify(const Peak& p, std::vector<QrsDetection>& out);
  void accept(const Peak& p, bool search_back, std::vector<QrsDetection>& out);
  void check_search_back(std::vector<QrsDetection>& out);
  void update_thresholds();
  double slope_at(std::uint64_t peak) const;
  std::uint64_t fiducial(std::uint64_t peak, double& position) const;
  Peak make_peak(std::uint64_t index, double value) const;
  double hist(const std::vector<float>& h, std::uint64_t i) const { return h[i & mask_]; }

  QrsDetectorConfig cfg_;
  double fs_;
  Biquad hp_, lp_;
  double offset_ = 0;  // first sample, subtracted before filtering
  // Derivative and integration.
  int dk_ = 1;                         // derivative spacing in samples
  int win_ = 1;                        // integration window in samples
  std::vector<double> bp_hist_small_;  // last 4*dk+1 band-passed samples (derivative)
  std::vector<double> sq_ring_;        // last win_ squared samples (integration)
  double mwi_sum_ = 0;
  double mwi_prev_ = 0;
  // Ring buffers of the raw, band-passed and |derivative| signals (for fiducials and slopes).
  std::vector<float> raw_, bp_, dabs_;
  std::uint64_t mask_ = 0;
  std::uint64_t n_ = 0;      // samples seen
  std::uint64_t start_ = 0;  // first sample of the current gap-free stretch (0 until a gap)

  // Peak finder on the integrated signal.
  bool rising_ = false;
  double cand_max_ = 0;
  std::uint64_t cand_idx_ = 0;

  // Classification state.
  bool learning_ = true;
  std::uint64_t learning_samples_ = 0;
  double learn_max_ = 0, learn_sum_ = 0;
  std::vector<Peak> learn_peaks_;
  double spki_ = 0, npki_ = 0, thr1_ = 0, thr2_ = 0;
  bool have_qrs_ = false;
  bool last_truncated_ = false;  // the last QRS was cut by the start of the stream
  std::uint64_t last_qrs_ = 0;
  double last_slope_ = 0;
  std::deque<double> rr1_, rr2_;  // seconds
  int rr2_misses_ = 0;
  std::vector<Peak> noise_since_qrs_;  // candidates for search-back
  std::uint64_t refractory_ = 0, t_window_ = 0, timeout_ = 0;
};

}  // namespace cathflow::devices
