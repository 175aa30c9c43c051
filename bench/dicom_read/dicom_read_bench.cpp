// bench/dicom_read — time to read and assemble the default phantom cine (20 phases x 12 slices =
// 240 DICOM MR files, 256 x 256) with cathflow (DCMTK: scan headers, sort slices and phases,
// decode pixels into 20 Volumes) against dcm2niix (Debian package) converting the same folder
// to NIfTI, measured in the same run on the same warm page cache. Prints both times (median of
// the repetitions) and the ratio.
//
// usage: bench_dicom_read [--reps N] [--threads N] [--dir FOLDER]
//   --dir: an existing DICOM folder (default: the default phantom, written to a temp folder)
#include <sys/resource.h>
#include <sys/wait.h>
#include <tbb/global_control.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "core/phantom/phantom_model.hpp"
#include "nodes/io/dicom_series.hpp"
#include "nodes/io/phantom_dicom.hpp"

namespace fs = std::filesystem;
using clk = std::chrono::steady_clock;

static double cpu_seconds(int who) {
  rusage u{};
  getrusage(who, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

static double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

int main(int argc, char** argv) {
  int reps = 7, threads = 0;
  fs::path dir;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--reps" && i + 1 < argc)
      reps = std::max(1, std::atoi(argv[++i]));
    else if (a == "--threads" && i + 1 < argc)
      threads = std::atoi(argv[++i]);
    else if (a == "--dir" && i + 1 < argc)
      dir = argv[++i];
    else {
      std::fprintf(stderr, "usage: %s [--reps N] [--threads N] [--dir FOLDER]\n", argv[0]);
      return 2;
    }
  }
  std::unique_ptr<tbb::global_control> gc;
  if (threads > 0)
    gc = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                               threads);
  const fs::path work =
      fs::temp_directory_path() / ("cathflow_bench_dicom_read_" + std::to_string(::getpid()));
  fs::create_directories(work);
  if (dir.empty()) {
    const cathflow::phantom::HeartModel model{cathflow::phantom::PhantomOptions{}};
    cathflow::io::write_phantom(model, work / "phantom");
    dir = work / "phantom" / "dicom";
  }
  std::size_t files = 0, bytes = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) {
      ++files;
      bytes += e.file_size();
    }
  std::printf("bench dicom_read: %zu files, %.1f MB in %s\n", files, bytes / 1e6,
              dir.string().c_str());

  // cathflow: scan -> assemble -> decode into one Volume per phase.
  double cpu_a = 0, cpu_b = 0;
  auto run_cathflow = [&] {
    const double c0 = cpu_seconds(RUSAGE_SELF);
    const auto t0 = clk::now();
    const auto scan = cathflow::io::scan_dicom(dir);
    const auto series = cathflow::io::assemble_series(scan.frames);
    const auto vols = cathflow::io::load_volumes(series.front());
    const double s = std::chrono::duration<double>(clk::now() - t0).count();
    cpu_a += cpu_seconds(RUSAGE_SELF) - c0;
    if (vols.empty()) std::abort();
    return std::make_pair(s, vols.size());
  };
  // dcm2niix: the same folder to uncompressed NIfTI (its whole job: read, sort, write).
  const fs::path nout = work / "dcm2niix_out";
  const std::string cmd = "dcm2niix -z n -b n -f cine -o '" + nout.string() + "' '" + dir.string() +
                          "' > '" + (work / "dcm2niix.log").string() + "' 2>&1";
  auto run_dcm2niix = [&] {
    fs::remove_all(nout);
    fs::create_directories(nout);
    const double c0 = cpu_seconds(RUSAGE_CHILDREN);
    const auto t0 = clk::now();
    const int rc = std::system(cmd.c_str());
    const double s = std::chrono::duration<double>(clk::now() - t0).count();
    cpu_b += cpu_seconds(RUSAGE_CHILDREN) - c0;
    return std::make_pair(s, rc);
  };
  // Warm-up (page cache, codec registration) for both.
  const auto [w0, nvol] = run_cathflow();
  const auto [w1, rc] = run_dcm2niix();
  (void)w0;
  (void)w1;
  if (rc != 0) {
    std::printf("dcm2niix failed (exit %d), see %s\n", rc,
                (work / "dcm2niix.log").string().c_str());
    return 1;
  }
  cpu_a = cpu_b = 0;
  std::vector<double> a, b;
  for (int r = 0; r < reps; ++r) {  // interleaved, so load changes hit both alike
    a.push_back(run_cathflow().first);
    b.push_back(run_dcm2niix().first);
  }
  const double ta = median(a), tb = median(b);
  std::printf("cathflow  read+assemble: %8.1f ms  (%zu volumes, median of %d, min %.1f ms)\n",
              ta * 1e3, nvol, reps, *std::min_element(a.begin(), a.end()) * 1e3);
  std::printf("dcm2niix  convert      : %8.1f ms  (median of %d, min %.1f ms)\n", tb * 1e3, reps,
              *std::min_element(b.begin(), b.end()) * 1e3);
  std::printf("ratio dcm2niix / cathflow = %.2f  (> 1: cathflow faster)\n", tb / ta);
  std::printf(
      "CPU time per run (user+sys): cathflow %.1f ms (all threads), dcm2niix %.1f ms; ratio %.2f\n",
      1e3 * cpu_a / reps, 1e3 * cpu_b / reps, cpu_b / cpu_a);
  std::printf(
      "note: shared machine (other engineers compiling); dcm2niix also writes its NIfTI output\n");
  fs::remove_all(work);
  return 0;
}
