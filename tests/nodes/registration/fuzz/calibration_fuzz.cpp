// libFuzzer harness for the calibration-file reader (nodes/registration/calibration.hpp): any
// input must either parse or throw CalibrationError — never crash, hang or throw anything else.
// Not part of the CMake build (libFuzzer needs clang). Build and run from the repository root:
//
//   clang++-14 -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -I. \
//     tests/nodes/registration/fuzz/calibration_fuzz.cpp nodes/registration/calibration.cpp \
//     nodes/registration/carm.cpp core/math/linalg.cpp -o /tmp/calibration_fuzz
//   /tmp/calibration_fuzz -max_total_time=60 graphs/calibration/
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "nodes/registration/calibration.hpp"

// calibration.cpp needs Transform::inverse() from core/types/types.cpp, which would pull in the
// port-type registry; the harness carries the same one-line definition instead.
cathflow::Transform cathflow::Transform::inverse() const {
  return Transform{cathflow::inverse(matrix), to, from};
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const auto f = cathflow::registration::parse_calibration(text, "fuzz.json");
    for (const auto& t : f.transforms) (void)f.require(t.to, t.from);
  } catch (const cathflow::registration::CalibrationError&) {
  }
  return 0;
}
