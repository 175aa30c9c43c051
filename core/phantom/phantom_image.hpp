// cathflow/core/phantom/phantom_image.hpp — rasterises the analytic heart (phantom_model.hpp) into
// MR-like image volumes: partial-volume anti-aliasing (voxels that straddle a tissue boundary are
// supersampled), tissue contrast (`enhanced`: bright blood pool; `unenhanced`: SSFP-like weaker
// blood/myocardium contrast with a smooth coil-sensitivity inhomogeneity), and Rician noise at the
// set SNR. Values are rounded to the integers a 12-bit DICOM image stores, so a Volume rendered
// here equals the one read back from the phantom's DICOM files. Deterministic for a seed: each
// phase has its own random stream, so phases can be rendered in any order or in parallel.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <vector>

#include "core/phantom/phantom_model.hpp"
#include "core/types/volume.hpp"

namespace cathflow::phantom {

/// Mean signal of each tissue before inhomogeneity and noise, for the options' contrast.
struct TissueSignals {
  double air = 0, body = 0, lv_blood = 0, lv_wall = 0, rv_blood = 0, rv_wall = 0;
  double of(Tissue t) const;
};
TissueSignals tissue_signals(const std::string& contrast);

/// Noise-free, inhomogeneity-free fraction of LV blood in each voxel (0..1), from the same
/// supersampling as render_phase; its sum times the voxel volume approximates the LV volume.
std::vector<float> lv_blood_fraction(const HeartModel& model, int phase);

/// The smooth multiplicative intensity inhomogeneity at a patient point (1 = none).
double inhomogeneity(const PhantomOptions& o, const Vec3& p);

/// The LV cavity truth of one phase's images: 1 where the voxel is at least half LV cavity (the
/// cavity as HeartModel::in_lv_cavity defines it, papillary muscles included), from the same
/// supersampling as the image. `image`: the voxel truth of the image as written (each slice at its
/// own state and in-plane shift); `corrected`: the same with every slice shift removed.
struct CavityMasks {
  std::vector<std::uint8_t> image, corrected;
};

/// Renders one phase: geometry from the model, CineInfo filled (phase, trigger time, RR interval,
/// number of images, heart rate, HFS, modality MR, manufacturer "cathflow", a series UID).
/// With `masks` (realistic phantoms), also fills the phase's cavity masks.
Volume render_phase(const HeartModel& model, int phase, CavityMasks* masks = nullptr);

/// The cavity masks of a phase without the image (any phantom; the simple one has no shifts, so
/// both masks are equal).
CavityMasks lv_cavity_masks(const HeartModel& model, int phase);

/// Run-length code of a mask for truth.json: per slice a flat array [start, length, start,
/// length, ...] of the runs of 1s, start = j * nx + i within the slice (x fastest).
nlohmann::ordered_json mask_to_rle(const std::vector<std::uint8_t>& mask, const VolumeGeometry& g);
/// Inverse of mask_to_rle; throws std::invalid_argument naming what is wrong.
std::vector<std::uint8_t> mask_from_rle(const nlohmann::ordered_json& rle, const VolumeGeometry& g);

/// Largest value render_phase produces (the 12-bit DICOM range).
inline constexpr int kPhantomMaxValue = 4095;

/// A DICOM UID (2.25.<decimal of a 128-bit hash>) derived deterministically from the options
/// and `what` (e.g. "series", "study", "sop/3/7").
std::string phantom_uid(const PhantomOptions& o, const std::string& what);

}  // namespace cathflow::phantom
