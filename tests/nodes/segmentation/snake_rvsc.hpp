// tests/nodes/segmentation/snake_rvsc.hpp — the RV Segmentation Challenge patient 09 images
// (../shared/data/dicom/rvsc-p09) for the snake tests and bench: DICOM pixels read with DCMTK,
// expert contours ("x y" pixel pairs per line), and the shared protocol (expert contour shrunk by
// 20 % about its centroid -> converge; ED result -> ES).
#pragma once

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dctk.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "nodes/segmentation/bspline_snake.hpp"
#include "nodes/segmentation/snake_propagation.hpp"

namespace cathflow::snake::test {

struct RvscImage {
  ImageF image;
  double pixel_mm = 1;
};

inline RvscImage read_rvsc_dicom(const std::filesystem::path& file) {
  DcmFileFormat ff;
  const OFCondition st = ff.loadFile(file.string().c_str());
  if (st.bad()) throw std::runtime_error(file.string() + ": cannot read DICOM: " + st.text());
  DcmDataset* ds = ff.getDataset();
  Uint16 rows = 0, cols = 0, bits = 0, pixrep = 0;
  ds->findAndGetUint16(DCM_Rows, rows);
  ds->findAndGetUint16(DCM_Columns, cols);
  ds->findAndGetUint16(DCM_BitsAllocated, bits);
  ds->findAndGetUint16(DCM_PixelRepresentation, pixrep);
  if (bits != 16)
    throw std::runtime_error(file.string() + ": expected 16-bit pixels, found " +
                             std::to_string(bits));
  const Uint16* px = nullptr;
  unsigned long count = 0;
  if (ds->findAndGetUint16Array(DCM_PixelData, px, &count).bad() ||
      count < static_cast<unsigned long>(rows) * cols)
    throw std::runtime_error(file.string() + ": no uncompressed pixel data");
  // DCMTK zeroes the value when the element is absent: keep the defaults then.
  Float64 slope = 1, intercept = 0, spacing = 1, v = 0;
  if (ds->findAndGetFloat64(DCM_RescaleSlope, v).good()) slope = v;
  if (ds->findAndGetFloat64(DCM_RescaleIntercept, v).good()) intercept = v;
  if (ds->findAndGetFloat64(DCM_PixelSpacing, v, 0).good() && v > 0) spacing = v;
  RvscImage r;
  r.pixel_mm = spacing;
  r.image.width = cols;
  r.image.height = rows;
  r.image.pixels.resize(static_cast<std::size_t>(rows) * cols);
  for (std::size_t i = 0; i < r.image.pixels.size(); ++i) {
    const double v =
        pixrep ? static_cast<double>(static_cast<Sint16>(px[i])) : static_cast<double>(px[i]);
    r.image.pixels[i] = static_cast<float>(v * slope + intercept);
  }
  return r;
}

inline std::vector<Point2> read_rvsc_contour(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error("cannot open " + file.string());
  std::vector<Point2> p;
  double x, y;
  while (in >> x >> y) p.push_back({x, y});
  if (p.size() < 3) throw std::runtime_error(file.string() + ": expected at least 3 points");
  return p;
}

/// Our snake on one RVSC image from an initial polygon (pixels): the snake nodes' default
/// weights and scales (SnakeParams, converted with the image's pixel spacing), M control points.
inline SnakeResult rvsc_snake(const RvscImage& im, const std::vector<Point2>& start, int m = 20,
                              const SnakeParams& sp = {}) {
  SnakeImageOptions io;
  io.sigma_px = sp.smoothing_mm / im.pixel_mm;
  io.levels = sp.levels;
  const SnakeImage si = SnakeImage::build(im.image, io);
  SnakeSpec spec;
  spec.label = "rv_endo";
  spec.polarity = Polarity::Bright;
  spec.control_points = ClosedBSpline::fit(start, m).control_points();
  SnakeOptions o;
  o.weights.region = sp.region_weight;
  o.weights.flux = sp.flux_weight;
  o.weights.regularity = sp.regularity_weight;
  o.weights.band_width_px = sp.band_width_mm / im.pixel_mm;
  o.max_iterations = sp.max_iterations;
  o.tolerance_px = sp.tolerance_px;
  return evolve_snakes(si, {spec}, o)[0];
}

}  // namespace cathflow::snake::test
