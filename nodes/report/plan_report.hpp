// nodes/report/plan_report.hpp — the planning report of graphs/plan.json: the LV cavity volume of
// every phase (label voxels x voxel volume: summation of discs), ED and ES from the data, the
// ejection fraction, the phase meshes and their checks, the segmentation's summary and
// localisation picture, sanity-check warnings and, only when a truth is given, the phantom's
// truth beside each figure — as report.json and report.html.
//
// The pure part (no graph, no node): collect the inputs in PlanInputs, build report.json with
// build_plan_report(), write it and report.html with write_plan_report() (atomic writes).
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "core/types/volume.hpp"

namespace cathflow::report {

using json = nlohmann::ordered_json;

/// The sanity limits of the checks (defaults as issue 19 asks).
struct PlanChecks {
  double min_volume_ml = 20, max_volume_ml = 500;  // a plausible LV cavity
  double max_area_jump = 0.5;       // neighbouring slices or phases: larger / smaller - 1
  double min_area_fraction = 0.05;  // slice areas below this fraction of the largest are ignored
};

struct PlanInputs {
  std::map<int, std::shared_ptr<const LabelVolume>> labels;  // the LV cavity by phase (label > 0)
  std::shared_ptr<const MeshSeries> series;                  // the phase meshes (may be null)
  std::map<int, json> metrics;          // meshing.MeshMetrics JSON by phase (may be empty)
  json segmentation;                    // the segmentation's JSON summary (null: none)
  std::optional<Image2D> localisation;  // the seed drawn on the mid slice
  json truth;                           // the phantom's truth.json (null: none)
  std::string truth_source;             // where the truth came from (shown)
  PlanChecks checks;
};

/// report.json: {format, version, patient {source, name, id, study_date, study_description,
/// series_description, manufacturer}, volume_source, volumes [{phase, trigger_time_ms,
/// volume_ml, voxels, slice_area_mm2 [...], (truth_ml, error_percent)}], ed_phase, es_phase,
/// ed_trigger_time_ms, es_trigger_time_ms, ejection_fraction {edv_ml, esv_ml, ef_percent} (null
/// with fewer than two phases, and ef_note says why), truth_ejection_fraction (with a truth),
/// meshes [{phase, triangles, vertices, closed, manifold, oriented, volume_ml, ...}],
/// segmentation, checks {limits and what was left out}, warnings [strings]}.
json build_plan_report(const PlanInputs& in);

/// Writes report.json, report.html (the volume curve as SVG, the localisation PNG embedded) and
/// report_files/localisation.png into `dir`. Returns the paths written.
std::vector<std::filesystem::path> write_plan_report(const std::filesystem::path& dir,
                                                     const PlanInputs& in, const json& report);

/// The volume curve (SVG): volume over trigger time, ED and ES marked, the truth when known.
std::string plan_volume_svg(const json& report);

/// Whether a mesh is closed (no boundary edge), edge- and vertex-manifold and consistently
/// oriented — computed here, so the report needs no other node folder.
struct MeshChecks {
  bool closed = false, manifold = false, oriented = false;
  std::size_t boundary_edges = 0, nonmanifold_edges = 0, nonmanifold_vertices = 0;
};
MeshChecks check_mesh(const Mesh& m);

}  // namespace cathflow::report
