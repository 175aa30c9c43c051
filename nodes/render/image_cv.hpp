// nodes/render/image_cv.hpp — Image2D (RGB order, 1/3/4 channels, 8 bit) to an OpenCV BGR(A) Mat
// for the file writers, with the layout checked and a message naming the image when it is wrong.
#pragma once

#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "core/types/image.hpp"

namespace cathflow::render {

/// Checks the layout (size, channel count, pixel count) of image `what` (e.g. "image 12").
inline void check_image_layout(const Image2D& img, const std::string& what) {
  if (img.channels != 1 && img.channels != 3 && img.channels != 4)
    throw std::runtime_error(what + ": expected 1, 3 or 4 channels, found " +
                             std::to_string(img.channels));
  if (img.width <= 0 || img.height <= 0 ||
      img.pixels.size() != static_cast<std::size_t>(img.width) * img.height * img.channels)
    throw std::runtime_error(what + ": expected " + std::to_string(img.width) + "x" +
                             std::to_string(img.height) + "x" + std::to_string(img.channels) +
                             " bytes, found " + std::to_string(img.pixels.size()));
}

/// The image as BGR (grey and RGB) or BGRA (RGBA, when keep_alpha; else BGR). Copies.
inline cv::Mat image_to_bgr(const Image2D& img, bool keep_alpha) {
  const int type = img.channels == 1 ? CV_8UC1 : img.channels == 3 ? CV_8UC3 : CV_8UC4;
  const cv::Mat m(img.height, img.width, type, const_cast<std::uint8_t*>(img.pixels.data()));
  cv::Mat out;
  if (img.channels == 1)
    keep_alpha ? (void)(out = m.clone()) : cv::cvtColor(m, out, cv::COLOR_GRAY2BGR);
  else if (img.channels == 3)
    cv::cvtColor(m, out, cv::COLOR_RGB2BGR);
  else
    cv::cvtColor(m, out, keep_alpha ? cv::COLOR_RGBA2BGRA : cv::COLOR_RGBA2BGR);
  return out;
}

}  // namespace cathflow::render
