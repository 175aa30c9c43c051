// nodes/io/phantom_dicom.hpp — writes the phantom (core/phantom) as a real DICOM MR cine series
// through DCMTK: one file per phase and slice (MR Image Storage, explicit VR little endian, 12-bit
// unsigned), with full geometry (IPP, IOP, PixelSpacing, SliceThickness, SpacingBetweenSlices),
// cardiac timing (TriggerTime, NominalInterval, CardiacNumberOfImages, HeartRate) and
// PatientPosition HFS; plus truth.json. Both writes are atomic: the DICOM folder is built under a
// temporary name beside the target and renamed into place, truth.json is written to a temporary
// file and renamed; a failure leaves no half-written output.
#pragma once

#include <filesystem>
#include <functional>
#include <string>

#include "core/graph/node.hpp"
#include "core/phantom/phantom_image.hpp"
#include "core/phantom/phantom_model.hpp"
#include "core/types/volume.hpp"

namespace cathflow::io {

struct PhantomWriteResult {
  int files = 0;
  std::filesystem::path dicom_dir;
  std::filesystem::path truth_file;
};

/// Writes one phase volume's slices as DICOM files into `dir` (which must exist).
/// `transfer_syntax_uid` empty = explicit VR little endian; RLE, JPEG lossless and JPEG-LS
/// lossless UIDs are also accepted (the codecs are registered on first use). Returns files written.
int write_phase_dicom(const phantom::HeartModel& model, const Volume& v, int phase,
                      const std::filesystem::path& dir,
                      const std::string& transfer_syntax_uid = {});

/// Renders every phase and writes `out/dicom/` and `out/truth.json`. `progress` (optional) gets
/// the fraction done. Throws std::runtime_error naming the path on I/O failure.
PhantomWriteResult write_phantom(const phantom::HeartModel& model, const std::filesystem::path& out,
                                 const std::function<void(double)>& progress = {});

/// Atomically writes model.truth() (pretty JSON) to `file`. For a realistic phantom (not
/// is_simple()) it adds `lv_cavity_masks` (per phase, RLE of the image-frame and corrected-frame
/// cavity masks; see phantom::mask_to_rle) and `lv_cavity_mask_ml` per phase; `masks` (one per
/// phase) are used when given, else computed.
void write_truth_file(const phantom::HeartModel& model, const std::filesystem::path& file,
                      const std::vector<phantom::CavityMasks>* masks = nullptr);

/// Writes an 8-bit greyscale PNG (rows top to bottom, `pixels` w*h bytes), atomically; for the
/// phantom's documentation figures. Throws std::runtime_error naming the file on failure.
void write_gray_png(const std::filesystem::path& file, int w, int h,
                    const std::vector<std::uint8_t>& pixels);

/// The realism params shared by io.Phantom and io.CineMri: `realism` (simple | patient) and one
/// param per feature whose default "preset" / -1 takes the realism preset's value.
NodeDecl add_realism_params(NodeDecl d);
/// Reads those params into o (apply_preset(realism), then each explicit override).
void read_realism_params(const Params& p, phantom::PhantomOptions& o);

}  // namespace cathflow::io
