// nodes/devices/frame_ring.hpp — the shared-memory frame ring between a frame-grabber process
// (producer) and cathflow (consumer): POSIX shm_open + mmap, one writer, any number of readers,
// no locks, no torn frames (a seqlock per slot).
//
// Segment layout (all little-endian, offsets in bytes):
//   0    RingHeader (256 bytes)
//          char     magic[8]      "CFRING\0\1"
//          uint32   version       1
//          uint32   header_size   256
//          uint32   width, height pixels
//          uint32   pixel_format  1 = 8-bit grey, 2 = 16-bit grey (little-endian words)
//          uint32   stride        bytes per row (>= width * bytes per pixel)
//          uint32   slot_count    1..1024
//          uint32   producer_pid
//          uint64   slot_size     bytes per slot: 64-byte SlotHeader + stride * height, rounded
//                                 up to 64
//          uint64   segment_size  header_size + slot_count * slot_size
//          atomic<uint64> published  frames published so far (frame n lives in slot n % slots)
//          atomic<int64>  heartbeat_ns  producer's CLOCK_MONOTONIC at its last frame or beat
//   256  slot 0, slot 1, ... each: SlotHeader (64 bytes) then the pixels
//          atomic<uint64> seq    seqlock: 2n+1 while frame n is being written, 2n+2 when done
//          uint64 frame_number   n (the producer's counter, from 0)
//          int64  timestamp_ns   acquisition time (producer's clock, CLOCK_MONOTONIC)
//
// Writer: seq = 2n+1, release fence, pixels and fields, seq = 2n+2 (release), published = n+1.
// Reader: s1 = seq (acquire), odd -> busy; copy; acquire fence; s2 = seq; s1 == s2 and
// s1 == 2n+2 for the frame n it wanted -> a whole frame, else retry (the writer lapped it).
// The segment is created with mode 0600 (owner only). Readers refuse a header with a wrong magic
// or version, or sizes that overflow or exceed the segment, with a clear error.
#pragma once

#include <atomic>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace cathflow::devices {

inline constexpr char kFrameRingMagic[8] = {'C', 'F', 'R', 'I', 'N', 'G', '\0', '\1'};
inline constexpr std::uint32_t kFrameRingVersion = 1;

struct RingHeader {
  char magic[8];
  std::uint32_t version;
  std::uint32_t header_size;
  std::uint32_t width, height;
  std::uint32_t pixel_format;
  std::uint32_t stride;
  std::uint32_t slot_count;
  std::uint32_t producer_pid;
  std::uint64_t slot_size;
  std::uint64_t segment_size;
  std::atomic<std::uint64_t> published;
  std::atomic<std::int64_t> heartbeat_ns;
  std::uint8_t reserved[256 - 72];
};
static_assert(sizeof(RingHeader) == 256);

struct SlotHeader {
  std::atomic<std::uint64_t> seq;
  std::uint64_t frame_number;
  std::int64_t timestamp_ns;
  std::uint8_t reserved[40];
};
static_assert(sizeof(SlotHeader) == 64);

/// CLOCK_MONOTONIC in nanoseconds (the ring's clock).
std::int64_t monotonic_ns();

/// Checks a header against the segment's real size; returns "" when valid, else the problem
/// ("magic: expected ..., found ...").
std::string check_ring_header(const RingHeader& h, std::uint64_t segment_bytes);

class FrameRingWriter {
 public:
  /// Creates the segment `name` ("/name"), mode 0600. Throws std::runtime_error when it exists
  /// (unless `replace`) or cannot be made.
  FrameRingWriter(const std::string& name, int width, int height, int bits, int slots,
                  bool replace = true);
  ~FrameRingWriter();
  FrameRingWriter(const FrameRingWriter&) = delete;
  FrameRingWriter& operator=(const FrameRingWriter&) = delete;

  /// Publishes one frame (width*height pixels; 8-bit formats keep the low byte).
  void write(std::span<const std::uint16_t> pixels, std::int64_t timestamp_ns);
  /// Marks the producer alive without a frame.
  void heartbeat();
  std::uint64_t published() const;
  const std::string& name() const { return name_; }
  /// Removes the name (the mapping stays until destruction).
  void unlink();
  /// Records the calling process as the producer (after fork(), in the child that writes).
  void claim_producer();

 private:
  std::string name_;
  void* base_ = nullptr;
  std::size_t size_ = 0;
  bool unlinked_ = false;
};

struct RingFrame {
  int width = 0, height = 0, bits = 8;
  std::vector<std::uint16_t> pixels;
  std::uint64_t frame_number = 0;
  std::int64_t timestamp_ns = 0;
};

class FrameRingReader {
 public:
  /// Opens and maps `name` read-only; throws std::runtime_error naming the segment and the
  /// header field when it is absent or its header is invalid.
  explicit FrameRingReader(const std::string& name);
  ~FrameRingReader();
  FrameRingReader(const FrameRingReader&) = delete;
  FrameRingReader& operator=(const FrameRingReader&) = delete;

  /// The newest complete frame newer than the last one returned; false when there is none.
  bool read_newest(RingFrame& out);
  /// Frames skipped between the frames returned so far (from their frame numbers).
  std::uint64_t dropped() const { return dropped_; }
  /// Age of the producer's last frame or heartbeat, in ms.
  double producer_silence_ms() const;
  /// Whether the producer process still exists (false once it has exited or been killed).
  bool producer_alive() const;
  const RingHeader& header() const { return *hdr_; }

 private:
  std::string name_;
  const void* base_ = nullptr;
  const RingHeader* hdr_ = nullptr;
  std::size_t size_ = 0;
  bool have_last_ = false;
  std::uint64_t last_ = 0, dropped_ = 0;
};

}  // namespace cathflow::devices
