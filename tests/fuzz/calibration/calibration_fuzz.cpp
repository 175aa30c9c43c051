// libFuzzer harness for the calibration-file reader (nodes/registration/calibration.hpp): any
// input must either parse or throw CalibrationError — never crash, hang or throw anything else.
// Built by CATHFLOW_BUILD_FUZZ=ON (tests/fuzz/CMakeLists.txt); run by scripts/fuzz.sh.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "nodes/registration/calibration.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const auto f = cathflow::registration::parse_calibration(text, "fuzz.json");
    for (const auto& t : f.transforms) (void)f.require(t.to, t.from);
  } catch (const cathflow::registration::CalibrationError&) {
  }
  return 0;
}
