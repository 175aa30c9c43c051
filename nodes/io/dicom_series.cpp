// nodes/io/dicom_series.cpp — scanning, assembling and loading DICOM cine series (see the header).
#include "nodes/io/dicom_series.hpp"

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcistrmb.h>
#include <dcmtk/dcmdata/dcmetinf.h>
#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcsequen.h>
#include <dcmtk/dcmdata/dcuid.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>
#include <sstream>
#include <stdexcept>

#include "core/sys/parallel.hpp"
#include "nodes/io/dicom_codecs.hpp"

namespace cathflow::io {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;

namespace {

// ---- small helpers ---------------------------------------------------------------------------

std::string fmt(double v, int prec = 6) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", prec, v);
  return b;
}

std::string list_some(const std::vector<std::string>& v, std::size_t max = 6) {
  std::string s;
  for (std::size_t i = 0; i < v.size() && i < max; ++i) s += (i ? ", " : "") + v[i];
  if (v.size() > max) s += ", ... (" + std::to_string(v.size()) + " in all)";
  return s;
}

bool get_str(DcmItem* it, const DcmTagKey& t, std::string& out, unsigned long pos = 0) {
  if (!it) return false;
  OFString s;
  if (it->findAndGetOFString(t, s, pos).bad()) return false;
  out = s.c_str();
  return true;
}

std::string str_or(DcmItem* it, const DcmTagKey& t, const std::string& def = {}) {
  std::string s;
  return get_str(it, t, s) ? s : def;
}

bool get_f64(DcmItem* it, const DcmTagKey& t, double& out, unsigned long pos = 0) {
  if (!it) return false;
  Float64 v = 0;
  if (it->findAndGetFloat64(t, v, pos).bad()) {
    // IS and other string VRs (NominalInterval and HeartRate are IS): parse the text.
    std::string s;
    if (!get_str(it, t, s, pos) || s.empty()) return false;
    try {
      std::size_t used = 0;
      v = std::stod(s, &used);
    } catch (...) {
      return false;
    }
  }
  if (!std::isfinite(v)) return false;
  out = v;
  return true;
}

bool get_int(DcmItem* it, const DcmTagKey& t, int& out) {
  if (!it) return false;
  Sint32 v = 0;
  if (it->findAndGetSint32(t, v).good()) {
    out = v;
    return true;
  }
  Uint16 u = 0;
  if (it->findAndGetUint16(t, u).good()) {
    out = u;
    return true;
  }
  std::string s;
  if (get_str(it, t, s)) {
    try {
      out = std::stoi(s);
      return true;
    } catch (...) {
    }
  }
  return false;
}

bool get_vec(DcmItem* it, const DcmTagKey& t, int n, double* out) {
  for (int i = 0; i < n; ++i)
    if (!get_f64(it, t, out[i], static_cast<unsigned long>(i))) return false;
  return true;
}

// HHMMSS.ffffff -> seconds of the day; -1 when unparseable.
double parse_tm(const std::string& s) {
  if (s.size() < 2) return -1;
  try {
    const double hh = std::stod(s.substr(0, 2));
    const double mm = s.size() >= 4 ? std::stod(s.substr(2, 2)) : 0;
    const double ss = s.size() >= 6 ? std::stod(s.substr(4)) : 0;
    return hh * 3600 + mm * 60 + ss;
  } catch (...) {
    return -1;
  }
}

// YYYYMMDDHHMMSS.ffffff -> seconds of the day (date ignored); -1 when unparseable.
double parse_dt(const std::string& s) {
  return s.size() >= 10 ? parse_tm(s.substr(8)) : -1;
}

DcmItem* group_item(DcmItem* per_frame, DcmItem* shared, const DcmTagKey& seq) {
  DcmItem* out = nullptr;
  if (per_frame && per_frame->findAndGetSequenceItem(seq, out, 0).good() && out) return out;
  out = nullptr;
  if (shared && shared->findAndGetSequenceItem(seq, out, 0).good() && out) return out;
  return nullptr;
}

bool is_image_object(DcmDataset* ds) {
  if (!ds->tagExists(DCM_PixelData) && !ds->tagExists(DCM_FloatPixelData) &&
      !ds->tagExists(DCM_DoubleFloatPixelData))
    return false;
  int r = 0, c = 0;
  return get_int(ds, DCM_Rows, r) && get_int(ds, DCM_Columns, c) && r > 0 && c > 0;
}

// Header records of one parsed file.
std::vector<DicomFrame> frames_of(DcmFileFormat& ff, const std::string& name, bool* non_image) {
  DcmDataset* ds = ff.getDataset();
  DcmMetaInfo* meta = ff.getMetaInfo();
  if (non_image) *non_image = false;
  if (!is_image_object(ds)) {
    if (non_image) *non_image = true;
    return {};
  }
  DicomFrame base;
  base.file = name;
  base.transfer_syntax = str_or(meta, DCM_TransferSyntaxUID);
  if (base.transfer_syntax.empty())
    base.transfer_syntax = DcmXfer(ds->getOriginalXfer()).getXferID();
  base.sop_class_uid = str_or(ds, DCM_SOPClassUID);
  base.sop_uid = str_or(ds, DCM_SOPInstanceUID);
  base.series_uid = str_or(ds, DCM_SeriesInstanceUID);
  base.study_uid = str_or(ds, DCM_StudyInstanceUID);
  base.frame_of_reference_uid = str_or(ds, DCM_FrameOfReferenceUID);
  base.modality = str_or(ds, DCM_Modality);
  base.manufacturer = str_or(ds, DCM_Manufacturer);
  base.series_description = str_or(ds, DCM_SeriesDescription);
  base.patient_position = str_or(ds, DCM_PatientPosition);
  base.patient_name = str_or(ds, DCM_PatientName);
  base.patient_id = str_or(ds, DCM_PatientID);
  base.study_date = str_or(ds, DCM_StudyDate);
  base.study_description = str_or(ds, DCM_StudyDescription);
  base.has_series_number = get_int(ds, DCM_SeriesNumber, base.series_number);
  get_int(ds, DCM_InstanceNumber, base.instance_number);
  get_int(ds, DCM_Rows, base.rows);
  get_int(ds, DCM_Columns, base.cols);
  get_f64(ds, DCM_SliceThickness, base.slice_thickness);
  get_f64(ds, DCM_SpacingBetweenSlices, base.spacing_between_slices);
  get_f64(ds, DCM_NominalInterval, base.nominal_interval_ms);
  get_int(ds, DCM_CardiacNumberOfImages, base.cardiac_number_of_images);
  get_f64(ds, DCM_HeartRate, base.heart_rate_bpm);
  get_int(ds, DCM_TemporalPositionIdentifier, base.temporal_position);
  std::string t;
  if (get_str(ds, DCM_AcquisitionTime, t))
    base.acquisition_time_s = parse_tm(t);
  else if (get_str(ds, DCM_AcquisitionDateTime, t))
    base.acquisition_time_s = parse_dt(t);
  get_f64(ds, DCM_RescaleSlope, base.rescale_slope);
  get_f64(ds, DCM_RescaleIntercept, base.rescale_intercept);
  if (base.rescale_slope == 0) base.rescale_slope = 1;

  int nframes = 1;
  get_int(ds, DCM_NumberOfFrames, nframes);
  if (nframes < 1) nframes = 1;
  DcmItem* shared = nullptr;
  ds->findAndGetSequenceItem(DCM_SharedFunctionalGroupsSequence, shared, 0);
  DcmSequenceOfItems* per_frame = nullptr;
  ds->findAndGetSequence(DCM_PerFrameFunctionalGroupsSequence, per_frame);
  // Functional groups only count when they hold something: OsiriX exports classic MR Image
  // Storage objects with a Per-Frame Functional Groups Sequence of one empty item and all geometry
  // at the top level (Sunnybrook). A shared item or per-frame sequence with no attribute in any of
  // its items is ignored.
  if (shared && shared->card() == 0) shared = nullptr;
  if (per_frame) {
    bool holds = false;
    for (unsigned long i = 0; i < per_frame->card() && !holds; ++i)
      if (DcmItem* it = per_frame->getItem(i); it && it->card() > 0) holds = true;
    if (!holds) per_frame = nullptr;
  }
  const bool enhanced = shared || per_frame;

  std::vector<DicomFrame> out;
  if (!enhanced) {
    double v[6];
    base.has_position = get_vec(ds, DCM_ImagePositionPatient, 3, v);
    if (base.has_position) base.ipp = {v[0], v[1], v[2]};
    base.has_orientation = get_vec(ds, DCM_ImageOrientationPatient, 6, v);
    if (base.has_orientation) {
      base.row_dir = {v[0], v[1], v[2]};
      base.col_dir = {v[3], v[4], v[5]};
    }
    base.has_spacing = get_vec(ds, DCM_PixelSpacing, 2, v) && v[0] > 0 && v[1] > 0;
    if (base.has_spacing) {
      base.row_spacing = v[0];
      base.col_spacing = v[1];
    }
    base.has_trigger = get_f64(ds, DCM_TriggerTime, base.trigger_ms);
    // A classic multi-frame file without functional groups: frames share the geometry.
    base.frames_in_file = nframes;
    for (int f = 0; f < nframes; ++f) {
      DicomFrame fr = base;
      fr.frame = f;
      out.push_back(fr);
    }
    return out;
  }
  base.enhanced = true;
  base.frames_in_file = nframes;
  for (int f = 0; f < nframes; ++f) {
    DicomFrame fr = base;
    fr.frame = f;
    DcmItem* pf = per_frame ? per_frame->getItem(static_cast<unsigned long>(f)) : nullptr;
    double v[6];
    if (DcmItem* g = group_item(pf, shared, DCM_PlanePositionSequence)) {
      fr.has_position = get_vec(g, DCM_ImagePositionPatient, 3, v);
      if (fr.has_position) fr.ipp = {v[0], v[1], v[2]};
    }
    if (DcmItem* g = group_item(pf, shared, DCM_PlaneOrientationSequence)) {
      fr.has_orientation = get_vec(g, DCM_ImageOrientationPatient, 6, v);
      if (fr.has_orientation) {
        fr.row_dir = {v[0], v[1], v[2]};
        fr.col_dir = {v[3], v[4], v[5]};
      }
    }
    if (DcmItem* g = group_item(pf, shared, DCM_PixelMeasuresSequence)) {
      fr.has_spacing = get_vec(g, DCM_PixelSpacing, 2, v) && v[0] > 0 && v[1] > 0;
      if (fr.has_spacing) {
        fr.row_spacing = v[0];
        fr.col_spacing = v[1];
      }
      get_f64(g, DCM_SliceThickness, fr.slice_thickness);
      get_f64(g, DCM_SpacingBetweenSlices, fr.spacing_between_slices);
    }
    if (DcmItem* g = group_item(pf, shared, DCM_CardiacSynchronizationSequence)) {
      fr.has_trigger = get_f64(g, DCM_NominalCardiacTriggerDelayTime, fr.trigger_ms);
      fr.trigger_tag = "NominalCardiacTriggerDelayTime (0020,9153)";
      double rr = 0;
      if (get_f64(g, DCM_RRIntervalTimeNominal, rr) && rr > 0) fr.nominal_interval_ms = rr;
    }
    if (!fr.has_trigger && get_f64(ds, DCM_TriggerTime, fr.trigger_ms)) fr.has_trigger = true;
    // Geometry a frame's groups lack is taken from the top level, where some exporters leave it.
    if (!fr.has_position && get_vec(ds, DCM_ImagePositionPatient, 3, v)) {
      fr.has_position = true;
      fr.ipp = {v[0], v[1], v[2]};
    }
    if (!fr.has_orientation && get_vec(ds, DCM_ImageOrientationPatient, 6, v)) {
      fr.has_orientation = true;
      fr.row_dir = {v[0], v[1], v[2]};
      fr.col_dir = {v[3], v[4], v[5]};
    }
    if (!fr.has_spacing && get_vec(ds, DCM_PixelSpacing, 2, v) && v[0] > 0 && v[1] > 0) {
      fr.has_spacing = true;
      fr.row_spacing = v[0];
      fr.col_spacing = v[1];
    }
    if (DcmItem* g = group_item(pf, shared, DCM_FrameContentSequence)) {
      fr.dimension_index.clear();
      for (unsigned long k = 0;; ++k) {
        Uint32 d = 0;
        if (g->findAndGetUint32(DCM_DimensionIndexValues, d, k).bad()) break;
        fr.dimension_index.push_back(static_cast<int>(d));
      }
      get_int(g, DCM_TemporalPositionIndex, fr.temporal_position);
      std::string dt;
      if (get_str(g, DCM_FrameAcquisitionDateTime, dt)) fr.acquisition_time_s = parse_dt(dt);
    }
    if (DcmItem* g = group_item(pf, shared, DCM_PixelValueTransformationSequence)) {
      get_f64(g, DCM_RescaleSlope, fr.rescale_slope);
      get_f64(g, DCM_RescaleIntercept, fr.rescale_intercept);
      if (fr.rescale_slope == 0) fr.rescale_slope = 1;
    }
    out.push_back(fr);
  }
  return out;
}

// Whether a file starts like DICOM: "DICM" at 128, or a raw dataset starting with a group 0x0008
// (or 0x0002) tag in little or big endian.
bool looks_like_dicom(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  unsigned char b[132] = {};
  f.read(reinterpret_cast<char*>(b), sizeof b);
  const auto n = f.gcount();
  if (n >= 132 && b[128] == 'D' && b[129] == 'I' && b[130] == 'C' && b[131] == 'M') return true;
  if (n >= 8) {
    const int g_le = b[0] | (b[1] << 8), g_be = (b[0] << 8) | b[1];
    if (g_le == 0x0008 || g_le == 0x0002 || g_be == 0x0008) return true;
  }
  return false;
}

bool is_dicomdir(DcmFileFormat& ff) {
  return str_or(ff.getMetaInfo(), DCM_MediaStorageSOPClassUID) ==
             UID_MediaStorageDirectoryStorage ||
         ff.getDataset()->tagExists(DCM_DirectoryRecordSequence);
}

// Image files referenced by a DICOMDIR (ReferencedFileID components joined under its folder).
std::vector<fs::path> dicomdir_files(DcmFileFormat& ff, const fs::path& dir_file) {
  std::vector<fs::path> out;
  DcmSequenceOfItems* seq = nullptr;
  if (ff.getDataset()->findAndGetSequence(DCM_DirectoryRecordSequence, seq).bad() || !seq)
    return out;
  const fs::path root = dir_file.parent_path();
  for (unsigned long i = 0; i < seq->card(); ++i) {
    DcmItem* it = seq->getItem(i);
    OFString comp;
    fs::path rel;
    bool any = false;
    for (unsigned long k = 0; it->findAndGetOFString(DCM_ReferencedFileID, comp, k).good(); ++k) {
      rel /= comp.c_str();
      any = true;
    }
    if (!any) continue;
    fs::path p = root / rel;
    if (!fs::exists(p)) {  // media file IDs are upper case; the copy may be lower case
      std::string lower = rel.string();
      std::transform(lower.begin(), lower.end(), lower.begin(), ::tolower);
      if (fs::exists(root / lower)) p = root / lower;
    }
    out.push_back(p);
  }
  return out;
}

}  // namespace

// ---- scanning --------------------------------------------------------------------------------

std::vector<DicomFrame> parse_dicom_buffer(const void* data, std::size_t size,
                                           const std::string& name, bool* non_image) {
  DcmInputBufferStream in;
  in.setBuffer(data, static_cast<offile_off_t>(size));
  in.setEos();
  DcmFileFormat ff;
  ff.transferInit();
  const OFCondition c = ff.read(in, EXS_Unknown, EGL_noChange, DCM_MaxReadLength);
  ff.transferEnd();
  if (c.bad()) throw std::runtime_error(name + ": not readable as DICOM: " + c.text());
  return frames_of(ff, name, non_image);
}

DicomScan scan_dicom(const fs::path& input, const DicomScanOptions& opt) {
  DicomScan scan;
  std::error_code ec;
  if (!fs::exists(input, ec))
    throw std::runtime_error("DICOM input " + input.string() + " does not exist");
  std::vector<fs::path> files;
  if (fs::is_directory(input, ec)) {
    scan.input_kind = "folder";
    for (auto it = fs::recursive_directory_iterator(
             input, fs::directory_options::skip_permission_denied, ec);
         it != fs::recursive_directory_iterator(); it.increment(ec)) {
      if (ec) break;
      if (it->is_regular_file(ec)) files.push_back(it->path());
    }
    std::sort(files.begin(), files.end());
  } else {
    scan.input_kind = "file";
    files.push_back(input);
  }
  // A DICOMDIR (given directly, or found in the folder) replaces a blind walk by its references.
  for (const fs::path& f : files) {
    std::string up = f.filename().string();
    std::transform(up.begin(), up.end(), up.begin(), ::toupper);
    if (up != "DICOMDIR") continue;
    DcmFileFormat ff;
    if (ff.loadFile(f.c_str()).good() && is_dicomdir(ff)) {
      auto refs = dicomdir_files(ff, f);
      if (!refs.empty()) {
        files = std::move(refs);
        scan.input_kind = "DICOMDIR";
      }
    }
    break;
  }
  std::vector<std::vector<DicomFrame>> per_file(files.size());
  std::vector<int> status(files.size(), 0);  // 0 image, 1 non-image, 2 not DICOM, 3 unreadable
  std::vector<std::string> why(files.size());
  cathflow::sys::parallel_for(std::size_t(0), files.size(), [&](std::size_t i) {
    const fs::path& f = files[i];
    if (!looks_like_dicom(f)) {
      status[i] = 2;
      return;
    }
    auto keep = std::make_shared<DcmFileFormat>();
    DcmFileFormat& ff = *keep;
    const OFCondition c = ff.loadFile(f.c_str(), EXS_Unknown, EGL_noChange, 4096, ERM_autoDetect);
    if (c.bad()) {
      status[i] = 3;
      why[i] = c.text();
      return;
    }
    if (is_dicomdir(ff)) {
      status[i] = 1;
      return;
    }
    bool non_image = false;
    try {
      per_file[i] = frames_of(ff, f.string(), &non_image);
      if (opt.keep_datasets)
        for (auto& fr : per_file[i]) fr.dataset = keep;
    } catch (const std::exception& e) {
      status[i] = 3;
      why[i] = e.what();
      return;
    }
    if (non_image) {
      status[i] = 1;
      return;
    }
    // Native pixel data shorter than rows x columns x frames x bytes is a truncated file.
    const DicomFrame& fr = per_file[i].front();
    DcmElement* px = nullptr;
    if (ff.getDataset()->findAndGetElement(DCM_PixelData, px).good() && px) {
      Uint16 bits = 0;
      ff.getDataset()->findAndGetUint16(DCM_BitsAllocated, bits);
      Uint16 spp = 1;
      ff.getDataset()->findAndGetUint16(DCM_SamplesPerPixel, spp);
      const Uint32 len = px->getLengthField();
      const DcmXfer x(ff.getDataset()->getOriginalXfer());
      if (!x.isEncapsulated() && len != DCM_UndefinedLength && bits > 0) {
        const double need = double(fr.rows) * fr.cols * fr.frames_in_file * spp * bits / 8.0;
        if (len + 1 < need) {
          status[i] = 3;
          why[i] = "pixel data holds " + std::to_string(len) + " bytes, " + fmt(need, 12) +
                   " expected for " + std::to_string(fr.rows) + "x" + std::to_string(fr.cols) +
                   "x" + std::to_string(fr.frames_in_file) + " at " + std::to_string(bits) +
                   " bits";
        }
      }
    }
  });
  for (std::size_t i = 0; i < files.size(); ++i) {
    scan.files.push_back(files[i].string());
    if (status[i] == 2) ++scan.not_dicom;
    if (status[i] == 0) {
      for (auto& fr : per_file[i]) scan.frames.push_back(std::move(fr));
    } else if (status[i] == 1) {
      ++scan.non_image;
      scan.non_image_files.push_back(files[i].string());
    } else if (status[i] == 3) {
      ++scan.unreadable;
      const std::string msg =
          files[i].string() + ": corrupt or truncated DICOM file (" + why[i] + ")";
      if (opt.strict) throw std::runtime_error(msg);
      scan.warnings.push_back(msg + "; skipped");
    }
  }
  if (scan.frames.empty() && scan.non_image == 0 && scan.unreadable == 0)
    throw std::runtime_error("DICOM input " + input.string() + ": no DICOM file found (" +
                             std::to_string(files.size()) + " files examined)");
  return scan;
}

// ---- assembly --------------------------------------------------------------------------------

std::vector<int> AssembledSeries::frames_per_slice() const {
  std::vector<int> n(slice_positions.size(), 0);
  for (const auto& ph : grid)
    for (std::size_t s = 0; s < ph.size(); ++s) n[s] += ph[s] >= 0;
  return n;
}

std::vector<int> AssembledSeries::frames_per_phase() const {
  std::vector<int> n;
  for (const auto& ph : grid)
    n.push_back(
        static_cast<int>(std::count_if(ph.begin(), ph.end(), [](int i) { return i >= 0; })));
  return n;
}

bool AssembledSeries::complete() const {
  if (grid.empty() || !errors.empty()) return false;
  for (const auto& ph : grid)
    for (int i : ph)
      if (i < 0) return false;
  return true;
}

VolumeGeometry AssembledSeries::geometry(const std::vector<int>& slices_in) const {
  std::vector<int> slices = slices_in;
  if (slices.empty()) {
    slices.resize(slice_positions.size());
    std::iota(slices.begin(), slices.end(), 0);
  }
  VolumeGeometry g;
  g.size = {cols, rows, static_cast<int>(slices.size())};
  Vec3 step;
  if (slices.size() >= 2) {
    step = (slice_ipp[slices.back()] - slice_ipp[slices.front()]) / double(slices.size() - 1);
  } else {
    double t = 0;
    if (!frames.empty())
      t = frames.front().spacing_between_slices > 0 ? frames.front().spacing_between_slices
                                                    : frames.front().slice_thickness;
    if (slice_step_mm > 0 && slice_positions.size() >= 2) t = slice_step_mm;
    if (!(t > 0)) t = 1;
    step = normal * t;
  }
  g.spacing = {col_spacing, row_spacing, norm(step)};
  g.index_to_patient = Mat4::from_axes(row_dir * col_spacing, col_dir * row_spacing, step,
                                       slices.empty() ? Vec3{} : slice_ipp[slices.front()]);
  return g;
}

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

void assemble_one(AssembledSeries& s) {
  auto& F = s.frames;
  const DicomFrame& f0 = F.front();
  s.series_uid = f0.series_uid;
  s.series_description = f0.series_description;
  s.modality = f0.modality;
  s.manufacturer = f0.manufacturer;
  s.patient_position = f0.patient_position;
  s.study_uid = f0.study_uid;
  s.sop_class_uid = f0.sop_class_uid;
  s.transfer_syntax = f0.transfer_syntax;
  s.series_number = f0.series_number;
  s.patient_name = f0.patient_name;
  s.patient_id = f0.patient_id;
  s.study_date = f0.study_date;
  s.study_description = f0.study_description;
  s.enhanced = f0.enhanced;
  s.rows = f0.rows;
  s.cols = f0.cols;
  {
    std::vector<double> rr, hr;
    for (const auto& f : F) {
      if (f.nominal_interval_ms > 0) rr.push_back(f.nominal_interval_ms);
      if (f.heart_rate_bpm > 0) hr.push_back(f.heart_rate_bpm);
      s.cardiac_number_of_images = std::max(s.cardiac_number_of_images, f.cardiac_number_of_images);
    }
    s.nominal_interval_ms = median(rr);
    s.heart_rate_bpm = median(hr);
  }

  // Geometry tags present?
  std::vector<std::string> no_pos, no_ori, no_sp;
  for (const auto& f : F) {
    const std::string who =
        f.file + (f.frames_in_file > 1 ? " frame " + std::to_string(f.frame + 1) : "");
    if (!f.has_position) no_pos.push_back(who);
    if (!f.has_orientation) no_ori.push_back(who);
    if (!f.has_spacing) no_sp.push_back(who);
  }
  const std::string where = f0.enhanced ? " (in the Plane Position / Plane Orientation / Pixel "
                                          "Measures functional groups)"
                                        : "";
  if (!no_pos.empty())
    s.errors.push_back("missing ImagePositionPatient (0020,0032)" + where + " in " +
                       std::to_string(no_pos.size()) + " of " + std::to_string(F.size()) +
                       " images: " + list_some(no_pos));
  if (!no_ori.empty())
    s.errors.push_back("missing ImageOrientationPatient (0020,0037)" + where + " in " +
                       std::to_string(no_ori.size()) + " of " + std::to_string(F.size()) +
                       " images: " + list_some(no_ori));
  if (!no_sp.empty())
    s.errors.push_back("missing PixelSpacing (0028,0030)" + where + " in " +
                       std::to_string(no_sp.size()) + " of " + std::to_string(F.size()) +
                       " images: " + list_some(no_sp));
  // Matrix size.
  {
    std::map<std::pair<int, int>, std::vector<std::string>> sizes;
    for (const auto& f : F) sizes[{f.rows, f.cols}].push_back(f.file);
    if (sizes.size() > 1) {
      std::string m = "images of different sizes (Rows x Columns):";
      for (const auto& [k, v] : sizes)
        m += " " + std::to_string(k.first) + "x" + std::to_string(k.second) + " in " +
             std::to_string(v.size()) + " files (e.g. " + v.front() + ");";
      s.errors.push_back(m);
    }
  }
  if (!no_pos.empty() || !no_ori.empty() || !no_sp.empty()) return;  // cannot sort

  // Orientation and spacing agree?
  auto unit = [](Vec3 v) { return normalized(v); };
  s.row_dir = unit(f0.row_dir);
  s.col_dir = unit(f0.col_dir);
  if (std::abs(dot(s.row_dir, s.col_dir)) > 1e-3 || norm(f0.row_dir) < 0.5 ||
      norm(f0.col_dir) < 0.5) {
    s.errors.push_back("ImageOrientationPatient (0020,0037) of " + f0.file +
                       " is not two orthogonal unit vectors");
    return;
  }
  s.normal = normalized(cross(s.row_dir, s.col_dir));
  s.row_spacing = f0.row_spacing;
  s.col_spacing = f0.col_spacing;
  {
    std::vector<std::string> other_ori, other_sp;
    for (const auto& f : F) {
      if (dot(unit(f.row_dir), s.row_dir) < 0.9999 || dot(unit(f.col_dir), s.col_dir) < 0.9999)
        other_ori.push_back(f.file + " [" + fmt(f.row_dir.x, 4) + "\\" + fmt(f.row_dir.y, 4) +
                            "\\" + fmt(f.row_dir.z, 4) + "\\" + fmt(f.col_dir.x, 4) + "\\" +
                            fmt(f.col_dir.y, 4) + "\\" + fmt(f.col_dir.z, 4) + "]");
      if (std::abs(f.row_spacing - s.row_spacing) > 1e-4 * s.row_spacing ||
          std::abs(f.col_spacing - s.col_spacing) > 1e-4 * s.col_spacing)
        other_sp.push_back(f.file + " [" + fmt(f.row_spacing) + "\\" + fmt(f.col_spacing) + "]");
    }
    if (!other_ori.empty())
      s.errors.push_back("mixed orientations: ImageOrientationPatient (0020,0037) of " + f0.file +
                         " is [" + fmt(s.row_dir.x, 4) + "\\" + fmt(s.row_dir.y, 4) + "\\" +
                         fmt(s.row_dir.z, 4) + "\\" + fmt(s.col_dir.x, 4) + "\\" +
                         fmt(s.col_dir.y, 4) + "\\" + fmt(s.col_dir.z, 4) + "] but differs in " +
                         std::to_string(other_ori.size()) + " images: " + list_some(other_ori));
    if (!other_sp.empty())
      s.errors.push_back("mixed PixelSpacing (0028,0030): " + f0.file + " has [" +
                         fmt(s.row_spacing) + "\\" + fmt(s.col_spacing) + "] but " +
                         std::to_string(other_sp.size()) +
                         " images differ: " + list_some(other_sp));
    if (!other_ori.empty()) return;
  }

  // Slice positions along the normal.
  const std::size_t n = F.size();
  std::vector<double> pos(n);
  for (std::size_t i = 0; i < n; ++i) pos[i] = dot(s.normal, F[i].ipp);
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return pos[a] < pos[b]; });
  const double tol = 0.01;  // mm: frames closer than this along the normal share a slice
  std::vector<std::vector<std::size_t>> slices;
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = order[k];
    if (slices.empty() || pos[i] - pos[slices.back().front()] > tol) slices.push_back({});
    slices.back().push_back(i);
  }
  for (const auto& sl : slices) {
    s.slice_positions.push_back(pos[sl.front()]);
    s.slice_ipp.push_back(F[sl.front()].ipp);
    for (std::size_t i : sl)
      if (norm(F[i].ipp - F[sl.front()].ipp) > 0.05) {
        s.warnings.push_back("images at slice position " + fmt(pos[i]) +
                             " mm are shifted in-plane: " + F[sl.front()].file + " and " +
                             F[i].file + " differ by " + fmt(norm(F[i].ipp - F[sl.front()].ipp)) +
                             " mm");
        break;
      }
  }
  const std::size_t ns = slices.size();
  if (ns >= 2) {
    std::vector<double> gaps;
    for (std::size_t k = 0; k + 1 < ns; ++k)
      gaps.push_back(s.slice_positions[k + 1] - s.slice_positions[k]);
    const double mean = (s.slice_positions.back() - s.slice_positions.front()) / double(ns - 1);
    s.slice_step_mm = mean;
    const auto [mn, mx] = std::minmax_element(gaps.begin(), gaps.end());
    if (*mx - *mn > std::max(0.01, 0.01 * mean)) {
      std::string g;
      for (std::size_t k = 0; k < gaps.size(); ++k) g += (k ? ", " : "") + fmt(gaps[k], 5);
      s.warnings.push_back(
          "non-uniform slice spacing: gaps between consecutive slice positions are " + g +
          " mm (volumes use the mean, " + fmt(mean, 5) + " mm)");
    }
  }

  // Phases.
  std::size_t with_trigger = 0;
  for (const auto& f : F) with_trigger += f.has_trigger;
  std::vector<double> key(n, 0);    // the phase key of each frame (ms, or a rank)
  std::vector<double> shown(n, 0);  // the trigger time reported for the frame
  bool by_rank = false;
  if (with_trigger == 0) {
    std::size_t most = 0;
    for (const auto& sl : slices) most = std::max(most, sl.size());
    if (most <= 1) {
      s.phase_source = "single phase (no " + f0.trigger_tag + ")";
    } else {
      bool tp = true;
      for (const auto& f : F) tp = tp && f.temporal_position >= 0;
      if (tp) {
        for (std::size_t i = 0; i < n; ++i) key[i] = F[i].temporal_position;
        s.phase_source = "TemporalPositionIdentifier (0020,0100) (no " + f0.trigger_tag + ")";
      } else {
        by_rank = true;
        s.phase_source = "acquisition order (no " + f0.trigger_tag + ")";
        s.warnings.push_back("several images per slice position but no " + f0.trigger_tag +
                             ": phases follow the acquisition order");
      }
    }
  } else if (with_trigger < n) {
    std::vector<std::string> miss;
    for (const auto& f : F)
      if (!f.has_trigger) miss.push_back(f.file);
    s.errors.push_back(f0.trigger_tag + " missing in " + std::to_string(miss.size()) + " of " +
                       std::to_string(n) + " images: " + list_some(miss));
    return;
  } else {
    for (std::size_t i = 0; i < n; ++i) key[i] = shown[i] = F[i].trigger_ms;
    s.phase_source = f0.trigger_tag;
    double rr = s.nominal_interval_ms;
    std::string rr_from = "NominalInterval (0018,1062)";
    if (!(rr > 0) && s.heart_rate_bpm > 0) {
      rr = 60000.0 / s.heart_rate_bpm;
      rr_from = "HeartRate (0018,1088)";
    }
    const double tmax = *std::max_element(key.begin(), key.end());
    const bool cumulative = rr > 0 ? tmax > 1.05 * rr : tmax > 2500.0;
    if (cumulative) {
      // Trigger times count from the first trigger of the acquisition, not within the cycle.
      bool mod_ok = rr > 0;
      if (mod_ok) {
        std::vector<double> m(n);
        for (std::size_t i = 0; i < n; ++i) m[i] = std::fmod(key[i], rr);
        for (const auto& sl : slices) {
          std::vector<double> ks;
          for (std::size_t i : sl) ks.push_back(m[i]);
          std::sort(ks.begin(), ks.end());
          for (std::size_t k = 1; k < ks.size(); ++k)
            if (ks[k] - ks[k - 1] < 1.0) mod_ok = false;
        }
        if (mod_ok) {
          for (std::size_t i = 0; i < n; ++i) key[i] = shown[i] = m[i];
          s.phase_source = "position within the cycle: " + f0.trigger_tag +
                           " modulo the RR interval " + fmt(rr) + " ms from " + rr_from +
                           " (trigger times count from the first trigger, up to " + fmt(tmax) +
                           " ms)";
        }
      }
      if (!mod_ok) {
        by_rank = true;
        s.phase_source =
            "acquisition order within each slice (" + f0.trigger_tag +
            " counts from the first trigger, up to " + fmt(tmax) + " ms" +
            (rr > 0 ? ", and its position within the " + fmt(rr) + " ms cycle is ambiguous"
                    : ", RR interval unknown") +
            ")";
      }
      s.warnings.push_back("trigger times exceed one cardiac cycle; phases taken from the " +
                           s.phase_source);
    }
  }
  if (by_rank) {
    for (const auto& sl : slices) {
      std::vector<std::size_t> o(sl.begin(), sl.end());
      std::sort(o.begin(), o.end(), [&](std::size_t a, std::size_t b) {
        if (F[a].acquisition_time_s != F[b].acquisition_time_s && F[a].acquisition_time_s >= 0 &&
            F[b].acquisition_time_s >= 0)
          return F[a].acquisition_time_s < F[b].acquisition_time_s;
        if (F[a].has_trigger && F[a].trigger_ms != F[b].trigger_ms)
          return F[a].trigger_ms < F[b].trigger_ms;
        return F[a].instance_number < F[b].instance_number;
      });
      const double t0 = F[o.front()].has_trigger ? F[o.front()].trigger_ms : 0;
      for (std::size_t r = 0; r < o.size(); ++r) {
        key[o[r]] = static_cast<double>(r);
        shown[o[r]] = F[o[r]].has_trigger ? F[o[r]].trigger_ms - t0 : 0;
      }
    }
  }

  // Reference phases: the slice with the most distinct keys.
  std::size_t ref = 0;
  for (std::size_t k = 0; k < ns; ++k)
    if (slices[k].size() > slices[ref].size()) ref = k;
  std::vector<double> ref_keys;
  for (std::size_t i : slices[ref]) ref_keys.push_back(key[i]);
  std::sort(ref_keys.begin(), ref_keys.end());
  {  // duplicates within the reference slice collapse to one key
    std::vector<double> u;
    for (double k : ref_keys)
      if (u.empty() || k - u.back() > 1e-6) u.push_back(k);
    ref_keys = u;
  }
  double min_gap = 1e30;
  for (std::size_t k = 1; k < ref_keys.size(); ++k)
    min_gap = std::min(min_gap, ref_keys[k] - ref_keys[k - 1]);
  const double match_tol = ref_keys.size() > 1 ? 0.45 * min_gap : 1e30;
  const std::size_t np = ref_keys.size();
  s.grid.assign(np, std::vector<int>(ns, -1));
  bool all_same_count = true;
  for (const auto& sl : slices) all_same_count = all_same_count && sl.size() == np;
  std::vector<std::string> dup, unmatched;
  for (std::size_t k = 0; k < ns; ++k) {
    std::vector<std::size_t> sl(slices[k].begin(), slices[k].end());
    std::sort(sl.begin(), sl.end(), [&](std::size_t a, std::size_t b) { return key[a] < key[b]; });
    for (std::size_t r = 0; r < sl.size(); ++r) {
      const std::size_t i = sl[r];
      std::size_t p = 0;
      if (all_same_count && !by_rank) {
        p = r;  // same count everywhere: rank within the slice (robust to per-slice jitter)
        // ...unless two frames share a key (a duplicate), then match by value to flag it
        if ((r > 0 && key[sl[r - 1]] == key[i]) || (r + 1 < sl.size() && key[sl[r + 1]] == key[i]))
          p = static_cast<std::size_t>(std::min_element(ref_keys.begin(), ref_keys.end(),
                                                        [&](double a, double b) {
                                                          return std::abs(a - key[i]) <
                                                                 std::abs(b - key[i]);
                                                        }) -
                                       ref_keys.begin());
      } else {
        p = static_cast<std::size_t>(std::min_element(ref_keys.begin(), ref_keys.end(),
                                                      [&](double a, double b) {
                                                        return std::abs(a - key[i]) <
                                                               std::abs(b - key[i]);
                                                      }) -
                                     ref_keys.begin());
        if (std::abs(ref_keys[p] - key[i]) > match_tol) {
          unmatched.push_back(F[i].file + " (" + fmt(shown[i]) + " ms at slice position " +
                              fmt(pos[i]) + " mm)");
          continue;
        }
      }
      int& cell = s.grid[p][k];
      if (cell >= 0) {
        dup.push_back(F[static_cast<std::size_t>(cell)].file + " and " + F[i].file +
                      " (slice position " + fmt(pos[i]) + " mm, " +
                      (with_trigger ? fmt(shown[i]) + " ms" : "no trigger time") + ")");
        continue;
      }
      cell = static_cast<int>(i);
    }
  }
  if (!dup.empty())
    s.errors.push_back("duplicate positions: " + std::to_string(dup.size()) +
                       " pairs of images share a slice position and a phase: " + list_some(dup, 4));
  if (!unmatched.empty())
    s.errors.push_back(std::to_string(unmatched.size()) +
                       " images have a trigger time that matches no phase of the "
                       "slice with the most phases: " +
                       list_some(unmatched, 4));
  // Per-phase trigger times: the mean over the frames of the phase when every slice has every
  // phase; otherwise the times of the slice with the most phases (the reference).
  for (std::size_t p = 0; p < np; ++p) {
    double sum = 0;
    int cnt = 0;
    for (int i : s.grid[p])
      if (i >= 0) {
        sum += shown[static_cast<std::size_t>(i)];
        ++cnt;
      }
    const int r = s.grid[p][ref];
    s.phase_trigger_ms.push_back(!all_same_count && r >= 0 ? shown[static_cast<std::size_t>(r)]
                                                           : (cnt ? sum / cnt : 0));
  }
  if (all_same_count && !by_rank && np > 1 && with_trigger) {
    double worst = 0;
    for (std::size_t p = 0; p < np; ++p)
      for (int i : s.grid[p])
        if (i >= 0)
          worst =
              std::max(worst, std::abs(shown[static_cast<std::size_t>(i)] - s.phase_trigger_ms[p]));
    if (worst > 0.25 * min_gap)
      s.warnings.push_back("trigger times of a phase differ between slices by up to " + fmt(worst) +
                           " ms (phases matched by order within each slice)");
  }
  // Incomplete phases.
  const auto per_slice = s.frames_per_slice();
  bool incomplete = false;
  for (int c : per_slice) incomplete = incomplete || c != static_cast<int>(np);
  if (incomplete) {
    std::string m = "phases with different slice counts: " + std::to_string(np) +
                    " phases (from slice " + std::to_string(ref + 1) + " of " + std::to_string(ns) +
                    "); ";
    for (std::size_t k = 0; k < ns; ++k) {
      if (per_slice[k] == static_cast<int>(np)) continue;
      std::string have;
      for (std::size_t p = 0; p < np; ++p)
        if (s.grid[p][k] >= 0) have += (have.empty() ? "" : ",") + std::to_string(p);
      m += "slice " + std::to_string(k + 1) + " (position " + fmt(s.slice_positions[k]) +
           " mm) has " + std::to_string(per_slice[k]) + " of them (phases " + have + "); ";
    }
    const auto per_phase = s.frames_per_phase();
    std::string counts;
    for (std::size_t p = 0; p < np; ++p) counts += (p ? "," : "") + std::to_string(per_phase[p]);
    m += "slices per phase: " + counts +
         ". Choose one slice (param `slice`) to use its 2-D + time data";
    s.errors.push_back(m);
  }
  if (s.cardiac_number_of_images > 0 && static_cast<int>(np) != s.cardiac_number_of_images &&
      np > 1)
    s.warnings.push_back("found " + std::to_string(np) +
                         " phases but CardiacNumberOfImages (0018,1090) says " +
                         std::to_string(s.cardiac_number_of_images));
}

}  // namespace

std::vector<AssembledSeries> assemble_series(std::vector<DicomFrame> frames) {
  std::map<std::string, AssembledSeries> by_uid;
  std::vector<std::string> uid_order;
  std::map<std::string, std::string> seen_sop;  // sop uid + frame -> file
  std::map<std::string, std::vector<std::string>> dup_sop;
  for (auto& f : frames) {
    std::string uid = f.series_uid.empty() ? "(no SeriesInstanceUID)" : f.series_uid;
    if (!f.sop_uid.empty()) {
      const std::string k = f.sop_uid + "#" + std::to_string(f.frame);
      auto [it, fresh] = seen_sop.emplace(k, f.file);
      if (!fresh) {
        dup_sop[uid].push_back(f.file + " repeats SOPInstanceUID of " + it->second);
        continue;
      }
    }
    if (!by_uid.count(uid)) uid_order.push_back(uid);
    by_uid[uid].frames.push_back(std::move(f));
  }
  std::vector<AssembledSeries> out;
  for (const auto& uid : uid_order) {
    AssembledSeries s = std::move(by_uid[uid]);
    assemble_one(s);
    if (uid == "(no SeriesInstanceUID)") {
      s.series_uid = "";
      s.warnings.push_back("images without SeriesInstanceUID (0020,000E) grouped together");
    }
    if (dup_sop.count(uid))
      s.warnings.push_back(std::to_string(dup_sop[uid].size()) +
                           " duplicate copies skipped: " + list_some(dup_sop[uid], 3));
    out.push_back(std::move(s));
  }
  std::stable_sort(out.begin(), out.end(), [](const AssembledSeries& a, const AssembledSeries& b) {
    return a.frames.size() > b.frames.size();
  });
  return out;
}

const AssembledSeries& select_series(const std::vector<AssembledSeries>& all,
                                     const std::string& sel) {
  auto listing = [&] {
    std::string m;
    for (const auto& s : all)
      m += "\n  #" + std::to_string(s.series_number) + " '" + s.series_description + "' " +
           s.series_uid + " (" + std::to_string(s.frames.size()) + " images)";
    return m;
  };
  if (all.empty()) throw std::invalid_argument("no image series found");
  if (sel.empty()) return all.front();
  for (const auto& s : all)
    if (s.series_uid == sel) return s;
  std::vector<const AssembledSeries*> hits;
  bool numeric = !sel.empty() && std::all_of(sel.begin(), sel.end(), ::isdigit);
  if (numeric)
    for (const auto& s : all)
      if (std::to_string(s.series_number) == sel) hits.push_back(&s);
  if (hits.empty()) {
    std::string low = sel;
    std::transform(low.begin(), low.end(), low.begin(), ::tolower);
    for (const auto& s : all) {
      std::string d = s.series_description;
      std::transform(d.begin(), d.end(), d.begin(), ::tolower);
      if (d.find(low) != std::string::npos) hits.push_back(&s);
    }
  }
  if (hits.size() == 1) return *hits.front();
  if (hits.empty())
    throw std::invalid_argument("no series matches '" + sel +
                                "' (expected a SeriesInstanceUID, a SeriesNumber or part of a "
                                "SeriesDescription); series found:" +
                                listing());
  throw std::invalid_argument("'" + sel + "' matches " + std::to_string(hits.size()) +
                              " series; give the SeriesInstanceUID. Series found:" + listing());
}

// ---- pixel loading ---------------------------------------------------------------------------

namespace {

// Decodes every frame of one file into float images (rescale applied), rows x cols each.
// Decodes the wanted frames of one file straight into their destinations (rows x cols floats
// each, rescale applied).
void decode_file(const std::string& file, const std::vector<const DicomFrame*>& want,
                 const std::vector<float*>& dst) {
  // The file parsed by the scan when it was kept (pixel data is read from the file on access),
  // otherwise a fresh parse.
  std::shared_ptr<DcmFileFormat> owned;
  DcmFileFormat* kept = static_cast<DcmFileFormat*>(want.front()->dataset.get());
  OFCondition c = EC_Normal;
  if (!kept) {
    owned = std::make_shared<DcmFileFormat>();
    c = owned->loadFile(file.c_str(), EXS_Unknown, EGL_noChange, DCM_MaxReadLength, ERM_autoDetect);
    if (c.bad()) throw std::runtime_error(file + ": cannot read DICOM file: " + c.text());
    kept = owned.get();
  }
  DcmFileFormat& ff = *kept;
  DcmDataset* ds = ff.getDataset();
  const E_TransferSyntax xs = ds->getOriginalXfer();
  const DcmXfer x(xs);
  const std::string ts = str_or(ff.getMetaInfo(), DCM_TransferSyntaxUID, x.getXferID());
  if (is_jpeg2000(ts))
    throw std::runtime_error(
        file + ": pixel data in transfer syntax " + transfer_syntax_name(ts) +
        " cannot be decoded: this DCMTK build has no JPEG 2000 codec (convert the "
        "file to an uncompressed transfer syntax, e.g. with `gdcmconv --raw`)");
  if (x.isEncapsulated()) {
    ensure_dicom_codecs();
    c = ds->chooseRepresentation(EXS_LittleEndianExplicit, nullptr);
    if (c.bad() || !ds->canWriteXfer(EXS_LittleEndianExplicit))
      throw std::runtime_error(
          file + ": cannot decode pixel data in transfer syntax " + transfer_syntax_name(ts) +
          ": " + (c.bad() ? std::string(c.text()) : std::string("no decoder registered")));
  }
  Uint16 bits = 0, stored = 0, high = 0, repr = 0, spp = 1;
  ds->findAndGetUint16(DCM_BitsAllocated, bits);
  if (ds->findAndGetUint16(DCM_BitsStored, stored).bad()) stored = bits;
  if (ds->findAndGetUint16(DCM_HighBit, high).bad()) high = static_cast<Uint16>(stored - 1);
  ds->findAndGetUint16(DCM_PixelRepresentation, repr);
  ds->findAndGetUint16(DCM_SamplesPerPixel, spp);
  if (spp != 1)
    throw std::runtime_error(file + ": SamplesPerPixel (0028,0002) is " + std::to_string(spp) +
                             ", expected 1 (grey-scale)");
  if (bits != 8 && bits != 16 && bits != 32)
    throw std::runtime_error(file + ": BitsAllocated (0028,0100) is " + std::to_string(bits) +
                             ", expected 8, 16 or 32");
  if (stored == 0 || stored > bits || high + 1 < stored || high >= bits)
    throw std::runtime_error(file + ": BitsStored (0028,0101) " + std::to_string(stored) +
                             " / HighBit (0028,0102) " + std::to_string(high) +
                             " do not fit BitsAllocated " + std::to_string(bits));
  const DicomFrame& f0 = *want.front();
  const std::size_t plane = static_cast<std::size_t>(f0.rows) * f0.cols;
  const std::size_t need = plane * static_cast<std::size_t>(f0.frames_in_file);
  const int shift = high + 1 - stored;
  const std::uint32_t mask = stored >= 32 ? 0xFFFFFFFFu : ((1u << stored) - 1u);
  auto to_value = [&](std::uint32_t raw) -> double {
    std::uint32_t v = (raw >> shift) & mask;
    if (repr == 1 && stored < 32 && (v & (1u << (stored - 1))))
      return double(std::int64_t(v) - (std::int64_t(1) << stored));
    if (repr == 1 && stored == 32) return double(static_cast<std::int32_t>(v));
    return double(v);
  };
  const Uint8* p8 = nullptr;
  const Uint16* p16 = nullptr;
  const Uint32* p32 = nullptr;
  unsigned long count = 0;
  if (bits == 8)
    c = ds->findAndGetUint8Array(DCM_PixelData, p8, &count);
  else if (bits == 16)
    c = ds->findAndGetUint16Array(DCM_PixelData, p16, &count);
  else
    c = ds->findAndGetUint32Array(DCM_PixelData, p32, &count);
  if (c.bad() || (!p8 && !p16 && !p32))
    throw std::runtime_error(file +
                             ": cannot read PixelData (7FE0,0010): " + std::string(c.text()));
  if (count < need)
    throw std::runtime_error(file + ": PixelData (7FE0,0010) holds " + std::to_string(count) +
                             " values, " + std::to_string(need) + " expected (" +
                             std::to_string(f0.rows) + " rows x " + std::to_string(f0.cols) +
                             " columns x " + std::to_string(f0.frames_in_file) +
                             " frames): truncated file");
  for (std::size_t w = 0; w < want.size(); ++w) {
    const DicomFrame* f = want[w];
    float* img = dst[w];
    const std::size_t off = plane * static_cast<std::size_t>(f->frame);
    const double a = f->rescale_slope, b = f->rescale_intercept;
    if (p16 && repr == 0 && shift == 0 && stored == 16) {  // the common case, kept tight
      for (std::size_t i = 0; i < plane; ++i) img[i] = static_cast<float>(p16[off + i] * a + b);
    } else {
      for (std::size_t i = 0; i < plane; ++i) {
        const std::uint32_t raw = p8 ? p8[off + i] : (p16 ? p16[off + i] : p32[off + i]);
        img[i] = static_cast<float>(to_value(raw) * a + b);
      }
    }
  }
  // A kept dataset no longer needs its pixels in memory: DCMTK drops them if it can reload them
  // from the file (native pixel data), so memory is reused while the other files decode.
  if (!owned) {
    DcmElement* el = nullptr;
    if (ds->findAndGetElement(DCM_PixelData, el).good() && el) el->compact();
  }
}

}  // namespace

std::vector<Volume> load_volumes(const AssembledSeries& s, const LoadOptions& opt,
                                 std::vector<std::string>* warnings) {
  if (s.grid.empty()) {
    std::string m = "series " + s.series_uid + " cannot be assembled";
    for (const auto& e : s.errors) m += ": " + e;
    throw std::runtime_error(m);
  }
  std::vector<int> slices;
  if (opt.slice >= 0) {
    if (opt.slice >= s.slice_count())
      throw std::runtime_error("slice " + std::to_string(opt.slice) + " requested but series " +
                               s.series_uid + " has " + std::to_string(s.slice_count()) +
                               " slice positions (0.." + std::to_string(s.slice_count() - 1) + ")");
    slices.push_back(opt.slice);
  } else {
    slices.resize(static_cast<std::size_t>(s.slice_count()));
    std::iota(slices.begin(), slices.end(), 0);
  }
  // Errors other than incompleteness stop the load; incompleteness only for the slices asked.
  for (const auto& e : s.errors)
    if (e.rfind("phases with different slice counts", 0) != 0)
      throw std::runtime_error("series " + s.series_uid + ": " + e);
  std::vector<int> phases;
  for (int p = 0; p < s.phase_count(); ++p) {
    bool full = true;
    for (int k : slices)
      full = full && s.grid[static_cast<std::size_t>(p)][static_cast<std::size_t>(k)] >= 0;
    if (full)
      phases.push_back(p);
    else if (opt.slice < 0) {
      std::string m;
      for (const auto& e : s.errors)
        if (e.rfind("phases with different slice counts", 0) == 0) m = e;
      throw std::runtime_error("series " + s.series_uid + ": " + m);
    }
  }
  if (opt.slice >= 0 && static_cast<int>(phases.size()) < s.phase_count() && warnings)
    warnings->push_back("slice " + std::to_string(opt.slice) + " has " +
                        std::to_string(phases.size()) + " of " + std::to_string(s.phase_count()) +
                        " phases; the others are left out");
  // Files to decode, each once.
  std::map<std::string, std::vector<const DicomFrame*>> by_file;
  std::map<const DicomFrame*, std::pair<int, int>> where;  // frame -> (output phase, z)
  for (std::size_t op = 0; op < phases.size(); ++op)
    for (std::size_t z = 0; z < slices.size(); ++z) {
      const DicomFrame* f = &s.frames[static_cast<std::size_t>(
          s.grid[static_cast<std::size_t>(phases[op])][static_cast<std::size_t>(slices[z])])];
      by_file[f->file].push_back(f);
      where[f] = {static_cast<int>(op), static_cast<int>(z)};
    }
  const VolumeGeometry g = s.geometry(slices);
  std::vector<Volume> vols(phases.size());
  for (std::size_t op = 0; op < phases.size(); ++op) {
    Volume& v = vols[op];
    v.geom = g;
    v.voxels.assign(g.voxel_count(), 0.0f);
    CineInfo& c = v.cine;
    c.phase_index = static_cast<int>(op);
    c.phase_count = static_cast<int>(phases.size());
    c.trigger_time_ms = s.phase_trigger_ms[static_cast<std::size_t>(phases[op])];
    c.nominal_interval_ms = s.nominal_interval_ms;
    c.cardiac_number_of_images = s.cardiac_number_of_images;
    c.heart_rate_bpm = s.heart_rate_bpm;
    c.patient_position = s.patient_position;
    c.series_uid = s.series_uid;
    c.series_description = s.series_description;
    c.modality = s.modality;
    c.manufacturer = s.manufacturer;
    c.patient_name = s.patient_name;
    c.patient_id = s.patient_id;
    c.study_date = s.study_date;
    c.study_description = s.study_description;
  }
  std::vector<std::pair<std::string, std::vector<const DicomFrame*>>> jobs(by_file.begin(),
                                                                           by_file.end());
  std::mutex mu;
  std::exception_ptr failure;
  cathflow::sys::parallel_for(std::size_t(0), jobs.size(), [&](std::size_t j) {
    try {
      std::vector<float*> dst;
      for (const DicomFrame* f : jobs[j].second) {
        const auto [op, z] = where.at(f);
        dst.push_back(vols[static_cast<std::size_t>(op)].voxels.data() +
                      static_cast<std::size_t>(z) * static_cast<std::size_t>(s.rows) *
                          static_cast<std::size_t>(s.cols));
      }
      decode_file(jobs[j].first, jobs[j].second, dst);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu);
      if (!failure) failure = std::current_exception();
    }
  });
  if (failure) std::rethrow_exception(failure);
  return vols;
}

SeriesBounds series_bounds(const AssembledSeries& s) {
  SeriesBounds b;
  if (s.slice_ipp.empty() || s.rows <= 0 || s.cols <= 0 || !(s.row_spacing > 0) ||
      !(s.col_spacing > 0) || !(norm(s.normal) > 0.5))
    return b;
  const VolumeGeometry g = s.geometry();
  const double hi[3] = {double(g.size[0] - 1), double(g.size[1] - 1), double(g.size[2] - 1)};
  b.min = {1e300, 1e300, 1e300};
  b.max = {-1e300, -1e300, -1e300};
  for (int c = 0; c < 8; ++c) {
    const Vec3 p = g.to_patient({c & 1 ? hi[0] : 0.0, c & 2 ? hi[1] : 0.0, c & 4 ? hi[2] : 0.0});
    b.min = {std::min(b.min.x, p.x), std::min(b.min.y, p.y), std::min(b.min.z, p.z)};
    b.max = {std::max(b.max.x, p.x), std::max(b.max.y, p.y), std::max(b.max.z, p.z)};
  }
  b.centre = g.to_patient({hi[0] / 2, hi[1] / 2, hi[2] / 2});
  b.first_ipp = s.slice_ipp.front();
  b.last_ipp = s.slice_ipp.back();
  b.first_position = s.slice_positions.front();
  b.last_position = s.slice_positions.back();
  const double a[3] = {std::abs(s.normal.x), std::abs(s.normal.y), std::abs(s.normal.z)};
  const int axis = a[0] >= a[1] && a[0] >= a[2] ? 0 : a[1] >= a[2] ? 1 : 2;
  const double sign = axis == 0 ? s.normal.x : axis == 1 ? s.normal.y : s.normal.z;
  static const char* names[3][2] = {{"-x (right)", "+x (left)"},
                                    {"-y (anterior)", "+y (posterior)"},
                                    {"-z (inferior)", "+z (superior)"}};
  b.normal_direction = names[axis][sign >= 0 ? 1 : 0];
  b.valid = true;
  return b;
}

// ---- reports ---------------------------------------------------------------------------------

namespace {

ojson vec_json(const Vec3& v) {
  return ojson::array({v.x, v.y, v.z});
}

ojson series_json(const AssembledSeries& s) {
  ojson j;
  j["series_uid"] = s.series_uid;
  j["series_number"] = s.series_number;
  j["description"] = s.series_description;
  j["modality"] = s.modality;
  j["manufacturer"] = s.manufacturer;
  j["patient_position"] = s.patient_position;
  j["enhanced_multiframe"] = s.enhanced;
  j["transfer_syntax"] = transfer_syntax_name(s.transfer_syntax);
  j["images"] = s.frames.size();
  std::set<std::string> files;
  for (const auto& f : s.frames) files.insert(f.file);
  j["files"] = files.size();
  j["phases"] = s.phase_count();
  j["slices"] = s.slice_count();
  j["complete"] = s.complete();
  j["matrix"] = ojson::array({s.cols, s.rows});
  j["pixel_spacing_mm"] = ojson::array({s.row_spacing, s.col_spacing});
  j["slice_step_mm"] = s.slice_step_mm;
  j["orientation"] =
      ojson::array({s.row_dir.x, s.row_dir.y, s.row_dir.z, s.col_dir.x, s.col_dir.y, s.col_dir.z});
  j["normal"] = ojson::array({s.normal.x, s.normal.y, s.normal.z});
  j["slice_positions_mm"] = s.slice_positions;
  j["phase_source"] = s.phase_source;
  j["trigger_times_ms"] = s.phase_trigger_ms;
  j["slices_per_phase"] = s.frames_per_phase();
  j["phases_per_slice"] = s.frames_per_slice();
  j["nominal_interval_ms"] = s.nominal_interval_ms;
  j["cardiac_number_of_images"] = s.cardiac_number_of_images;
  j["heart_rate_bpm"] = s.heart_rate_bpm;
  const SeriesBounds b = series_bounds(s);
  if (b.valid) {
    j["bounds_mm"] = ojson{{"min", vec_json(b.min)}, {"max", vec_json(b.max)}};
    j["centre_mm"] = vec_json(b.centre);
    j["slice_order"] = ojson{{"by", "n . ImagePositionPatient, ascending"},
                             {"normal_points_to", b.normal_direction},
                             {"apex_to_base", "unknown"},
                             {"first_ipp_mm", vec_json(b.first_ipp)},
                             {"last_ipp_mm", vec_json(b.last_ipp)},
                             {"first_position_mm", b.first_position},
                             {"last_position_mm", b.last_position}};
  } else {
    j["bounds_mm"] = nullptr;
    j["centre_mm"] = nullptr;
    j["slice_order"] = nullptr;
  }
  j["warnings"] = s.warnings;
  j["errors"] = s.errors;
  return j;
}

}  // namespace

std::string describe_scan_json(const DicomScan& scan, const std::vector<AssembledSeries>& series,
                               const std::vector<SeriesExtra>& extra) {
  ojson j;
  j["input_kind"] = scan.input_kind;
  j["files_examined"] = scan.files.size();
  j["non_image_objects"] = scan.non_image;
  j["unreadable_files"] = scan.unreadable;
  j["not_dicom_files"] = scan.not_dicom;
  j["warnings"] = scan.warnings;
  ojson arr = ojson::array();
  for (std::size_t i = 0; i < series.size(); ++i) {
    ojson sj = series_json(series[i]);
    if (i < extra.size())
      for (const auto& [k, v] : extra[i].json_fields) sj[k] = ojson::parse(v);
    arr.push_back(std::move(sj));
  }
  j["series"] = arr;
  return j.dump(2) + "\n";
}

std::string describe_scan(const DicomScan& scan, const std::vector<AssembledSeries>& series,
                          const std::vector<SeriesExtra>& extra) {
  std::ostringstream o;
  o << scan.files.size() << " files examined (" << scan.input_kind << "): " << series.size()
    << " image series, " << scan.non_image << " non-image objects skipped, " << scan.unreadable
    << " unreadable files, " << scan.not_dicom << " non-DICOM files ignored\n";
  for (const auto& w : scan.warnings) o << "  warning: " << w << "\n";
  int n = 0;
  for (const auto& s : series) {
    std::set<std::string> files;
    for (const auto& f : s.frames) files.insert(f.file);
    o << "\nseries " << ++n << ": #" << s.series_number << " '" << s.series_description << "'  "
      << s.modality << " " << s.manufacturer << (s.enhanced ? "  (enhanced multi-frame)" : "")
      << "\n";
    o << "  uid          " << s.series_uid << "\n";
    o << "  images       " << s.frames.size() << " in " << files.size() << " files, "
      << transfer_syntax_name(s.transfer_syntax) << "\n";
    o << "  layout       " << s.phase_count() << " phases x " << s.slice_count() << " slices"
      << (s.complete() ? "" : "  (INCOMPLETE)") << "\n";
    o << "  matrix       " << s.cols << " x " << s.rows << " (columns x rows)\n";
    o << "  spacing      " << fmt(s.col_spacing) << " x " << fmt(s.row_spacing)
      << " mm in-plane, slice step " << fmt(s.slice_step_mm) << " mm\n";
    o << "  orientation  row " << fmt(s.row_dir.x, 4) << " " << fmt(s.row_dir.y, 4) << " "
      << fmt(s.row_dir.z, 4) << ", column " << fmt(s.col_dir.x, 4) << " " << fmt(s.col_dir.y, 4)
      << " " << fmt(s.col_dir.z, 4) << ", normal " << fmt(s.normal.x, 4) << " "
      << fmt(s.normal.y, 4) << " " << fmt(s.normal.z, 4) << "\n";
    o << "  patient      position " << (s.patient_position.empty() ? "?" : s.patient_position)
      << "\n";
    o << "  slices (mm)  ";
    for (std::size_t k = 0; k < s.slice_positions.size(); ++k)
      o << (k ? " " : "") << fmt(s.slice_positions[k]);
    o << "\n  phases from  " << (s.phase_source.empty() ? "-" : s.phase_source) << "\n";
    o << "  triggers(ms) ";
    for (std::size_t p = 0; p < s.phase_trigger_ms.size(); ++p)
      o << (p ? " " : "") << fmt(s.phase_trigger_ms[p]);
    o << "\n  cardiac      NominalInterval " << fmt(s.nominal_interval_ms)
      << " ms, CardiacNumberOfImages " << s.cardiac_number_of_images << ", HeartRate "
      << fmt(s.heart_rate_bpm) << " bpm\n";
    if (const SeriesBounds b = series_bounds(s); b.valid) {
      auto mm = [](double x) {
        char b[32];
        std::snprintf(b, sizeof b, "%.1f", x);
        return std::string(b);
      };
      auto v3 = [&](const Vec3& v) {
        return "(" + mm(v.x) + ", " + mm(v.y) + ", " + mm(v.z) + ")";
      };
      o << "  bounds (mm)  " << v3(b.min) << " .. " << v3(b.max)
        << " (patient LPS, voxel centres)\n";
      o << "  centre (mm)  " << v3(b.centre) << "\n";
      o << "  slice order  by n.IPP ascending (n points to " << b.normal_direction
        << "); apex->base or base->apex unknown; first slice IPP " << v3(b.first_ipp) << " at "
        << mm(b.first_position) << " mm, last " << v3(b.last_ipp) << " at " << mm(b.last_position)
        << " mm\n";
    }
    if (static_cast<std::size_t>(n - 1) < extra.size())
      for (const auto& l : extra[static_cast<std::size_t>(n - 1)].lines) o << "  " << l << "\n";
    for (const auto& w : s.warnings) o << "  warning: " << w << "\n";
    for (const auto& e : s.errors) o << "  error: " << e << "\n";
  }
  return o.str();
}

}  // namespace cathflow::io
