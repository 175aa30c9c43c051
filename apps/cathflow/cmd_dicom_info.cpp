// apps/cathflow/cmd_dicom_info.cpp — `cathflow dicom-info PATH [--json]`: what a user runs first on
// a new data set. Lists the series found with phases x slices, matrix, spacing, orientation,
// trigger times, how phases were found, and every warning and error (naming files and tags).
// Exit 0 when at least one image series was found, 2 otherwise (or when PATH is unusable).
#include <iostream>
#include <memory>
#include <string>

#include "cathflow/cli.hpp"
#include "nodes/io/dicom_series.hpp"

namespace cathflow::cli {
namespace {

struct DicomInfoOptions {
  std::string path;
  bool json = false;
  bool strict = false;
};

int run_dicom_info(const DicomInfoOptions& o) {
  try {
    io::DicomScanOptions so;
    so.strict = o.strict;
    so.keep_datasets = false;  // headers only: nothing is loaded afterwards
    const io::DicomScan scan = io::scan_dicom(o.path, so);
    const auto series = io::assemble_series(scan.frames);
    std::cout << (o.json ? io::describe_scan_json(scan, series) : io::describe_scan(scan, series));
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
                                 "trigger times and every warning");
  auto o = std::make_shared<DicomInfoOptions>();
  cmd->add_option("path", o->path, "a DICOM file, a folder (recursive) or a DICOMDIR")->required();
  cmd->add_flag("--json", o->json, "print JSON instead of text");
  cmd->add_flag("--strict", o->strict, "treat corrupt or truncated files as errors");
  return {cmd, [o] { return run_dicom_info(*o); }};
}
CATHFLOW_CLI_COMMAND(setup_dicom_info);

}  // namespace
}  // namespace cathflow::cli
