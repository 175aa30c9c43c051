// nodes/devices/qrs_detector.cpp — the streaming Pan–Tompkins-style detector (see
// qrs_detector.hpp for the algorithm and its rules).
#include "nodes/devices/qrs_detector.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <stdexcept>
#include <string>

namespace cathflow::devices {

Biquad Biquad::butter_lowpass(double fc, double fs) {
  const double w0 = 2 * std::numbers::pi * fc / fs;
  const double c = std::cos(w0), alpha = std::sin(w0) / (2 * std::numbers::sqrt2 / 2);
  const double a0 = 1 + alpha;
  Biquad q;
  q.b0 = (1 - c) / 2 / a0;
  q.b1 = (1 - c) / a0;
  q.b2 = (1 - c) / 2 / a0;
  q.a1 = -2 * c / a0;
  q.a2 = (1 - alpha) / a0;
  return q;
}

Biquad Biquad::butter_highpass(double fc, double fs) {
  const double w0 = 2 * std::numbers::pi * fc / fs;
  const double c = std::cos(w0), alpha = std::sin(w0) / (2 * std::numbers::sqrt2 / 2);
  const double a0 = 1 + alpha;
  Biquad q;
  q.b0 = (1 + c) / 2 / a0;
  q.b1 = -(1 + c) / a0;
  q.b2 = (1 + c) / 2 / a0;
  q.a1 = -2 * c / a0;
  q.a2 = (1 - alpha) / a0;
  return q;
}

QrsDetector::QrsDetector(QrsDetectorConfig config) : cfg_(config), fs_(config.sample_rate_hz) {
  if (!(fs_ >= 50 && fs_ <= 20000))
    throw std::invalid_argument("QRS detector: sample rate: expected 50..20000 Hz, found " +
                                std::to_string(fs_));
  if (!(cfg_.band_low_hz > 0 && cfg_.band_low_hz < cfg_.band_high_hz &&
        cfg_.band_high_hz < fs_ / 2))
    throw std::invalid_argument("QRS detector: band: expected 0 < low < high < fs/2, found " +
                                std::to_string(cfg_.band_low_hz) + ".." +
                                std::to_string(cfg_.band_high_hz) + " Hz");
  if (!(cfg_.learning_s > 0)) throw std::invalid_argument("QRS detector: learning_s must be > 0");
  hp_ = Biquad::butter_highpass(cfg_.band_low_hz, fs_);
  lp_ = Biquad::butter_lowpass(cfg_.band_high_hz, fs_);
  dk_ = std::max(1, static_cast<int>(std::lround(fs_ / 200.0)));
  win_ = std::max(1, static_cast<int>(std::lround(cfg_.mwi_window_s * fs_)));
  bp_hist_small_.assign(4 * dk_ + 1, 0.0);
  sq_ring_.assign(win_, 0.0);
  std::uint64_t size = 1;
  while (size < static_cast<std::uint64_t>(2.0 * fs_) + 64) size <<= 1;
  mask_ = size - 1;
  raw_.assign(size, 0.f);
  bp_.assign(size, 0.f);
  dabs_.assign(size, 0.f);
  learning_samples_ = static_cast<std::uint64_t>(std::ceil(cfg_.learning_s * fs_));
  refractory_ = static_cast<std::uint64_t>(std::lround(cfg_.refractory_s * fs_));
  t_window_ = static_cast<std::uint64_t>(std::lround(cfg_.t_wave_window_s * fs_));
  timeout_ = static_cast<std::uint64_t>(std::lround(cfg_.peak_timeout_s * fs_));
}

void QrsDetector::push(std::span<const float> samples, std::vector<QrsDetection>& out) {
  for (float x : samples) step(std::isfinite(x) ? x : (n_ ? raw_[(n_ - 1) & mask_] : 0.f), out);
}

void QrsDetector::step(double x, std::vector<QrsDetection>& out) {
  const std::uint64_t n = n_;
  // The filters start from the first sample's level, so a DC offset causes no start transient.
  if (n == start_) offset_ = x;
  const double bp = lp_.step(hp_.step(x - offset_));
  // Five-point derivative on samples dk_ apart: (2x[n] + x[n-k] - x[n-3k] - 2x[n-4k]) / 8.
  const std::size_t hs = bp_hist_small_.size();
  bp_hist_small_[n % hs] = bp;
  auto back = [&](int k) {
    return n >= start_ + static_cast<std::uint64_t>(k) ? bp_hist_small_[(n - k) % hs] : 0.0;
  };
  const double d = (2 * bp + back(dk_) - back(3 * dk_) - 2 * back(4 * dk_)) / 8.0;
  const double sq = d * d;
  double& slot = sq_ring_[n % win_];
  mwi_sum_ += sq - slot;
  slot = sq;
  if (n % 4096 == 0) mwi_sum_ = std::accumulate(sq_ring_.begin(), sq_ring_.end(), 0.0);
  const double mwi = std::max(0.0, mwi_sum_ / win_);
  raw_[n & mask_] = static_cast<float>(x);
  bp_[n & mask_] = static_cast<float>(bp);
  dabs_[n & mask_] = static_cast<float>(std::abs(d));
  ++n_;

  if (learning_) {
    learn_max_ = std::max(learn_max_, mwi);
    learn_sum_ += mwi;
  }

  // Peak finder: a candidate starts when the integrated signal rises; it is declared once the
  // signal falls below half its maximum or `peak_timeout_s` after the maximum.
  if (mwi > mwi_prev_) {
    if (!rising_) {
      rising_ = true;
      cand_max_ = 0;
    }
    if (mwi > cand_max_) {
      cand_max_ = mwi;
      cand_idx_ = n;
    }
  }
  if (rising_ && cand_max_ > 0 && (mwi < cand_max_ / 2 || n - cand_idx_ >= timeout_)) {
    const Peak p = make_peak(cand_idx_, cand_max_);
    rising_ = false;
    cand_max_ = 0;
    if (learning_)
      learn_peaks_.push_back(p);
    else
      classify(p, out);
  }
  mwi_prev_ = mwi;

  if (learning_ && n_ >= learning_samples_) end_learning(out);
  if (!learning_) check_search_back(out);
}

double QrsDetector::slope_at(std::uint64_t peak) const {
  const std::uint64_t lo =
      std::max(peak >= static_cast<std::uint64_t>(win_) ? peak - win_ : 0, start_);
  double m = 0;
  for (std::uint64_t i = lo; i <= peak && i < n_; ++i) m = std::max(m, hist(dabs_, i));
  return m;
}

QrsDetector::Peak QrsDetector::make_peak(std::uint64_t index, double value) const {
  Peak p{index, value, slope_at(index), 0, 0};
  p.fid = fiducial(index, p.fid_pos);
  return p;
}

std::uint64_t QrsDetector::fiducial(std::uint64_t peak, double& position) const {
  // The QRS lies in the integration window ending at the peak (plus the derivative's delay).
  const auto span = static_cast<std::uint64_t>(win_ + 2 * dk_);
  const std::uint64_t oldest = std::max(n_ > mask_ ? n_ - mask_ : 0, start_);
  std::uint64_t lo = peak >= span ? peak - span : 0;
  lo = std::max(lo, oldest);
  std::uint64_t best = peak;
  double best_v = -1;
  for (std::uint64_t i = lo; i <= peak; ++i) {
    const double v = std::abs(hist(bp_, i));
    if (v > best_v) {
      best_v = v;
      best = i;
    }
  }
  // The dominant deflection of the raw signal within ±60 ms, against the mean over ±100 ms.
  const auto r = static_cast<std::uint64_t>(std::lround(0.06 * fs_));
  const auto rw = static_cast<std::uint64_t>(std::lround(0.10 * fs_));
  const std::uint64_t last = n_ - 1;
  auto clamp_lo = [&](std::uint64_t c, std::uint64_t d) {
    return std::max(c >= d ? c - d : 0, oldest);
  };
  double mean = 0;
  {
    const std::uint64_t a = clamp_lo(best, rw), b = std::min(best + rw, last);
    for (std::uint64_t i = a; i <= b; ++i) mean += hist(raw_, i);
    mean /= static_cast<double>(b - a + 1);
  }
  const std::uint64_t a = clamp_lo(best, r), b = std::min(best + r, last);
  std::uint64_t fid = best;
  double fv = -1;
  for (std::uint64_t i = a; i <= b; ++i) {
    const double v = std::abs(hist(raw_, i) - mean);
    if (v > fv) {
      fv = v;
      fid = i;
    }
  }
  // Sub-sample position: least-squares parabola through ±m samples (about ±4 ms), centred on
  // the extreme sample and then once more on the vertex (near the top a noisy extreme may be a
  // few samples off the true one).
  const int m = std::max(1, static_cast<int>(std::lround(0.004 * fs_)));
  position = static_cast<double>(fid);
  std::uint64_t centre = fid;
  for (int iter = 0; iter < 2; ++iter) {
    if (centre < oldest + m || centre + m > last) break;
    double s0 = 0, s2 = 0, s4 = 0, t0 = 0, t1 = 0, t2 = 0;
    for (int k = -m; k <= m; ++k) {
      const double y = hist(raw_, centre + k), xk = k;
      s0 += 1;
      s2 += xk * xk;
      s4 += xk * xk * xk * xk;
      t0 += y;
      t1 += xk * y;
      t2 += xk * xk * y;
    }
    // Symmetric abscissae: the odd sums vanish, b = t1 / s2, c from the 2x2 system in (a, c).
    const double bcoef = t1 / s2;
    const double det = s0 * s4 - s2 * s2;
    if (det == 0) break;
    const double ccoef = (s0 * t2 - s2 * t0) / det;
    if (ccoef == 0) break;
    const double off = -bcoef / (2 * ccoef);
    if (!(std::abs(off) <= m)) break;
    position = static_cast<double>(centre) + off;
    const auto next = static_cast<std::uint64_t>(std::llround(position));
    if (next == centre) break;
    centre = next;
  }
  return fid;
}

void QrsDetector::update_thresholds() {
  thr1_ = npki_ + 0.25 * (spki_ - npki_);
  thr2_ = 0.5 * thr1_;
}

void QrsDetector::end_learning(std::vector<QrsDetection>& out) {
  learning_ = false;
  const double mean = n_ ? learn_sum_ / static_cast<double>(n_) : 0;
  spki_ = learn_max_ / 3.0;
  npki_ = mean / 2.0;
  update_thresholds();
  auto peaks = std::move(learn_peaks_);
  learn_peaks_.clear();
  for (const Peak& p : peaks) classify(p, out);
}

void QrsDetector::finish(std::vector<QrsDetection>& out) {
  if (learning_) end_learning(out);
  // A candidate still rising at the very end of the stream is declared now.
  if (rising_ && cand_max_ > 0 && n_ > 0) {
    const Peak p = make_peak(cand_idx_, cand_max_);
    rising_ = false;
    classify(p, out);
  }
}

void QrsDetector::resume_after_gap(std::uint64_t missing) {
  if (learning_) throw std::logic_error("QRS detector: resume_after_gap during the learning phase");
  n_ += missing;
  start_ = n_;
  hp_ = Biquad::butter_highpass(cfg_.band_low_hz, fs_);
  lp_ = Biquad::butter_lowpass(cfg_.band_high_hz, fs_);
  std::fill(bp_hist_small_.begin(), bp_hist_small_.end(), 0.0);
  std::fill(sq_ring_.begin(), sq_ring_.end(), 0.0);
  mwi_sum_ = 0;
  mwi_prev_ = 0;
  rising_ = false;
  cand_max_ = 0;
  // The last QRS before the gap no longer bounds refractory, T-wave or search-back decisions,
  // and no interval is measured across the gap; the levels and RR averages stay.
  have_qrs_ = false;
  last_truncated_ = false;
  noise_since_qrs_.clear();
}

void QrsDetector::classify(const Peak& p, std::vector<QrsDetection>& out) {
  if (have_qrs_ && p.index < last_qrs_ + refractory_) return;  // refractory: ignore
  if (p.value > thr1_) {
    const bool t_wave = have_qrs_ && p.index < last_qrs_ + t_window_ && p.slope < 0.5 * last_slope_;
    if (!t_wave) {
      spki_ = 0.125 * p.value + 0.875 * spki_;
      update_thresholds();
      accept(p, false, out);
      return;
    }
  }
  npki_ = 0.125 * p.value + 0.875 * npki_;
  update_thresholds();
  if (have_qrs_) noise_since_qrs_.push_back(p);
}

void QrsDetector::accept(const Peak& p, bool search_back, std::vector<QrsDetection>& out) {
  if (have_qrs_ && !last_truncated_) {
    const double rr = static_cast<double>(p.index - last_qrs_) / fs_;
    rr1_.push_back(rr);
    if (rr1_.size() > 8) rr1_.pop_front();
    const double avg2 =
        rr2_.empty() ? 0 : std::accumulate(rr2_.begin(), rr2_.end(), 0.0) / rr2_.size();
    if (rr2_.empty() || (rr >= 0.92 * avg2 && rr <= 1.16 * avg2)) {
      rr2_.push_back(rr);
      if (rr2_.size() > 8) rr2_.pop_front();
      rr2_misses_ = 0;
    } else if (++rr2_misses_ >= 8) {
      // The rhythm changed: start the regular average again from the recent intervals.
      rr2_.assign(rr1_.begin(), rr1_.end());
      rr2_misses_ = 0;
    }
  }
  have_qrs_ = true;
  last_truncated_ = p.fid == start_;
  last_qrs_ = p.index;
  last_slope_ = p.slope;
  // Search-back candidates after this QRS (beyond its refractory period) stay candidates.
  std::erase_if(noise_since_qrs_, [&](const Peak& q) { return q.index < p.index + refractory_; });
  // A QRS cut by the start of the stream or of a stretch after a gap (its extreme is the very
  // first sample) has its R wave before it: it sets the detector's state but is not reported.
  if (p.fid == start_) return;
  QrsDetection d;
  d.sample = p.fid;
  d.position = p.fid_pos;
  d.decision_sample = n_ ? n_ - 1 : 0;
  d.search_back = search_back;
  d.rr_s = rr1_.empty() ? 0 : std::accumulate(rr1_.begin(), rr1_.end(), 0.0) / rr1_.size();
  out.push_back(d);
}

void QrsDetector::check_search_back(std::vector<QrsDetection>& out) {
  if (!have_qrs_ || rr2_.size() < 2 || noise_since_qrs_.empty()) return;
  const double avg2 = std::accumulate(rr2_.begin(), rr2_.end(), 0.0) / rr2_.size();
  const auto limit = static_cast<std::uint64_t>(cfg_.searchback_factor * avg2 * fs_);
  if (n_ - 1 < last_qrs_ + limit) return;
  const Peak* best = nullptr;
  for (const Peak& q : noise_since_qrs_) {
    if (q.value <= thr2_) continue;
    if (q.index < last_qrs_ + t_window_ && q.slope < 0.5 * last_slope_) continue;  // T wave
    if (!best || q.value > best->value) best = &q;
  }
  if (!best) {
    // Nothing qualifies: forget the candidates so that the check is not repeated every sample.
    noise_since_qrs_.clear();
    return;
  }
  const Peak chosen = *best;
  spki_ = 0.25 * chosen.value + 0.75 * spki_;
  update_thresholds();
  accept(chosen, true, out);
}

}  // namespace cathflow::devices
