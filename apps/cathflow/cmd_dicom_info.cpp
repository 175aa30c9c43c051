// apps/cathflow/cmd_dicom_info.cpp — `cathflow dicom-info PATH [--json]`: what a user runs first on
// a new data set. Lists the series found with phases x slices, matrix, spacing, orientation,
// trigger times, how phases were found, where the series lies in patient mm (bounding box, centre,
// slice order), for cine stacks the suggested LV seed (segmentation::locate_lv on the decoded
// phases), and every warning and error (naming files and tags).
// Exit 0 when at least one image series was found, 2 otherwise (or when PATH is unusable).
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "cathflow/cli.hpp"
#include "nodes/io/dicom_series.hpp"
#if CATHFLOW_HAVE_NODES_SEGMENTATION
#include "nodes/segmentation/lv_cavity.hpp"
#endif

namespace cathflow::cli {
namespace {

struct DicomInfoOptions {
  std::string path;
  bool json = false;
  bool strict = false;
  bool no_seed = false;
};

// The suggested LV seed of a cine stack (every phase has every slice, two phases or more).
io::SeriesExtra lv_seed_of(const io::AssembledSeries& s) {
  io::SeriesExtra x;
  if (s.phase_count() < 2 || !s.complete() || !s.errors.empty()) {
    x.lines.push_back("LV seed      - (not a complete cine stack)");
    x.json_fields.emplace_back("lv_seed", "null");
    return x;
  }
#if !CATHFLOW_HAVE_NODES_SEGMENTATION
  // A build without nodes/segmentation (CATHFLOW_NODE_FOLDERS) has no localisation to run.
  x.lines.push_back("LV seed      - (this build has no nodes/segmentation)");
  x.json_fields.emplace_back("lv_seed", "null");
  return x;
#else
  try {
    const std::vector<Volume> vols = io::load_volumes(s);
    const segmentation::LvSeed seed = segmentation::locate_lv(vols);
    char b[400];
    std::snprintf(b, sizeof b,
                  "LV seed      (%.1f, %.1f, %.1f) mm on slice %d, pixel (%.1f, %.1f) "
                  "(automatic localisation, score %.3g): --set lv.seed=%.1f,%.1f,%.1f",
                  seed.patient_mm.x, seed.patient_mm.y, seed.patient_mm.z, seed.slice, seed.col,
                  seed.row, seed.score, seed.patient_mm.x, seed.patient_mm.y, seed.patient_mm.z);
    x.lines.push_back(b);
    nlohmann::ordered_json j{
        {"patient_mm", {seed.patient_mm.x, seed.patient_mm.y, seed.patient_mm.z}},
        {"slice", seed.slice},
        {"pixel", {seed.col, seed.row}},
        {"score", seed.score},
        {"method", seed.method.empty() ? std::string("auto") : seed.method}};
    x.json_fields.emplace_back("lv_seed", j.dump());
  } catch (const std::exception& e) {
    x.lines.push_back(std::string("LV seed      none found: ") + e.what());
    x.json_fields.emplace_back("lv_seed", "null");
  }
  return x;
#endif
}

int run_dicom_info(const DicomInfoOptions& o) {
  try {
    io::DicomScanOptions so;
    so.strict = o.strict;
    so.keep_datasets = false;  // headers only: nothing is loaded afterwards
    const io::DicomScan scan = io::scan_dicom(o.path, so);
    const auto series = io::assemble_series(scan.frames);
    std::vector<io::SeriesExtra> extra;
    if (!o.no_seed)
      for (const auto& s : series) extra.push_back(lv_seed_of(s));
    std::cout << (o.json ? io::describe_scan_json(scan, series, extra)
                         : io::describe_scan(scan, series, extra));
    if (series.empty()) {
      std::cerr << "cathflow dicom-info: " << o.path << ": no image series found\n";
      return 2;
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "cathflow dicom-info: " << e.what() << "\n";
    return 2;
  }
}

Action setup_dicom_info(CLI::App& app) {
  auto* cmd = app.add_subcommand("dicom-info",
                                 "List the DICOM series under PATH: phases x slices, geometry, "
                                 "patient-space bounds and slice order, trigger times, the "
                                 "suggested LV seed of a cine stack, and every warning");
  auto o = std::make_shared<DicomInfoOptions>();
  cmd->add_option("path", o->path, "a DICOM file, a folder (recursive) or a DICOMDIR")->required();
  cmd->add_flag("--json", o->json, "print JSON instead of text");
  cmd->add_flag("--strict", o->strict, "treat corrupt or truncated files as errors");
  cmd->add_flag("--no-seed", o->no_seed,
                "skip the suggested LV seed (it decodes the pixels of each cine stack)");
  return {cmd, [o] { return run_dicom_info(*o); }};
}
CATHFLOW_CLI_COMMAND(setup_dicom_info);

}  // namespace
}  // namespace cathflow::cli
