// libFuzzer target: the DICOM series assembler on DCMTK-parsed datasets (nodes/io/dicom_series).
// The input is one DICOM file (Part 10 or a raw dataset), read by scan_dicom() through DCMTK's
// file path exactly as a file on disk is (it is put in a memfd and opened as /proc/self/fd/N):
// parse_dicom_buffer() is not used, because DCMTK cannot defer loading large elements from a
// memory buffer, so a 2 KB input declaring a 1.6 GB element made it allocate 1.6 GB (found by
// this target; files are read lazily and do not). Its frames (one per image, or one per
// frame of an enhanced multi-frame file) are assembled alone and together with a shifted copy
// (a second slice, then a second phase), and small series are decoded with load_volumes() —
// strict and not, all slices and one. Every problem must be a std::runtime_error or
// std::invalid_argument with a message — never a crash, hang, leak or anything else.
#include <dcmtk/oflog/oflog.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "nodes/io/dicom_series.hpp"

namespace io = cathflow::io;

namespace {
void exercise(std::vector<io::DicomFrame> frames) {
  const auto all = io::assemble_series(std::move(frames));
  for (const auto& s : all) {
    (void)s.frames_per_slice();
    (void)s.frames_per_phase();
    if (s.complete()) (void)s.geometry();
    const double pixels = static_cast<double>(s.rows) * s.cols * s.frames.size();
    if (pixels > 1e6) continue;  // keep each run small; size limits are not what is fuzzed
    for (const io::LoadOptions opt : {io::LoadOptions{-1, true}, io::LoadOptions{0, false}}) {
      try {
        std::vector<std::string> warnings;
        (void)io::load_volumes(s, opt, &warnings);
      } catch (const std::runtime_error&) {
      } catch (const std::invalid_argument&) {
      }
    }
  }
  try {
    (void)io::select_series(all, "");
    (void)io::select_series(all, "1");
  } catch (const std::invalid_argument&) {
  }
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // DCMTK logs every parse problem to stderr; the harness wants only crashes and exceptions.
  OFLog::configure(OFLogger::FATAL_LOG_LEVEL);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const int fd = ::memfd_create("fuzz.dcm", 0);
  if (fd < 0) return 0;
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, data, size, 0) != static_cast<ssize_t>(size))
    return 0;
  std::vector<io::DicomFrame> frames;
  try {
    io::DicomScanOptions opt;
    opt.strict = (size % 2) == 1;  // both: corrupt files skipped with a warning, or an error
    frames = io::scan_dicom("/proc/self/fd/" + std::to_string(fd), opt).frames;
  } catch (const std::runtime_error&) {
    return 0;
  }
  if (frames.empty() || frames.size() > 64) return 0;
  exercise(frames);
  // A second slice (shifted along the normal) and then a second phase of the same frames.
  std::vector<io::DicomFrame> more = frames;
  for (auto f : frames) {
    const cathflow::Vec3 n = cross(f.row_dir, f.col_dir);
    f.ipp = f.ipp + n * 5.0;
    f.sop_uid += ".2";
    more.push_back(f);
  }
  exercise(more);
  std::vector<io::DicomFrame> phases = more;
  for (auto f : more) {
    f.trigger_ms += 40;
    f.sop_uid += ".3";
    phases.push_back(f);
  }
  exercise(phases);
  return 0;
}
