// tests/support/expert_contours.hpp — a cine study with expert LV contours (Sunnybrook layout:
// dicom/N.dcm with InstanceNumber N, contours/i-contours/IM-0001-NNNN-icontour-manual.txt with
// "x y" pixel coordinates of image NNNN), read through cathflow's own DICOM reader, and the
// figures the accuracy checks use: expert and our cavity volumes by summation of discs, and the
// Dice of our cavity cross-section against the expert contour on every contoured image. Used by
// tests/nodes/segmentation/lv_cavity_test.cpp and bench/real_lv. Header-only.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/types/volume.hpp"
#include "nodes/io/dicom_series.hpp"

namespace cathflow::test {

struct ExpertContour {
  int instance = 0;  // the image's InstanceNumber
  int phase = -1, slice = -1;
  std::vector<std::pair<double, double>> pts;  // (column, row) pixel coordinates
};

struct ExpertStudy {
  std::string name;
  std::vector<Volume> phases;
  std::vector<ExpertContour> contours;
  int nx = 0, ny = 0, slices = 0;
  double sx = 1, sy = 1, slice_step_mm = 1;
};

/// "x y" lines; blank lines skipped. Throws naming the file on anything else.
inline std::vector<std::pair<double, double>> read_xy_contour(const std::filesystem::path& f) {
  std::ifstream in(f);
  if (!in) throw std::runtime_error(f.string() + ": cannot open");
  std::vector<std::pair<double, double>> pts;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream s(line);
    double x, y;
    if (!(s >> x >> y))
      throw std::runtime_error(f.string() + ":" + std::to_string(n) + ": expected 'x y', found '" +
                               line + "'");
    pts.emplace_back(x, y);
  }
  return pts;
}

inline ExpertStudy load_expert_study(const std::filesystem::path& dir) {
  ExpertStudy st;
  st.name = dir.filename().string();
  io::DicomScan scan = io::scan_dicom(dir / "dicom");
  auto series = io::assemble_series(std::move(scan.frames));
  if (series.empty()) throw std::runtime_error(dir.string() + ": no image series");
  const io::AssembledSeries& s = series.front();
  st.phases = io::load_volumes(s);
  st.nx = s.cols;
  st.ny = s.rows;
  st.slices = s.slice_count();
  st.sx = st.phases.front().geom.spacing[0];
  st.sy = st.phases.front().geom.spacing[1];
  st.slice_step_mm = st.phases.front().geom.spacing[2];
  std::map<int, std::pair<int, int>> where;  // instance -> (phase, slice)
  for (int p = 0; p < s.phase_count(); ++p)
    for (int k = 0; k < s.slice_count(); ++k) {
      const int f = s.grid[static_cast<std::size_t>(p)][static_cast<std::size_t>(k)];
      if (f >= 0) where[s.frames[static_cast<std::size_t>(f)].instance_number] = {p, k};
    }
  const std::regex re(R"(IM-\d+-(\d+)-icontour-manual\.txt)");
  for (const auto& e : std::filesystem::directory_iterator(dir / "contours" / "i-contours")) {
    std::smatch m;
    const std::string fn = e.path().filename().string();
    if (!std::regex_match(fn, m, re)) continue;
    ExpertContour c;
    c.instance = std::stoi(m[1].str());
    auto it = where.find(c.instance);
    if (it == where.end())
      throw std::runtime_error(e.path().string() + ": no image with InstanceNumber " +
                               std::to_string(c.instance) + " in the series");
    c.phase = it->second.first;
    c.slice = it->second.second;
    c.pts = read_xy_contour(e.path());
    st.contours.push_back(std::move(c));
  }
  std::sort(st.contours.begin(), st.contours.end(),
            [](const auto& a, const auto& b) { return a.instance < b.instance; });
  return st;
}

inline double shoelace_px(const std::vector<std::pair<double, double>>& p) {
  double a = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const auto& q = p[i];
    const auto& r = p[(i + 1) % p.size()];
    a += q.first * r.second - r.first * q.second;
  }
  return std::abs(a) / 2;
}

/// Pixels whose centres (integer coordinates) lie inside the polygon: 1, else 0.
inline std::vector<std::uint8_t> rasterise_px(const std::vector<std::pair<double, double>>& poly,
                                              int nx, int ny) {
  std::vector<std::uint8_t> m(static_cast<std::size_t>(nx) * ny, 0);
  std::vector<double> xs;
  for (int j = 0; j < ny; ++j) {
    xs.clear();
    for (std::size_t i = 0; i < poly.size(); ++i) {
      const auto& a = poly[i];
      const auto& b = poly[(i + 1) % poly.size()];
      if ((a.second <= j && b.second > j) || (b.second <= j && a.second > j))
        xs.push_back(a.first + (j - a.second) / (b.second - a.second) * (b.first - a.first));
    }
    std::sort(xs.begin(), xs.end());
    for (std::size_t q = 0; q + 1 < xs.size(); q += 2)
      for (int i = std::max(0, static_cast<int>(std::ceil(xs[q])));
           i <= std::min(nx - 1, static_cast<int>(std::floor(xs[q + 1]))); ++i)
        m[static_cast<std::size_t>(j) * nx + i] = 1;
  }
  return m;
}

/// Expert volume (ml) of a phase by summation of discs: shoelace areas x slice step.
inline double expert_volume_ml(const ExpertStudy& st, int phase) {
  double a = 0;
  for (const auto& c : st.contours)
    if (c.phase == phase) a += shoelace_px(c.pts) * st.sx * st.sy;
  return a * st.slice_step_mm / 1000.0;
}

/// The contoured phases, ED (larger expert volume) first.
inline std::pair<int, int> expert_ed_es(const ExpertStudy& st) {
  std::vector<int> ph;
  for (const auto& c : st.contours)
    if (std::find(ph.begin(), ph.end(), c.phase) == ph.end()) ph.push_back(c.phase);
  if (ph.size() < 2) throw std::runtime_error(st.name + ": contours at fewer than two phases");
  std::sort(ph.begin(), ph.end(),
            [&](int a, int b) { return expert_volume_ml(st, a) > expert_volume_ml(st, b); });
  return {ph.front(), ph.back()};
}

/// Dice of our labels (one LabelVolume per phase) against one expert contour.
inline double contour_dice(const ExpertStudy& st, const std::vector<LabelVolume>& ours,
                           const ExpertContour& c) {
  const auto e = rasterise_px(c.pts, st.nx, st.ny);
  const LabelVolume& lv = ours.at(static_cast<std::size_t>(c.phase));
  const std::uint8_t* plane = lv.labels.data() + static_cast<std::size_t>(c.slice) * st.nx * st.ny;
  std::size_t both = 0, ne = 0, no = 0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    const bool a = e[i] != 0, b = plane[i] != 0;
    both += a && b;
    ne += a;
    no += b;
  }
  return ne + no ? 2.0 * static_cast<double>(both) / static_cast<double>(ne + no) : 1.0;
}

/// Our cavity volume (ml) of a phase: labelled voxels x voxel volume.
inline double label_volume_ml(const LabelVolume& lv) {
  std::size_t n = 0;
  for (std::uint8_t v : lv.labels) n += v != 0;
  return static_cast<double>(n) * lv.geom.spacing[0] * lv.geom.spacing[1] * lv.geom.spacing[2] /
         1000.0;
}

}  // namespace cathflow::test
