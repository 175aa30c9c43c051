// nodes/devices/xa_cine.hpp — a DICOM X-ray angiography multi-frame (XA) in memory: its frames
// (decompressed through DCMTK's codecs: JPEG baseline/lossless, JPEG-LS, RLE), its FrameTime, and
// when present its embedded ECG curve (retired curve group 5000, type "ECG") and its R-wave
// pointers (0028,6040). Used by devices.XaPlayback and devices.FrameGrabberShm's simulator.
//
// The curve: Number of Points values (Curve Data Value Representation 0 = US, 1 = SS, ...), one
// per time step, spread evenly over the cine: sample rate = points / (frames × FrameTime) (for
// angio_0002.dcm: 3840 points over 96 frames of 33 ms, 40 per frame, 1212 Hz). Its values are in
// the vendor's uncalibrated units, passed on as they are (the R-peak detector does not depend on
// amplitude). R-wave pointers are DICOM frame numbers, which start at 1.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace cathflow::devices {

struct XaCine {
  std::string source;
  int width = 0, height = 0, bits = 8;
  int frame_count = 0;
  double frame_time_ms = 0;
  std::vector<std::vector<std::uint16_t>> frames;  // [frame][y * width + x]
  // Embedded ECG (empty when absent).
  std::vector<float> ecg;
  double ecg_rate_hz = 0;
  std::vector<int> r_wave_frames;  // 1-based DICOM frame numbers
};

/// Throws std::runtime_error naming the file, the attribute, what was expected and found.
XaCine load_xa_cine(const std::filesystem::path& file, bool decode_frames = true);

}  // namespace cathflow::devices
