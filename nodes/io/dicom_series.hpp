// nodes/io/dicom_series.hpp — DICOM cine series: scanning files (DCMTK), assembling frames into
// slices x phases, and loading pixel data into one Volume per phase.
//
// Three layers, so each can be tested (and fuzzed) on its own:
//   1. scan_dicom(path)   — files -> DicomFrame header records (one per 2-D image; enhanced
//                           multi-frame files give one record per frame from their functional
//                           groups), plus counts of skipped non-image objects and unreadable files;
//   2. assemble_series()  — a pure function of the records: groups by SeriesInstanceUID, sorts
//                           slices by n . ImagePositionPatient (n = row x column direction, never
//                           InstanceNumber or file names), groups phases by TriggerTime (or the
//                           per-frame Nominal Cardiac Trigger Delay Time), handles trigger times
//                           counted from the first trigger, and checks geometry with messages that
//                           name files and tags;
//   3. load_volumes()     — reads and decodes the pixels (all transfer syntaxes DCMTK decodes;
//                           JPEG 2000 is refused with a clear error), applies RescaleSlope and
//                           RescaleIntercept, and builds one Volume per phase in LPS mm.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/math/linalg.hpp"
#include "core/types/volume.hpp"

namespace cathflow::io {

/// One 2-D image: a single-frame file, or one frame of an enhanced multi-frame file.
struct DicomFrame {
  std::string file;
  int frame = 0;  // 0-based frame within the file
  int frames_in_file = 1;
  std::string sop_uid, series_uid, study_uid, frame_of_reference_uid;
  std::string modality, manufacturer, series_description, patient_position, transfer_syntax;
  std::string sop_class_uid;
  std::string patient_name, patient_id, study_date, study_description;  // as the DICOM has them
  int series_number = 0;
  bool has_series_number = false;
  int instance_number = 0;
  int rows = 0, cols = 0;
  bool has_position = false, has_orientation = false, has_spacing = false;
  Vec3 ipp;  // ImagePositionPatient (mm, LPS)
  Vec3 row_dir,
      col_dir;  // ImageOrientationPatient: along a row (increasing column), along a column
  double row_spacing = 0;  // PixelSpacing[0]: between rows (mm)
  double col_spacing = 0;  // PixelSpacing[1]: between columns (mm)
  double slice_thickness = 0, spacing_between_slices = 0;
  bool has_trigger = false;
  double trigger_ms = 0;  // TriggerTime (0018,1060) or Nominal Cardiac Trigger Delay Time
  std::string trigger_tag = "TriggerTime (0018,1060)";
  double nominal_interval_ms = 0;
  int cardiac_number_of_images = 0;
  double heart_rate_bpm = 0;
  double acquisition_time_s = -1;    // seconds of the day, -1 = unknown
  int temporal_position = -1;        // TemporalPositionIdentifier / TemporalPositionIndex
  std::vector<int> dimension_index;  // DimensionIndexValues (enhanced)
  double rescale_slope = 1, rescale_intercept = 0;
  bool enhanced = false;
  /// The parsed file kept from the scan (a DcmFileFormat whose pixel data DCMTK loads lazily), so
  /// loading does not parse the file again; null when not kept. Opaque to keep DCMTK out of here.
  std::shared_ptr<void> dataset;
};

struct DicomScanOptions {
  bool strict = false;  // unreadable / corrupt files are errors instead of skipped with a warning
  bool keep_datasets = true;  // keep each file's parsed header for load_volumes (no second parse)
};

struct DicomScan {
  std::vector<DicomFrame> frames;
  std::vector<std::string> files;  // every file examined
  int non_image = 0;               // DICOM objects without image pixels (skipped)
  std::vector<std::string> non_image_files;
  int unreadable = 0;                 // files DCMTK could not parse (skipped or error)
  int not_dicom = 0;                  // files that do not look like DICOM (ignored)
  std::vector<std::string> warnings;  // per-file problems, each naming the file
  std::string input_kind;             // "file", "folder", "DICOMDIR"
};

/// Reads the headers of `input` (a file, a folder searched recursively, or a DICOMDIR).
/// Throws std::runtime_error when the input does not exist, holds no DICOM file, or (strict) a
/// file is corrupt — always naming the path.
DicomScan scan_dicom(const std::filesystem::path& input, const DicomScanOptions& opt = {});

/// Parses one in-memory DICOM file (Part 10 or a raw dataset) into frame records, for fuzzing
/// and tests. Throws std::runtime_error with `name` in the message when it is not DICOM.
std::vector<DicomFrame> parse_dicom_buffer(const void* data, std::size_t size,
                                           const std::string& name, bool* non_image = nullptr);

/// A series laid out as phases x slices.
struct AssembledSeries {
  std::string series_uid, series_description, modality, manufacturer, patient_position;
  std::string study_uid, sop_class_uid, transfer_syntax;
  std::string patient_name, patient_id, study_date, study_description;
  int series_number = 0;
  bool enhanced = false;
  int rows = 0, cols = 0;
  double row_spacing = 0, col_spacing = 0;
  Vec3 row_dir, col_dir, normal;
  std::vector<double> slice_positions;  // n . IPP, ascending
  std::vector<Vec3> slice_ipp;          // IPP of each slice position
  double slice_step_mm = 0;             // mean spacing between slice positions
  double nominal_interval_ms = 0;
  int cardiac_number_of_images = 0;
  double heart_rate_bpm = 0;
  std::vector<double> phase_trigger_ms;  // per phase (mean over its frames)
  std::string phase_source;              // how phases were found (TriggerTime, ...)
  std::vector<std::vector<int>> grid;    // [phase][slice] -> index into frames, -1 = missing
  std::vector<DicomFrame> frames;
  std::vector<std::string> warnings;  // worth knowing; volumes can still be built
  std::vector<std::string> errors;    // volumes of all slices cannot be built

  int phase_count() const { return static_cast<int>(grid.size()); }
  int slice_count() const { return static_cast<int>(slice_positions.size()); }
  /// Number of frames present in each slice / phase.
  std::vector<int> frames_per_slice() const;
  std::vector<int> frames_per_phase() const;
  /// True when every phase has every slice (volumes of all slices can be built).
  bool complete() const;
  /// Geometry of a volume made of the given slices (all when empty).
  VolumeGeometry geometry(const std::vector<int>& slices = {}) const;
};

/// Groups and assembles the frames of a scan (pure: no I/O). Series are ordered by descending
/// frame count (the largest image series first).
std::vector<AssembledSeries> assemble_series(std::vector<DicomFrame> frames);

/// Picks a series: empty selector = the largest; otherwise an exact SeriesInstanceUID, a
/// SeriesNumber, or a case-insensitive substring of SeriesDescription. Throws
/// std::invalid_argument listing the series found when none or several match.
const AssembledSeries& select_series(const std::vector<AssembledSeries>& all,
                                     const std::string& selector);

struct LoadOptions {
  int slice = -1;      // -1: all slices (the series must be complete); k: only slice k (2-D + time)
  bool strict = true;  // pixel-data problems fail the load (false: phase skipped with a warning)
};

/// Decodes the pixels of a series into one Volume per phase (phases ordered by trigger time).
/// Throws std::runtime_error naming file, tag and transfer syntax on any decoding problem, and
/// when the series is incomplete and no single slice was chosen (listing the phase counts).
std::vector<Volume> load_volumes(const AssembledSeries& s, const LoadOptions& opt = {},
                                 std::vector<std::string>* warnings = nullptr);

/// Where a series lies in patient space (LPS mm), from its geometry: the bounding box of its
/// voxel centres, the centre of the volume, and how the slices are ordered (by n . IPP, n = row
/// direction x column direction; whether that runs apex -> base or base -> apex the DICOM does
/// not say). `valid` is false when the series has no usable geometry.
struct SeriesBounds {
  bool valid = false;
  Vec3 min, max, centre;
  Vec3 first_ipp, last_ipp;      // IPP of the first and last slice in that order
  double first_position = 0;     // n . IPP of the first slice (mm)
  double last_position = 0;      // n . IPP of the last slice (mm)
  std::string normal_direction;  // the patient direction n mostly points to, e.g. "+z (superior)"
};
SeriesBounds series_bounds(const AssembledSeries& s);

/// What a caller adds to a series' description (e.g. the suggested LV seed, which needs more
/// than io): text lines, and keys merged into the series' JSON object.
struct SeriesExtra {
  std::vector<std::string> lines;
  std::vector<std::pair<std::string, std::string>> json_fields;  // key -> JSON text
};

/// Human-readable report of a scan (what `cathflow dicom-info` prints) and its JSON form.
/// `extra`, when given, holds one entry per series (in `series` order).
std::string describe_scan(const DicomScan& scan, const std::vector<AssembledSeries>& series,
                          const std::vector<SeriesExtra>& extra = {});
std::string describe_scan_json(const DicomScan& scan, const std::vector<AssembledSeries>& series,
                               const std::vector<SeriesExtra>& extra = {});

}  // namespace cathflow::io
