// core/phantom/phantom_sections.hpp — exact sections of the phantom's LV blood pool as a
// ContourStack: the ground-truth input of the serial-section tests and bench/serial_sections.
#pragma once

#include <cmath>

#include "core/phantom/phantom_model.hpp"
#include "core/types/contour.hpp"

namespace cathflow::phantom {

/// The phantom's LV blood pool at `phase` cut by `slices` short-axis planes spread evenly from
/// apex to base (the slab centres of a stack planned to cover the LV), n points per section.
inline ContourStack lv_sections_even(const HeartModel& m, int phase, int slices, int n = 96) {
  const PhaseShape& s = m.shape(phase);
  const double apex = s.lv_blood.centre.z - s.lv_blood.semi_axes.z, len = s.base_z - apex;
  ContourStack st;
  st.phase_index = phase;
  st.phase_count = m.phase_count();
  const Vec3 nz = normalized(m.to_patient({0, 0, 1}) - m.to_patient({0, 0, 0}));
  for (int k = 0; k < slices; ++k) {
    const double zh = apex + (k + 0.5) * len / slices;
    const double w = (zh - s.lv_blood.centre.z) / s.lv_blood.semi_axes.z;
    const double f = std::sqrt(1 - w * w);
    ContourSlice sl;
    sl.slice_index = k;
    sl.origin = m.to_patient({s.lv_blood.centre.x, s.lv_blood.centre.y, zh});
    sl.normal = nz;
    Contour ct;
    ct.label = "lv_endo";
    for (int i = 0; i < n; ++i) {
      const double t = 2 * M_PI * i / n;
      ct.samples.push_back(
          m.to_patient({s.lv_blood.centre.x + s.lv_blood.semi_axes.x * f * std::cos(t),
                        s.lv_blood.centre.y + s.lv_blood.semi_axes.y * f * std::sin(t), zh}));
    }
    sl.contours.push_back(std::move(ct));
    st.slices.push_back(std::move(sl));
  }
  return st;
}

}  // namespace cathflow::phantom
