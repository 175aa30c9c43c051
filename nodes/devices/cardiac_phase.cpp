// nodes/devices/cardiac_phase.cpp — the cardiac phase rule (see cardiac_phase.hpp).
#include "nodes/devices/cardiac_phase.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/sys/format.hpp"

namespace cathflow::devices {

void CardiacPhaseEstimator::set_series(std::vector<double> trigger_times_ms,
                                       double nominal_interval_ms) {
  if (trigger_times_ms.empty())
    throw std::invalid_argument("mesh series: trigger times: expected one per phase, found none");
  for (std::size_t i = 1; i < trigger_times_ms.size(); ++i)
    if (!(trigger_times_ms[i] > trigger_times_ms[i - 1]))
      throw std::invalid_argument("mesh series: trigger times: expected ascending times, found " +
                                  num(trigger_times_ms[i - 1]) + " then " +
                                  num(trigger_times_ms[i]) + " ms");
  if (!(nominal_interval_ms >= 0) || !std::isfinite(nominal_interval_ms))
    throw std::invalid_argument("mesh series: nominal interval: expected >= 0 ms, found " +
                                std::to_string(nominal_interval_ms));
  triggers_ = std::move(trigger_times_ms);
  nominal_ms_ = nominal_interval_ms;
}

double CardiacPhaseEstimator::rr_estimate_s() const {
  if (rr_.size() >= 2) {
    std::vector<double> v(rr_.begin(), rr_.end());
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    if (v.size() % 2 == 1) return v[v.size() / 2];
    const double hi = v[v.size() / 2];
    const double lo = *std::max_element(v.begin(), v.begin() + v.size() / 2);
    return 0.5 * (lo + hi);
  }
  if (rr_.size() == 1) return rr_.front();
  if (rr_hint_s_ > 0) return rr_hint_s_;
  return nominal_ms_ > 0 ? nominal_ms_ / 1000.0 : 0.0;
}

void CardiacPhaseEstimator::add_rpeak(std::int64_t time_ns, double rr_hint_s) {
  if (!peaks_.empty() && time_ns <= peaks_.back()) return;  // a repeat, or out of order
  if (rr_hint_s > 0) rr_hint_s_ = rr_hint_s;
  if (!peaks_.empty()) {
    const double rr = static_cast<double>(time_ns - peaks_.back()) * 1e-9;
    bool ok;
    if (rr_.size() < 2) {
      ok = rr >= 0.25 && rr <= 2.5;
      // Two disagreeing first intervals: keep the more recent one.
      if (ok && rr_.size() == 1 && (rr < 0.7 * rr_[0] || rr > 1.4 * rr_[0])) rr_.clear();
    } else {
      const double m = rr_estimate_s();
      ok = rr >= 0.7 * m && rr <= 1.4 * m;
    }
    if (ok) {
      rr_.push_back(rr);
      if (rr_.size() > 8) rr_.pop_front();
    }
  }
  peaks_.push_back(time_ns);
  if (peaks_.size() > 64) peaks_.pop_front();
}

CardiacPhase CardiacPhaseEstimator::phase_at(std::int64_t t_ns) const {
  CardiacPhase out;
  out.phase_count = static_cast<int>(triggers_.size());
  out.frame_time_ns = t_ns;
  const int n = out.phase_count;
  auto fallback = [&] {
    out.stale = true;
    out.phase_index = n > 0 ? std::clamp(cfg_.fallback_phase, 0, n - 1) : 0;
    out.cycle_fraction = 0;
    out.time_since_r_ms = 0;
    return out;
  };
  if (n == 0) return fallback();
  // The last R-peak at or before t.
  auto it = std::upper_bound(peaks_.begin(), peaks_.end(), t_ns);
  if (it == peaks_.begin()) return fallback();
  const std::int64_t r = *std::prev(it);
  double d = static_cast<double>(t_ns - r) * 1e-9;
  if (d > cfg_.timeout_s) return fallback();
  const double rr = rr_estimate_s();
  if (rr > 0 && d >= rr) d = std::fmod(d, rr);  // predicted beats since the last detected one
  const double scaled_ms =
      (nominal_ms_ > 0 && rr > 0) ? d * 1000.0 * nominal_ms_ / (rr * 1000.0) : d * 1000.0;
  int idx;
  if (scaled_ms < triggers_.front()) {
    idx = n - 1;
  } else {
    idx = static_cast<int>(std::upper_bound(triggers_.begin(), triggers_.end(), scaled_ms) -
                           triggers_.begin()) -
          1;
  }
  out.phase_index = idx;
  out.time_since_r_ms = d * 1000.0;
  out.cycle_fraction = rr > 0 ? std::clamp(d / rr, 0.0, 1.0) : 0.0;
  out.stale = false;
  return out;
}

}  // namespace cathflow::devices
