// tests/reliability/overlay_faults_support.hpp — test-only nodes and image measures shared by the
// overlay fault-injection tests (ECG unplugged, tracking lost, frame producer restarted):
//   reliability.MovingSeries   the phantom's 20-phase timing with one ellipsoid per phase
//   reliability.Unplug         drops the ECG blocks of a time window (a lead pulled out)
//   reliability.BlackFrames    cheap X-ray frames at a fixed rate
//   reliability.PoseProjection projection = base projection after the pose (follows every pose,
//                              valid or not, as a naive chain would: the overlay must freeze)
//   reliability.FrameLog       records each overlay frame: its status JSON and image measures
//   reliability.PeakLog        records R-peak times
// Records go to process-wide logs (tests run one graph at a time).
#pragma once

#include <cstdint>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/types/image.hpp"
#include "core/types/signals.hpp"
#include "nodes/render/render_support.hpp"  // warning_pixels, test meshes

namespace cathflow::test {

struct GreenBlob {
  int pixels = 0;
  double cx = 0, cy = 0;  // centroid (pixels), valid when pixels > 0
};
/// Pure green pixels (the outline colour the tests draw the mesh in) and their centroid.
GreenBlob green_blob(const Image2D& img);

struct FrameRecord {
  std::int64_t t_ns = 0;
  std::uint64_t seq = 0;
  nlohmann::json status;  // render.Overlay's status output for this frame
  CardiacPhase truth;     // devices.XraySynthetic.true_phase (FrameLog with truth only)
  bool has_truth = false;
  int warning_px = 0;
  GreenBlob mesh;
};

struct FaultLog {
  std::mutex m;
  std::vector<FrameRecord> frames;
  std::vector<std::int64_t> rpeaks;  // R-wave times (ns)
  void clear() {
    std::lock_guard l(m);
    frames.clear();
    rpeaks.clear();
  }
};
FaultLog& fault_log();

/// Whether a status JSON lists a warning starting with `prefix`.
bool has_warning(const nlohmann::json& status, const std::string& prefix);

}  // namespace cathflow::test
