// nodes/registration/calibration.hpp — calibration files of the X-ray/MR suite (JSON), and
// the reader that checks them.
//
// One format serves every calibration the chain needs (the example with every field documented
// is graphs/calibration/xmr_example.json):
//
//   {
//     "format": "cathflow-calibration",   required, exactly this
//     "version": 1,                       required, this reader knows version 1
//     "date": "2026-11-30",               required, ISO 8601 date (optionally THH:MM[:SS][Z])
//     "units": {"length": "mm", "angle": "deg"},
//                                         required; length mm | cm | m, angle deg | rad (the
//                                         angle unit is required only when the file has angles)
//     "transforms": [                     optional: rigid transforms between named frames
//       {"from": "mr_table", "to": "xray_table",
//        "translation": [x, y, z],        required, in the length unit
//        "rotation_xyz": [rx, ry, rz]     optional, angles about x, y, z applied in that order
//          or "rotation_matrix": [[r00, r01, r02], [r10, ...], [...]]   (rows, orthonormal, det +1)
//       }, ...],
//     "carm": {                           optional: C-arm geometry (carm.hpp)
//       "source_to_image": 1200, "source_to_isocentre": 800,   length unit
//       "pixel_spacing": [u, v],          length unit, at the detector, (column, row) spacing
//       "image_size": [width, height],    pixels
//       "principal_point": [u, v],        optional, pixels (default the image centre)
//       "primary_angle": 0, "secondary_angle": 0                optional, angle unit
//     },
//     "fiducials": {                      optional: fiducial markers for FiducialCorrection
//       "frame": "patient",               the frame of the 3-D positions
//       "points": [{"name": "F1", "position": [x, y, z], "pixel": [u, v]}, ...]
//     }
//   }
//
// Any object may also carry "doc" or "description" (text, ignored). Unknown keys, wrong types,
// non-finite numbers, bad units, bad dates, non-rigid rotations and duplicate transforms are
// errors. Every error is a CalibrationError whose message reads
//   "<file>: <JSON pointer>: expected <what>, found <what was there>".
// Lengths are converted to mm and angles to degrees on reading.
//
// parse_calibration() never throws anything but CalibrationError, whatever the input text
// (it is fuzzed).
#pragma once

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "core/types/geometry.hpp"
#include "nodes/registration/carm.hpp"

namespace cathflow::registration {

class CalibrationError : public std::runtime_error {
 public:
  CalibrationError(std::string file, std::string field, std::string expected, std::string found);
  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }  // JSON pointer, "" for the whole file
  const std::string& expected() const { return expected_; }
  const std::string& found() const { return found_; }

 private:
  std::string file_, field_, expected_, found_;
};

struct Fiducial {
  std::string name;
  Vec3 position_mm;             // in FiducialSet::frame
  std::array<double, 2> pixel;  // detector pixel coordinates (u right, v down)
};

struct FiducialSet {
  std::string frame = "patient";
  std::vector<Fiducial> points;
};

struct CalibrationFile {
  std::string file;  // as named in messages
  std::string date;
  std::string description;
  std::string length_unit = "mm";  // as written in the file (values below are in mm / degrees)
  std::string angle_unit = "deg";
  std::vector<Transform> transforms;
  std::vector<std::string> transform_paths;  // JSON pointer of each transform, for messages
  std::optional<CArmGeometry> carm;
  std::optional<FiducialSet> fiducials;

  /// The transform `from` -> `to`, or nullptr.
  const Transform* find(std::string_view from, std::string_view to) const;
  /// The transform `from` -> `to`; when only `to` -> `from` is in the file, its inverse. Throws
  /// CalibrationError naming the file and listing the transforms it has when there is neither.
  Transform require(std::string_view from, std::string_view to) const;
  /// The only transform whose target is `to`; throws CalibrationError when there is none or more
  /// than one.
  Transform require_to(std::string_view to) const;
  /// "a -> b, c -> d" (for messages).
  std::string list_transforms() const;
};

/// Parses calibration JSON text; `file` names the source in messages.
CalibrationFile parse_calibration(std::string_view text, const std::string& file);
/// Reads and parses a file; a missing or unreadable file is a CalibrationError too.
CalibrationFile read_calibration_file(const std::filesystem::path& path);

}  // namespace cathflow::registration
