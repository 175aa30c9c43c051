// nodes/devices/xray_synthetic.hpp — synthetic fluoroscopy of a simulated procedure, independent
// of the graph (devices.XraySynthetic wraps it; tests call it directly).
//
// Image formation. For detector pixel (u, v) of a 3x4 projection P = [M | p] (core Projection:
// u right, v down, (0,0) the centre of the first pixel) the X-ray source is C = -M^-1 p and the
// ray towards the pixel is X(s) = C + s·D with D = M^-1 (u, v, 1)^T (s > 0 in front). Along it
// the line integral of the linear attenuation coefficient is computed in closed form from the
// phantom's analytic anatomy (core/phantom HeartModel, the shape of the current cardiac phase):
//     A = mu_body·L_body + dmu_blood·(L_lv_blood + L_rv_blood) + dmu_myo·(L_lv_wall + L_rv_wall)
//         + catheter
// where each L is a chord length in mm: ray/ellipsoid and ray/half-space intersections give
// intervals (LV blood and epicardium ellipsoids cut by the base plane; the RV blood pool and free
// wall minus the LV epicardium; the chest is the phantom's elliptic cylinder). Blood and
// myocardium attenuate only slightly more than the surrounding soft tissue (dilute contrast), so
// the heart is a faint shadow. The catheter is a wire of radius r along a smooth 3-D curve whose
// tip follows a known path inside the LV blood pool; its chord at a pixel is 2·sqrt(r² - ρ²),
// ρ the distance of the ray from the wire's axis (measured in the projection and scaled to mm at
// the wire's depth); a radio-opaque tip electrode (a sphere) sits at the tip.
// Quantum noise: the detector counts N ~ Poisson(N0·exp(-A)) photons (N0 = `photons_per_pixel`,
// the dose: photons per pixel without patient; Gaussian with variance λ above λ = 64), and the
// frame shows the measured line integral Â = ln(N0 / max(N, 0.5)) windowed linearly:
// value = (Â - window_min) / (window_max - window_min) · (2^bits - 1), clamped. More attenuation
// is brighter (the wire is bright, air is black).
//
// Timing. The true cardiac phase of a frame comes from a replica of the ECG model (ecgsyn.hpp)
// run with the same settings and seed as a devices.EcgSynthetic of the same run, so the ECG and
// the images beat together: with R_k the last true R-peak at or before t and RR = R_{k+1} - R_k
// the beat's own length, d = t - R_k is scaled to the series' nominal interval, d' = d·nominal/RR,
// and the phase is the last one whose trigger time is <= d' (the rule of cardiac_phase.hpp with
// perfect knowledge). Before the first R-peak the beat before it is assumed one RR earlier.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "core/math/linalg.hpp"
#include "core/phantom/phantom_model.hpp"
#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "nodes/devices/ecgsyn.hpp"

namespace cathflow::devices {

struct XraySimConfig {
  phantom::PhantomOptions phantom;            // the anatomy (phases, oblique, nominal heart rate)
  double mu_body_per_mm = 0.02;               // soft tissue at ~60 keV (water: 0.0206 / mm)
  double blood_contrast_per_mm = 0.003;       // extra attenuation of the blood pools
  double myocardium_contrast_per_mm = 0.001;  // extra attenuation of the myocardium
  double photons_per_pixel = 20000;           // N0: the dose (photons per pixel, no patient)
  bool noise = true;                          // quantum (Poisson) noise
  std::uint64_t noise_seed = 1;
  double window_min = 2.0, window_max = 7.0;  // displayed range of the line integral
  int bits = 16;                              // 8 or 16
  bool catheter = true;
  double catheter_radius_mm = 0.6;
  double catheter_mu_per_mm = 0.4;
  double tip_radius_mm = 1.2;
  double tip_mu_per_mm = 1.5;
  double catheter_period_s = 6.0;  // one sweep of the tip's path

  /// Throws std::invalid_argument naming the field, the expected range and the value found.
  void validate() const;
};

/// What is true about one synthetic frame.
struct XrayTruth {
  int phase = 0;
  int phase_count = 0;
  double cycle_fraction = 0;  // d / RR
  double time_since_r_ms = 0;
  double rr_s = 0;  // the beat's own length
  Vec3 tip;         // catheter tip, anatomy frame (mm)
  std::array<double, 2> tip_px{0, 0};
  double tip_depth = 0;       // homogeneous w of the tip (> 0: in front of the source)
  bool tip_in_image = false;  // projected inside the detector
};

/// The true cardiac phase over time, from a replica of the ECG model.
class TrueCardiacClock {
 public:
  /// `start_s`: run-clock time of the ECG's first sample (devices.EcgSynthetic's start_s).
  TrueCardiacClock(EcgSynConfig ecg, double start_s, std::vector<double> trigger_times_ms,
                   double nominal_interval_ms);
  struct State {
    int phase = 0;
    double cycle_fraction = 0, time_since_r_ms = 0, rr_s = 0;
  };
  /// The phase at run-clock time t (any order; generates the ECG ahead as needed).
  State at(double t_s);
  /// True R-peak times so far (run clock, s).
  std::vector<double> r_times() const;

 private:
  void ensure_beat_after(double t_model_s);
  EcgSynthesizer syn_;
  double start_s_ = 0;
  std::vector<double> trig_;
  double nominal_ms_ = 0;
  std::vector<float> scratch_;
};

/// Pixel-independent quantities of a projection (for the renderer).
struct RayGeometry {
  Vec3 source;           // C, anatomy frame
  Vec3 du, dv, d0;       // D(u, v) = u·du + v·dv + d0
  double mm_per_px = 0;  // lateral mm per pixel at homogeneous depth w = 1 (times w)
  /// Throws std::invalid_argument when the projection's 3x3 part is singular.
  static RayGeometry of(const Projection& p);
};

class XraySimulator {
 public:
  explicit XraySimulator(XraySimConfig config);
  const phantom::HeartModel& heart() const { return heart_; }
  const XraySimConfig& config() const { return cfg_; }

  /// Catheter tip at run-clock time t (anatomy frame, mm): inside the LV blood pool at every
  /// phase, a closed sweep of period `catheter_period_s`.
  Vec3 tip_at(double t_s) const;
  /// The wire's axis from the tip back out of the heart (anatomy frame), ~1 mm steps.
  std::vector<Vec3> wire_at(double t_s) const;

  /// Noise-free line integral of attenuation (dimensionless) along the ray of pixel (u, v).
  /// Without `with_catheter` the wire is left out.
  double line_integral(const Projection& p, int phase, double u, double v, double t_s,
                       bool with_catheter = true) const;
  /// The anatomy's part only: chords (mm) of body, LV blood, LV wall, RV blood, RV wall.
  std::array<double, 5> chords_mm(const RayGeometry& g, int phase, double u, double v) const;

  /// Renders one frame (the projection's width x height) of phase `phase` at time t.
  /// `frame_index` selects the noise realisation (deterministic per seed and index).
  /// The anatomy's line integrals (noise-free, no catheter) are computed once per phase and
  /// projection and kept (up to `kCacheBytes`); a new projection clears them. Thread-safe.
  XrayFrame render(const Projection& p, int phase, double t_s, std::uint64_t frame_index,
                   XrayTruth* truth = nullptr) const;
  static constexpr std::size_t kCacheBytes = 512ull << 20;

 private:
  std::shared_ptr<const std::vector<float>> anatomy_map(const Projection& p, int phase) const;
  XraySimConfig cfg_;
  mutable std::mutex cache_mutex_;
  mutable std::optional<Projection> cached_for_;
  mutable std::vector<std::shared_ptr<const std::vector<float>>> cache_;
  phantom::HeartModel heart_;
  Mat4 to_heart_ = Mat4::identity();
  double body_cx_ = 0, body_cy_ = 0, body_ax_ = 165, body_ay_ = 120;
  double tip_a_ = 0, tip_b_ = 0, tip_c_ = 0, base_ed_ = 0;
};

}  // namespace cathflow::devices
