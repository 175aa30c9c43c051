// libFuzzer target: the WFDB header, signal-file and annotation readers (nodes/devices/wfdb).
// Input layout: header text, a NUL byte, then the bytes of the signal file(s). The header is
// parsed; each group of signals sharing a file is decoded from the bytes (as read_record() does);
// the bytes are also decoded as an MIT annotation file, and physical values are computed. Every
// problem must be a WfdbError — never a crash, hang, leak or another exception.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string_view>
#include <vector>

#include "nodes/devices/wfdb.hpp"

namespace wf = cathflow::devices::wfdb;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto* nul = static_cast<const std::uint8_t*>(std::memchr(data, 0, size));
  const std::size_t header_len = nul ? static_cast<std::size_t>(nul - data) : size;
  const std::string_view header_text(reinterpret_cast<const char*>(data), header_len);
  const std::span<const std::uint8_t> bytes =
      nul ? std::span<const std::uint8_t>(nul + 1, size - header_len - 1)
          : std::span<const std::uint8_t>();
  try {
    (void)wf::parse_annotations(bytes, "fuzz.atr");
  } catch (const wf::WfdbError&) {
  }
  try {
    const wf::Header h = wf::parse_header(header_text, "fuzz.hea");
    (void)h.find_signal("MLII");
    std::size_t i = 0;
    while (i < h.signals.size()) {
      std::vector<int> group{static_cast<int>(i)};
      std::size_t j = i + 1;
      while (j < h.signals.size() && h.signals[j].file_name == h.signals[i].file_name)
        group.push_back(static_cast<int>(j++));
      try {
        const auto adc = wf::decode_signal_file(h, group, bytes, "fuzz.dat");
        for (std::size_t k = 0; k < adc.size() && k < group.size(); ++k)
          for (std::size_t s = 0; s < adc[k].size() && s < 16; ++s)
            (void)h.signals[group[k]].to_millivolts(adc[k][s]);
      } catch (const wf::WfdbError&) {
      }
      i = j;
    }
  } catch (const wf::WfdbError&) {
  }
  return 0;
}
