// Implementation of the DICOM-derived frame transforms (see frames.hpp for the conventions).
#include "nodes/registration/frames.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <stdexcept>

namespace cathflow::registration {

const std::vector<std::string>& patient_position_names() {
  static const std::vector<std::string> names{"HFS",  "FFS",  "HFP",  "FFP",
                                              "HFDL", "HFDR", "FFDL", "FFDR"};
  return names;
}

std::string_view to_string(PatientPosition p) {
  return patient_position_names()[static_cast<std::size_t>(p)];
}

std::optional<PatientPosition> patient_position_from_string(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  std::string up(s);
  std::transform(up.begin(), up.end(), up.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  const auto& names = patient_position_names();
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == up) return static_cast<PatientPosition>(i);
  return std::nullopt;
}

Mat4 patient_to_table_rotation(PatientPosition p) {
  // Images of the patient's left (x), posterior (y) and head (z) directions in table axes.
  Vec3 l, post, head;
  switch (p) {
    case PatientPosition::HFS:
      l = {1, 0, 0};
      post = {0, 1, 0};
      head = {0, 0, 1};
      break;
    case PatientPosition::FFS:
      l = {-1, 0, 0};
      post = {0, 1, 0};
      head = {0, 0, -1};
      break;
    case PatientPosition::HFP:
      l = {-1, 0, 0};
      post = {0, -1, 0};
      head = {0, 0, 1};
      break;
    case PatientPosition::FFP:
      l = {1, 0, 0};
      post = {0, -1, 0};
      head = {0, 0, -1};
      break;
    case PatientPosition::HFDL:
      l = {0, 1, 0};
      post = {-1, 0, 0};
      head = {0, 0, 1};
      break;
    case PatientPosition::HFDR:
      l = {0, -1, 0};
      post = {1, 0, 0};
      head = {0, 0, 1};
      break;
    case PatientPosition::FFDL:
      l = {0, 1, 0};
      post = {1, 0, 0};
      head = {0, 0, -1};
      break;
    case PatientPosition::FFDR:
      l = {0, -1, 0};
      post = {-1, 0, 0};
      head = {0, 0, -1};
      break;
  }
  return Mat4::from_axes(l, post, head, {0, 0, 0});
}

Transform index_to_patient_transform(const VolumeGeometry& g) {
  const Mat4& m = g.index_to_patient;
  for (int i = 0; i < 16; ++i)
    if (!std::isfinite(m.m[i]))
      throw std::invalid_argument("volume geometry: index_to_patient element (" +
                                  std::to_string(i / 4) + "," + std::to_string(i % 4) +
                                  ") is not finite");
  if (m(3, 0) != 0 || m(3, 1) != 0 || m(3, 2) != 0 || m(3, 3) != 1)
    throw std::invalid_argument(
        "volume geometry: index_to_patient's last row must be (0, 0, 0, 1), found (" +
        std::to_string(m(3, 0)) + ", " + std::to_string(m(3, 1)) + ", " + std::to_string(m(3, 2)) +
        ", " + std::to_string(m(3, 3)) + ")");
  Mat4 inv;
  if (!invert(m, inv))
    throw std::invalid_argument(
        "volume geometry: index_to_patient is singular (zero spacing or parallel axes)");
  return Transform{m, kFrameMriImage, kFramePatient};
}

Transform patient_to_table_transform(PatientPosition p, const Vec3& table_offset_mm,
                                     const std::string& to) {
  return Transform{Mat4::translation(table_offset_mm) * patient_to_table_rotation(p), kFramePatient,
                   to};
}

}  // namespace cathflow::registration
