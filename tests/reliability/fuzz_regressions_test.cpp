// tests/reliability/fuzz_regressions_test.cpp — one test per problem the fuzzers of tests/fuzz
// found, named after what it was, so a fixed bug stays fixed (the inputs are rebuilt here from
// the documented formats rather than kept as opaque crash files).
#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <limits>

#include "nodes/devices/frame_ring.hpp"
#include "nodes/io/session.hpp"

using namespace cathflow;

TEST_CASE("fuzz frame_ring: a corrupt heartbeat_ns does not overflow producer_silence_ms",
          "[reliability][fuzz]") {
  // Found by tests/fuzz/frame_ring (UBSan: signed integer overflow in
  // FrameRingReader::producer_silence_ms, now - heartbeat with heartbeat near INT64_MIN).
  const std::string name = "/cathflow-fuzzreg-" + std::to_string(::getpid());
  devices::FrameRingWriter w(name, 4, 4, 8, 2, /*replace=*/true);
  for (const std::int64_t hb : {std::numeric_limits<std::int64_t>::min() + 1,
                                std::numeric_limits<std::int64_t>::max(), std::int64_t{-1}}) {
    const int fd = ::shm_open(name.c_str(), O_RDWR, 0);
    REQUIRE(fd >= 0);
    void* p =
        ::mmap(nullptr, sizeof(devices::RingHeader), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    ::close(fd);
    REQUIRE(p != MAP_FAILED);
    static_cast<devices::RingHeader*>(p)->heartbeat_ns.store(hb);
    ::munmap(p, sizeof(devices::RingHeader));
    devices::FrameRingReader r(name);
    const double ms = r.producer_silence_ms();
    CHECK(std::isfinite(ms));
    if (hb < 0) CHECK(ms > 0);  // a heartbeat "long ago" reads as a long silence: a stall
  }
  w.unlink();
}

TEST_CASE("fuzz session: a session.json whose format is not a string is refused cleanly",
          "[reliability][fuzz]") {
  // Found by tests/fuzz/session: {"format": 55155555555555555555} made SessionIndex::from_json
  // throw nlohmann's type_error (from json::value()) instead of the documented runtime_error.
  for (const char* text : {R"({"format": 55155555555555555555})", R"({"format": null})",
                           R"({"format": ["cathflow-session"], "streams": {}})"}) {
    INFO(text);
    CHECK_THROWS_AS(io::SessionIndex::from_json(json::parse(text)), std::runtime_error);
    CHECK_THROWS_WITH(io::SessionIndex::from_json(json::parse(text)),
                      Catch::Contains("format: expected \"cathflow-session\""));
  }
}
