// nodes/devices/frame_ring.cpp — the shared-memory frame ring (layout and protocol in
// frame_ring.hpp).
#include "nodes/devices/frame_ring.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace cathflow::devices {

namespace {
std::string sys_error(const std::string& what, const std::string& name) {
  return "shared memory '" + name + "': " + what + ": " + std::strerror(errno);
}
std::uint64_t round64(std::uint64_t v) {
  return (v + 63) / 64 * 64;
}
}  // namespace

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::string check_ring_header(const RingHeader& h, std::uint64_t segment_bytes) {
  auto hex = [](const char* m) {
    std::string s;
    char b[4];
    for (int i = 0; i < 8; ++i) {
      std::snprintf(b, sizeof b, "%02x", static_cast<unsigned char>(m[i]));
      s += b;
    }
    return s;
  };
  if (segment_bytes < sizeof(RingHeader))
    return "segment size: expected at least " + std::to_string(sizeof(RingHeader)) +
           " bytes, found " + std::to_string(segment_bytes);
  if (std::memcmp(h.magic, kFrameRingMagic, 8) != 0)
    return "magic: expected " + hex(kFrameRingMagic) + " (\"CFRING\"), found " + hex(h.magic);
  if (h.version != kFrameRingVersion)
    return "version: expected " + std::to_string(kFrameRingVersion) + ", found " +
           std::to_string(h.version);
  if (h.header_size != sizeof(RingHeader))
    return "header_size: expected 256, found " + std::to_string(h.header_size);
  if (h.width == 0 || h.width > 16384 || h.height == 0 || h.height > 16384)
    return "width/height: expected 1..16384, found " + std::to_string(h.width) + " x " +
           std::to_string(h.height);
  if (h.pixel_format != 1 && h.pixel_format != 2)
    return "pixel_format: expected 1 (8-bit) or 2 (16-bit), found " +
           std::to_string(h.pixel_format);
  const std::uint64_t row = static_cast<std::uint64_t>(h.width) * h.pixel_format;
  if (h.stride < row || h.stride > (1u << 20))
    return "stride: expected " + std::to_string(row) + "..1048576 bytes, found " +
           std::to_string(h.stride);
  if (h.slot_count == 0 || h.slot_count > 1024)
    return "slot_count: expected 1..1024, found " + std::to_string(h.slot_count);
  const std::uint64_t need_slot =
      round64(sizeof(SlotHeader) + static_cast<std::uint64_t>(h.stride) * h.height);
  if (h.slot_size < need_slot || h.slot_size % 64 != 0 || h.slot_size > (1ull << 36))
    return "slot_size: expected a multiple of 64 of at least " + std::to_string(need_slot) +
           " bytes, found " + std::to_string(h.slot_size);
  std::uint64_t total = 0;
  if (__builtin_mul_overflow(h.slot_size, static_cast<std::uint64_t>(h.slot_count), &total) ||
      __builtin_add_overflow(total, static_cast<std::uint64_t>(h.header_size), &total))
    return "slot_size x slot_count: overflows";
  if (h.segment_size != total)
    return "segment_size: expected header + slots = " + std::to_string(total) + ", found " +
           std::to_string(h.segment_size);
  if (total > segment_bytes)
    return "segment_size: the header describes " + std::to_string(total) +
           " bytes but the segment has " + std::to_string(segment_bytes);
  return "";
}

// ---------------------------------------------------------------------------------------------
// Writer

FrameRingWriter::FrameRingWriter(const std::string& name, int width, int height, int bits,
                                 int slots, bool replace)
    : name_(name) {
  if (name.size() < 2 || name[0] != '/' || name.find('/', 1) != std::string::npos)
    throw std::runtime_error("shared memory name: expected \"/name\", found '" + name + "'");
  if (width <= 0 || width > 16384 || height <= 0 || height > 16384)
    throw std::runtime_error("frame ring: size: expected 1..16384, found " + std::to_string(width) +
                             " x " + std::to_string(height));
  if (bits != 8 && bits != 16)
    throw std::runtime_error("frame ring: bits: expected 8 or 16, found " + std::to_string(bits));
  if (slots < 1 || slots > 1024)
    throw std::runtime_error("frame ring: slots: expected 1..1024, found " + std::to_string(slots));
  const std::uint32_t bpp = bits == 8 ? 1 : 2;
  const std::uint32_t stride =
      static_cast<std::uint32_t>(round64(static_cast<std::uint64_t>(width) * bpp));
  const std::uint64_t slot_size =
      round64(sizeof(SlotHeader) + static_cast<std::uint64_t>(stride) * height);
  size_ = sizeof(RingHeader) + slot_size * static_cast<std::uint64_t>(slots);
  if (replace) ::shm_unlink(name.c_str());
  const int fd = ::shm_open(name.c_str(), O_CREAT | O_EXCL | O_RDWR, 0600);
  if (fd < 0) throw std::runtime_error(sys_error("cannot create", name));
  ::fchmod(fd, 0600);  // whatever the umask
  if (::ftruncate(fd, static_cast<off_t>(size_)) != 0) {
    const std::string e = sys_error("cannot size", name);
    ::close(fd);
    ::shm_unlink(name.c_str());
    throw std::runtime_error(e);
  }
  base_ = ::mmap(nullptr, size_, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  ::close(fd);
  if (base_ == MAP_FAILED) {
    base_ = nullptr;
    ::shm_unlink(name.c_str());
    throw std::runtime_error(sys_error("cannot map", name));
  }
  auto* h = new (base_) RingHeader{};
  h->version = kFrameRingVersion;
  h->header_size = sizeof(RingHeader);
  h->width = static_cast<std::uint32_t>(width);
  h->height = static_cast<std::uint32_t>(height);
  h->pixel_format = bpp;
  h->stride = stride;
  h->slot_count = static_cast<std::uint32_t>(slots);
  h->producer_pid = static_cast<std::uint32_t>(::getpid());
  h->slot_size = slot_size;
  h->segment_size = size_;
  h->published.store(0, std::memory_order_relaxed);
  h->heartbeat_ns.store(monotonic_ns(), std::memory_order_relaxed);
  for (int s = 0; s < slots; ++s) {
    auto* sh = new (static_cast<char*>(base_) + sizeof(RingHeader) + slot_size * s) SlotHeader{};
    sh->seq.store(0, std::memory_order_relaxed);
  }
  // The magic last: a reader that sees it sees a complete header.
  std::atomic_thread_fence(std::memory_order_release);
  std::memcpy(h->magic, kFrameRingMagic, 8);
}

FrameRingWriter::~FrameRingWriter() {
  if (base_) ::munmap(base_, size_);
  if (!unlinked_) ::shm_unlink(name_.c_str());
}

void FrameRingWriter::claim_producer() {
  static_cast<RingHeader*>(base_)->producer_pid = static_cast<std::uint32_t>(::getpid());
}

void FrameRingWriter::unlink() {
  ::shm_unlink(name_.c_str());
  unlinked_ = true;
}

std::uint64_t FrameRingWriter::published() const {
  return static_cast<const RingHeader*>(base_)->published.load(std::memory_order_acquire);
}

void FrameRingWriter::heartbeat() {
  static_cast<RingHeader*>(base_)->heartbeat_ns.store(monotonic_ns(), std::memory_order_release);
}

void FrameRingWriter::write(std::span<const std::uint16_t> pixels, std::int64_t timestamp_ns) {
  auto* h = static_cast<RingHeader*>(base_);
  const std::size_t npix = static_cast<std::size_t>(h->width) * h->height;
  if (pixels.size() != npix)
    throw std::invalid_argument("frame ring: frame: expected " + std::to_string(npix) +
                                " pixels, found " + std::to_string(pixels.size()));
  const std::uint64_t n = h->published.load(std::memory_order_relaxed);
  char* slot = static_cast<char*>(base_) + sizeof(RingHeader) + h->slot_size * (n % h->slot_count);
  auto* sh = reinterpret_cast<SlotHeader*>(slot);
  sh->seq.store(2 * n + 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);
  char* px = slot + sizeof(SlotHeader);
  for (std::uint32_t y = 0; y < h->height; ++y) {
    const std::uint16_t* src = pixels.data() + static_cast<std::size_t>(y) * h->width;
    char* row = px + static_cast<std::size_t>(y) * h->stride;
    if (h->pixel_format == 2) {
      std::memcpy(row, src, static_cast<std::size_t>(h->width) * 2);
    } else {
      auto* dst = reinterpret_cast<std::uint8_t*>(row);
      for (std::uint32_t x = 0; x < h->width; ++x) dst[x] = static_cast<std::uint8_t>(src[x]);
    }
  }
  sh->frame_number = n;
  sh->timestamp_ns = timestamp_ns;
  sh->seq.store(2 * n + 2, std::memory_order_release);
  h->published.store(n + 1, std::memory_order_release);
  h->heartbeat_ns.store(monotonic_ns(), std::memory_order_release);
}

// ---------------------------------------------------------------------------------------------
// Reader

FrameRingReader::FrameRingReader(const std::string& name) : name_(name) {
  const int fd = ::shm_open(name.c_str(), O_RDONLY, 0);
  if (fd < 0) throw std::runtime_error(sys_error("cannot open (is the producer running?)", name));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const std::string e = sys_error("cannot stat", name);
    ::close(fd);
    throw std::runtime_error(e);
  }
  size_ = static_cast<std::size_t>(st.st_size);
  if (size_ < sizeof(RingHeader)) {
    ::close(fd);
    throw std::runtime_error("shared memory '" + name +
                             "': header: expected at least 256 bytes, found " +
                             std::to_string(size_));
  }
  base_ = ::mmap(nullptr, size_, PROT_READ, MAP_SHARED, fd, 0);
  ::close(fd);
  if (base_ == MAP_FAILED) {
    base_ = nullptr;
    throw std::runtime_error(sys_error("cannot map", name));
  }
  hdr_ = static_cast<const RingHeader*>(base_);
  std::atomic_thread_fence(std::memory_order_acquire);
  const std::string problem = check_ring_header(*hdr_, size_);
  if (!problem.empty()) {
    ::munmap(const_cast<void*>(base_), size_);
    base_ = nullptr;
    throw std::runtime_error("shared memory '" + name + "': bad frame ring header: " + problem);
  }
}

FrameRingReader::~FrameRingReader() {
  if (base_) ::munmap(const_cast<void*>(base_), size_);
}

double FrameRingReader::producer_silence_ms() const {
  // In double: a corrupt or foreign heartbeat (any int64) must not overflow the subtraction.
  return (static_cast<double>(monotonic_ns()) -
          static_cast<double>(hdr_->heartbeat_ns.load(std::memory_order_acquire))) *
         1e-6;
}

bool FrameRingReader::producer_alive() const {
  const auto pid = static_cast<pid_t>(hdr_->producer_pid);
  if (pid <= 0) return false;
  return ::kill(pid, 0) == 0 || errno == EPERM;
}

bool FrameRingReader::read_newest(RingFrame& out) {
  const RingHeader& h = *hdr_;
  for (int attempt = 0; attempt < 64; ++attempt) {
    const std::uint64_t pub = h.published.load(std::memory_order_acquire);
    if (pub == 0) return false;
    const std::uint64_t n = pub - 1;
    if (have_last_ && n <= last_) return false;
    const char* slot =
        static_cast<const char*>(base_) + sizeof(RingHeader) + h.slot_size * (n % h.slot_count);
    const auto* sh = reinterpret_cast<const SlotHeader*>(slot);
    const std::uint64_t s1 = sh->seq.load(std::memory_order_acquire);
    if (s1 != 2 * n + 2) continue;  // being written, or already overwritten by a newer frame
    out.width = static_cast<int>(h.width);
    out.height = static_cast<int>(h.height);
    out.bits = h.pixel_format == 2 ? 16 : 8;
    out.pixels.resize(static_cast<std::size_t>(h.width) * h.height);
    const char* px = slot + sizeof(SlotHeader);
    for (std::uint32_t y = 0; y < h.height; ++y) {
      const char* row = px + static_cast<std::size_t>(y) * h.stride;
      std::uint16_t* dst = out.pixels.data() + static_cast<std::size_t>(y) * h.width;
      if (h.pixel_format == 2) {
        std::memcpy(dst, row, static_cast<std::size_t>(h.width) * 2);
      } else {
        const auto* src = reinterpret_cast<const std::uint8_t*>(row);
        for (std::uint32_t x = 0; x < h.width; ++x) dst[x] = src[x];
      }
    }
    out.frame_number = sh->frame_number;
    out.timestamp_ns = sh->timestamp_ns;
    std::atomic_thread_fence(std::memory_order_acquire);
    const std::uint64_t s2 = sh->seq.load(std::memory_order_relaxed);
    if (s2 != s1 || out.frame_number != n) continue;  // torn: the writer lapped us; retry
    if (have_last_ && n > last_ + 1) dropped_ += n - last_ - 1;
    last_ = n;
    have_last_ = true;
    return true;
  }
  return false;
}

}  // namespace cathflow::devices
