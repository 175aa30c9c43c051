// nodes/report/procedure_report.hpp — the procedure report: what a run of graphs/procedure.json
// measured, against the phantom's truth and the goals of the issues that own each figure, as
// report.json, report.html and PNG plots.
//
// The pure part (no graph, no node): collect the inputs in ReportInputs, build the JSON with
// build_report(), draw the plots with the plot_* functions (OpenCV), write everything with
// write_report() (every file atomically: temporary name, then rename). report.json is the
// contract tests read; its keys are documented in docs/user-guide.md ("The procedure report").
#pragma once

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/types/image.hpp"
#include "core/types/signals.hpp"

namespace cathflow::report {

using json = nlohmann::ordered_json;

/// Per-phase meshing.MeshMetrics JSON objects of one mesh path, by phase index.
struct PathMetrics {
  std::string name;   // "delaunay", "marching_cubes", "mc_decimated", "serial_sections"
  std::string label;  // shown in tables and plots
  std::map<int, json> phases;
};

struct Figure {
  std::string id;       // file stem, e.g. "fig_contour_filter"
  std::string caption;  // shown under the image
  Image2D image;
};

struct ReportInputs {
  json truth;                      // the phantom's truth.json (may be null: no truth figures)
  std::vector<PathMetrics> paths;  // in the order they are shown
  std::string overlay_path;        // which path feeds the overlay (a PathMetrics::name)
  std::vector<RPeak> rpeaks;       // detected
  std::vector<RPeak> rpeaks_truth;
  std::optional<double> registration_rms_mm, registration_rms_px;
  // The rigid correction the fiducials asked for: its translation (mm) and rotation (deg).
  std::optional<double> correction_mm, correction_deg;
  // Cardiac phase per X-ray frame, as computed and as true, keyed by frame time (ns).
  std::map<std::int64_t, CardiacPhase> phase_computed, phase_true;
  std::vector<Figure> figures;
  json run_summary;          // Context::run_summary(): {wall_ms, nodes: {...}}
  std::string overlay_node;  // node id whose timing is the overlay's
  double rpeak_match_window_s = 0.150;
  double rpeak_learning_s = 2.5;  // beats before this (detector learning) leave latency stats out
  // Who the images show (report.json `patient`, the HTML header): {source ("DICOM", "phantom"),
  // name, id, study_date, study_description, series_description}; null when unknown.
  json patient;
  // Triangles per phase of the mesh series that fed the overlay: the overlay's path is the one
  // whose metrics have exactly these counts (overrides overlay_path). Empty: use overlay_path.
  std::vector<std::size_t> overlay_triangles;
  // The start of the ECG (first lead) for the strip with the R-peaks: times on the run clock.
  std::vector<std::int64_t> ecg_time_ns;
  std::vector<float> ecg_mv;
  std::string ecg_lead;
};

/// R-peak detection figures against truth: TP, FP, FN, sensitivity, positive predictivity (in %)
/// and decision latency p50/p95/max (ms) of the beats after `learning_s` (the detector's learning
/// phase). A detection matches the nearest unmatched true peak within the window. Null when there
/// is no truth.
json rpeak_figures(const std::vector<RPeak>& detected, const std::vector<RPeak>& truth,
                   double window_s, double learning_s = 0);

/// Cardiac-phase agreement: frames compared (after the first two true beats, when truth peaks
/// are known), exact matches and matches within one phase (cyclic), as counts and %.
json phase_agreement(const std::map<std::int64_t, CardiacPhase>& computed,
                     const std::map<std::int64_t, CardiacPhase>& truth,
                     const std::vector<RPeak>& rpeaks_truth);

/// The whole report.json: {format, version, volumes, ejection_fraction, surfaces, registration,
/// rpeaks, cardiac_phase, overlay, nodes, goals: [{id, what, value, goal, pass}], figures}.
json build_report(const ReportInputs& in);

/// The ECG strip (SVG): the samples in `in` with the detected R-peaks (and the true ones).
std::string ecg_strip_svg(const ReportInputs& in);

/// Plots (RGB, 8-bit): LV volume over the cardiac cycle (truth and each path), and the
/// triangles / mean surface error per path.
Image2D plot_volume_curve(const json& report);
Image2D plot_surfaces(const json& report);

/// Writes report.json, report.html (plots and figures embedded as PNG data URIs) and the PNGs
/// (under `dir`/report_files/). Returns the paths written.
std::vector<std::filesystem::path> write_report(const std::filesystem::path& dir,
                                                const ReportInputs& in, const json& report);

/// PNG bytes of an image (1, 3 or 4 channels, RGB order).
std::string encode_png(const Image2D& img);

/// Text made safe for HTML (& < > "), and bytes as base64 (for data: URIs).
std::string html_escape(const std::string& s);
std::string base64(const std::string& in);

}  // namespace cathflow::report
