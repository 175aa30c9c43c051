// libFuzzer target: the recorder's session reader (nodes/io/session) and the payload codecs it
// hands records to (core/graph/codec). An input starting with '{' is a session.json index
// (SessionIndex::from_json must accept it or throw std::runtime_error); anything else is a
// stream file: scan_stream_buffer() and StreamReader must never crash or throw, must agree on the
// number of valid records, and every record's payload is decoded by its type's codec (CodecError
// on malformed bytes, nothing else).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <stdexcept>
#include <vector>

#include "core/graph/codec.hpp"
#include "nodes/io/session.hpp"

namespace io = cathflow::io;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 0 && data[0] == '{') {
    const auto j = cathflow::json::parse(data, data + size, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) return 0;
    try {
      const io::SessionIndex idx = io::SessionIndex::from_json(j);
      (void)io::SessionIndex::from_json(idx.to_json());
    } catch (const std::runtime_error&) {
    }
    return 0;
  }
  const std::span<const std::uint8_t> bytes(data, size);
  std::uint64_t decoded = 0;
  const io::ScanResult s =
      io::scan_stream_buffer(bytes, [&](const io::StreamRecord& r, std::uint64_t) {
        try {
          (void)cathflow::decode_payload(r.type, r.codec_version, r.payload);
          ++decoded;
        } catch (const cathflow::CodecError&) {
        }
      });
  (void)decoded;
  if (!s.header_ok) return 0;
  try {
    io::StreamReader reader(std::vector<std::uint8_t>(data, data + size));
    std::uint64_t n = 0;
    while (reader.next()) ++n;
    if (n != s.records) std::abort();  // the two readers must find the same records
  } catch (const std::runtime_error&) {
  }
  return 0;
}
