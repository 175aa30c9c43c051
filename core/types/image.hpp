// cathflow/core/types/image.hpp — 2-D images (port types `XrayFrame`, `Image2D`).
#pragma once

#include <cstdint>
#include <vector>

namespace cathflow {

/// A grey-scale X-ray frame, 8 or 16 bits per pixel stored in 16-bit words, row-major.
struct XrayFrame {
  int width = 0, height = 0;
  int bits = 16;  // 8 or 16: the meaningful range is [0, 2^bits)
  std::vector<std::uint16_t> pixels;
  std::uint64_t frame_number = 0;  // the producer's own counter
  std::int64_t timestamp_ns = 0;   // acquisition time (run clock)

  std::uint16_t at(int x, int y) const { return pixels[static_cast<std::size_t>(y) * width + x]; }
};

/// An 8-bit image with 1, 3 (RGB) or 4 (RGBA) channels, row-major, top row first.
struct Image2D {
  int width = 0, height = 0, channels = 4;
  std::vector<std::uint8_t> pixels;
};

}  // namespace cathflow
