// libFuzzer target: the shared-memory frame ring header and reader (nodes/devices/frame_ring).
// The input is a whole segment (RingHeader, then slots). check_ring_header() must refuse every
// header whose slots do not fit in the segment (checked here against the invariants the reader
// relies on); a header it accepts is put into a real POSIX shared-memory segment, opened with
// FrameRingReader and read, which must stay inside the segment (ASan / SIGSEGV otherwise).
#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

#include "nodes/devices/frame_ring.hpp"

namespace dv = cathflow::devices;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > (8u << 20)) return 0;
  alignas(dv::RingHeader) unsigned char hbuf[sizeof(dv::RingHeader)] = {};
  std::memcpy(hbuf, data, size < sizeof hbuf ? size : sizeof hbuf);
  const auto& h = *reinterpret_cast<const dv::RingHeader*>(hbuf);
  const std::string problem = dv::check_ring_header(h, size);
  if (!problem.empty()) return 0;
  // Accepted: the reader's assumptions must hold.
  const std::uint64_t bpp = h.pixel_format;
  const bool fits = h.width >= 1 && h.height >= 1 && (bpp == 1 || bpp == 2) &&
                    h.stride >= h.width * bpp && h.slot_count >= 1 &&
                    h.slot_size >= sizeof(dv::SlotHeader) + std::uint64_t{h.stride} * h.height &&
                    sizeof(dv::RingHeader) + h.slot_size * h.slot_count <= size;
  if (!fits) std::abort();

  static const std::string name = "/cathflow-fuzz-" + std::to_string(::getpid());
  const int fd = ::shm_open(name.c_str(), O_CREAT | O_TRUNC | O_RDWR, 0600);
  if (fd < 0) return 0;
  bool ok = ::ftruncate(fd, static_cast<off_t>(size)) == 0;
  if (ok) {
    void* p = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (p != MAP_FAILED) {
      std::memcpy(p, data, size);
      ::munmap(p, size);
    } else {
      ok = false;
    }
  }
  ::close(fd);
  if (ok) {
    try {
      dv::FrameRingReader reader(name);
      dv::RingFrame f;
      for (int i = 0; i < 3; ++i) (void)reader.read_newest(f);
      (void)reader.dropped();
      (void)reader.producer_silence_ms();
    } catch (const std::runtime_error&) {
    }
  }
  ::shm_unlink(name.c_str());
  return 0;
}
