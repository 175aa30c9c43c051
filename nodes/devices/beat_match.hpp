// nodes/devices/beat_match.hpp — beat-by-beat comparison of detected R-peaks with reference
// annotations (the usual QRS-detector evaluation, in the spirit of ANSI/AAMI EC57 and WFDB's
// bxb): each reference beat matches at most one detection within a tolerance window; the result
// gives sensitivity (TP / (TP + FN)) and positive predictivity (TP / (TP + FP)).
#pragma once

#include <cstdint>
#include <cstdlib>
#include <vector>

namespace cathflow::devices {

struct BeatMatch {
  std::size_t true_positives = 0, false_negatives = 0, false_positives = 0;
  std::vector<std::int64_t> offsets;  // detection - reference, in samples, per match
  double sensitivity() const {
    const auto d = true_positives + false_negatives;
    return d ? static_cast<double>(true_positives) / static_cast<double>(d) : 0.0;
  }
  double positive_predictivity() const {
    const auto d = true_positives + false_positives;
    return d ? static_cast<double>(true_positives) / static_cast<double>(d) : 0.0;
  }
};

/// Both lists ascending (sample numbers). Matching is greedy in time order: a reference beat
/// takes the nearest unmatched detection within `tolerance` samples.
inline BeatMatch match_beats(const std::vector<std::int64_t>& reference,
                             const std::vector<std::int64_t>& detected, std::int64_t tolerance) {
  BeatMatch m;
  std::vector<bool> used(detected.size(), false);
  std::size_t j0 = 0;
  for (std::int64_t r : reference) {
    while (j0 < detected.size() && detected[j0] < r - tolerance) ++j0;
    std::size_t best = detected.size();
    std::int64_t best_d = tolerance + 1;
    for (std::size_t j = j0; j < detected.size() && detected[j] <= r + tolerance; ++j) {
      if (used[j]) continue;
      const std::int64_t d = std::llabs(detected[j] - r);
      if (d < best_d) {
        best_d = d;
        best = j;
      }
    }
    if (best < detected.size()) {
      used[best] = true;
      ++m.true_positives;
      m.offsets.push_back(detected[best] - r);
    } else {
      ++m.false_negatives;
    }
  }
  for (bool u : used)
    if (!u) ++m.false_positives;
  return m;
}

}  // namespace cathflow::devices
