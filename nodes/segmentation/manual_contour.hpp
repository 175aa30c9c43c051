// nodes/segmentation/manual_contour.hpp — manual contours (segmentation.ManualContour): parsing
// the JSON that the editor writes (or a graph param holds) and turning it into patient-space
// contours on a volume, with clear errors for bad contours.
//
// Format (a document, or just its "contours" array):
//   {"format": "cathflow-contours", "version": 1, "coordinates": "pixel" | "patient",
//    "contours": [{"label": "lv_endo", "slice": 6, "phase": 0, "points": [[x, y], ...]}]}
// pixel: [column, row] on the given slice (pixel centres at integers); patient: [x, y, z] in LPS
// mm, and "slice" may be left out (the slice whose plane holds the points is used). A contour may
// override the document's "coordinates". "phase" defaults to 0, "label" to "contour".
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/types/contour.hpp"
#include "core/types/volume.hpp"

namespace cathflow::snake {

struct ManualContourSpec {
  std::string label = "contour";
  int slice = -1;  // -1: from the points (patient coordinates only)
  int phase = 0;
  bool patient = false;
  std::vector<Vec3> points;  // pixel: (x, y, 0); patient: mm
  std::string where;         // "contours[2]" for messages
};

/// Parses the document; `source` names it in errors ("file x.json", "param 'contours'").
/// Throws std::invalid_argument with the JSON path, what was expected and what was found.
std::vector<ManualContourSpec> parse_manual_contours(const nlohmann::ordered_json& doc,
                                                     const std::string& default_coordinates,
                                                     const std::string& source);

/// The contours of `phase` as a ContourStack on the volume's geometry (patient mm). Checks that
/// each contour has at least 3 distinct points, lies on a slice of the volume and inside its
/// image, encloses a non-zero area and does not intersect itself; throws std::invalid_argument
/// naming the contour otherwise.
ContourStack manual_contour_stack(const std::vector<ManualContourSpec>& specs, const Volume& v,
                                  const std::string& source);

}  // namespace cathflow::snake
