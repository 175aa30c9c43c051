// nodes/devices/ecgsyn.cpp — the ECGSYN-style synthetic ECG (see ecgsyn.hpp).
//
// Cycle convention: θ runs from 0 (an R wave) to 2π (the next R wave) with the ω of that R-R
// interval, so R-R intervals are exact. The P and Q events of the second half of a cycle belong
// to the coming beat and take its morphology (normal or ectopic); R, S and T of the first half
// take the morphology of the beat that just started. All Gaussians are negligible at θ = π, where
// the switch happens.
#include "nodes/devices/ecgsyn.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace cathflow::devices {

namespace {
constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2 * std::numbers::pi;

struct Event {
  double theta, a, b;
};
// P, Q, R, S, T (McSharry et al. 2003, table 1).
constexpr Event kNormal[5] = {{-kPi / 3, 1.2, 0.25},
                              {-kPi / 12, -5.0, 0.1},
                              {0.0, 30.0, 0.1},
                              {kPi / 12, -7.5, 0.1},
                              {kPi / 2, 0.75, 0.4}};
// A premature ventricular beat: no P wave, wide QRS of larger area, discordant (inverted) T.
constexpr Event kEctopic[5] = {{-kPi / 3, 0.0, 0.25},
                               {-kPi / 8, -3.0, 0.2},
                               {0.0, 9.0, 0.2},
                               {kPi / 7, -5.0, 0.22},
                               {kPi / 2 + 0.2, -0.9, 0.45}};

double wrap(double a) {  // to (-π, π]
  a = std::fmod(a + kPi, kTwoPi);
  if (a < 0) a += kTwoPi;
  return a - kPi;
}

void check(bool ok, const char* name, double v, const char* expected) {
  if (!ok)
    throw std::invalid_argument(std::string("synthetic ECG: ") + name + ": expected " + expected +
                                ", found " + std::to_string(v));
}
}  // namespace

EcgSynthesizer::EcgSynthesizer(EcgSynConfig config) : cfg_(config), rng_(config.seed) {
  check(cfg_.sample_rate_hz >= 50 && cfg_.sample_rate_hz <= 20000, "sample rate",
        cfg_.sample_rate_hz, "50..20000 Hz");
  check(cfg_.heart_rate_bpm >= 20 && cfg_.heart_rate_bpm <= 250, "heart rate", cfg_.heart_rate_bpm,
        "20..250 bpm");
  check(cfg_.hrv_std_s >= 0 && cfg_.hrv_std_s <= 0.3, "HRV standard deviation", cfg_.hrv_std_s,
        "0..0.3 s");
  check(cfg_.lf_hf >= 0 && cfg_.lf_hf <= 20, "LF/HF ratio", cfg_.lf_hf, "0..20");
  check(cfg_.noise_mv >= 0 && cfg_.noise_mv <= 5, "noise", cfg_.noise_mv, "0..5 mV");
  check(cfg_.wander_mv >= 0 && cfg_.wander_mv <= 5, "baseline wander", cfg_.wander_mv, "0..5 mV");
  check(cfg_.wander_hz >= 0 && cfg_.wander_hz <= 2, "wander frequency", cfg_.wander_hz, "0..2 Hz");
  check(cfg_.mains_mv >= 0 && cfg_.mains_mv <= 5, "mains hum", cfg_.mains_mv, "0..5 mV");
  check(cfg_.ectopic_rate >= 0 && cfg_.ectopic_rate <= 0.5, "ectopic rate", cfg_.ectopic_rate,
        "0..0.5");
  check(cfg_.ectopic_prematurity >= 0.05 && cfg_.ectopic_prematurity <= 0.5, "ectopic prematurity",
        cfg_.ectopic_prematurity, "0.05..0.5");
  check(cfg_.r_amplitude_mv > 0 && cfg_.r_amplitude_mv <= 10, "R amplitude", cfg_.r_amplitude_mv,
        "0..10 mV");
  rr_mean_ = 60.0 / cfg_.heart_rate_bpm;
  std::uniform_real_distribution<double> u(0, kTwoPi);
  phase_lf_ = u(rng_);
  phase_hf_ = u(rng_);
  const double var = cfg_.hrv_std_s * cfg_.hrv_std_s;
  sigma_white_ = 0.2 * cfg_.hrv_std_s;
  const double var_s = var - sigma_white_ * sigma_white_;
  sigma_hf_ = std::sqrt(2 * var_s / (1 + cfg_.lf_hf));
  sigma_lf_ = std::sqrt(cfg_.lf_hf) * sigma_hf_;
  substeps_ = std::max(1, static_cast<int>(std::ceil(1000.0 / cfg_.sample_rate_hz)));
  h_ = 1.0 / (cfg_.sample_rate_hz * substeps_);
  // A normal R wave is a_R b_R² high in model units (z ≈ Σ a b² exp(-Δθ²/2b²)).
  const double bscale = std::sqrt(cfg_.heart_rate_bpm / 60.0);
  const double br = kNormal[2].b * bscale;
  scale_ = cfg_.r_amplitude_mv / (kNormal[2].a * br * br);
  // Start 60 % into a cycle, so the first R wave comes after 0.4 RR.
  theta_ = 0.6 * kTwoPi;
  start_beat();
  z_ = 0;
  std::uint64_t size = 1;
  while (size < static_cast<std::uint64_t>(0.25 * cfg_.sample_rate_hz) + 8) size <<= 1;
  clean_.assign(size, 0.f);
  clean_mask_ = size - 1;
}

void EcgSynthesizer::finalize_beats() {
  // Called after sample `produced_` was stored.
  const double fs = cfg_.sample_rate_hz;
  const auto half = static_cast<std::int64_t>(std::ceil(0.05 * fs));
  const auto now = static_cast<std::int64_t>(produced_);
  while (!pending_.empty()) {
    SynBeat b = pending_.front();
    const auto c = static_cast<std::int64_t>(std::llround(b.theta_time_s * fs));
    if (c + half > now) break;
    pending_.erase(pending_.begin());
    std::int64_t lo =
        std::max<std::int64_t>({c - half, 0, now - static_cast<std::int64_t>(clean_mask_)});
    std::int64_t best = lo;
    for (std::int64_t i = lo; i <= c + half; ++i)
      if (clean_[i & clean_mask_] > clean_[best & clean_mask_]) best = i;
    double pos = static_cast<double>(best);
    if (best > lo && best < c + half) {
      const double ym = clean_[(best - 1) & clean_mask_], y0 = clean_[best & clean_mask_],
                   yp = clean_[(best + 1) & clean_mask_];
      const double den = ym - 2 * y0 + yp;
      if (den < 0) pos += 0.5 * (ym - yp) / den;
    }
    b.r_time_s = pos / fs;
    beats_.push_back(b);
  }
}

void EcgSynthesizer::start_beat() {
  // The R-R interval that starts now; decides whether the beat at its end is ectopic.
  double rr;
  if (next_compensatory_) {
    rr = rr_mean_ * (1 + cfg_.ectopic_prematurity);
    next_compensatory_ = false;
    beat_ectopic_ = false;
  } else {
    rr = rr_mean_ + sigma_lf_ * std::sin(kTwoPi * 0.1 * t_ + phase_lf_) +
         sigma_hf_ * std::sin(kTwoPi * 0.25 * t_ + phase_hf_) + sigma_white_ * normal_(rng_);
    rr = std::clamp(rr, 0.25, 3.0);
    std::uniform_real_distribution<double> u(0, 1);
    const bool ectopic = cfg_.ectopic_rate > 0 && u(rng_) < cfg_.ectopic_rate;
    beat_ectopic_ = ectopic;
    if (ectopic) {
      rr = rr_mean_ * (1 - cfg_.ectopic_prematurity);
      next_compensatory_ = true;
    }
  }
  omega_ = kTwoPi / rr;
}

double EcgSynthesizer::dz(double theta, double z, double t) const {
  const double bscale = std::sqrt(cfg_.heart_rate_bpm / 60.0);
  // First half of the cycle: the beat that just started (its R, S, T); second half: the coming
  // one (its P, Q and the rising edge of its R).
  const bool first_half = theta < kPi;
  const bool ectopic = first_half ? last_beat_ectopic_ : beat_ectopic_;
  const Event* ev = ectopic ? kEctopic : kNormal;
  double s = 0;
  for (int i = 0; i < 5; ++i) {
    double th = ev[i].theta;
    if (i == 0 || i == 4) th *= bscale;  // P and T move with the rate (QT ~ sqrt(RR))
    const double b = ev[i].b * bscale;
    const double d = wrap(theta - th);
    s += ev[i].a * d * omega_ * std::exp(-d * d / (2 * b * b));
  }
  const double z0 = cfg_.wander_mv / scale_ * std::sin(kTwoPi * cfg_.wander_hz * t);
  return -s - (z - z0);
}

void EcgSynthesizer::generate(std::size_t count, std::vector<float>& out) {
  out.reserve(out.size() + count);
  const double dt = 1.0 / cfg_.sample_rate_hz;
  for (std::size_t k = 0; k < count; ++k) {
    // The sample at t = produced * dt, then the model advances to the next sample time.
    const double ts = static_cast<double>(produced_) * dt;
    double v = z_ * scale_ + cfg_.noise_mv * normal_(rng_);
    if (cfg_.mains_mv > 0) v += cfg_.mains_mv * std::sin(kTwoPi * cfg_.mains_hz * ts);
    out.push_back(static_cast<float>(v));
    clean_[produced_ & clean_mask_] = static_cast<float>(z_ * scale_);
    finalize_beats();
    for (int sub = 0; sub < substeps_; ++sub) {
      // RK4 on z; θ advances linearly (ω is constant within an R-R interval).
      const double th = theta_;
      const double k1 = dz(th, z_, t_);
      const double k2 = dz(th + omega_ * h_ / 2, z_ + h_ / 2 * k1, t_ + h_ / 2);
      const double k3 = dz(th + omega_ * h_ / 2, z_ + h_ / 2 * k2, t_ + h_ / 2);
      const double k4 = dz(th + omega_ * h_, z_ + h_ * k3, t_ + h_);
      z_ += h_ / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
      const double next = theta_ + omega_ * h_;
      if (next >= kTwoPi) {
        // The R wave: θ crosses 2π (exact time, ω constant in the step).
        const double t_cross = t_ + (kTwoPi - theta_) / omega_;
        pending_.push_back({t_cross, t_cross, beat_ectopic_});
        last_beat_ectopic_ = beat_ectopic_;
        theta_ = next - kTwoPi;
        t_ += h_;
        start_beat();
      } else {
        theta_ = next;
        t_ += h_;
      }
    }
    ++produced_;
  }
}

}  // namespace cathflow::devices
