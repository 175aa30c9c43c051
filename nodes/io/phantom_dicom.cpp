// nodes/io/phantom_dicom.cpp — the phantom as DICOM MR files (see the header).
#include "nodes/io/phantom_dicom.hpp"

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcuid.h>
#include <dcmtk/dcmdata/dcxfer.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <stdexcept>
#include <vector>

#include "core/graph/graph_io.hpp"
#include "core/phantom/phantom_image.hpp"
#include "core/sys/parallel.hpp"
#include "nodes/io/dicom_codecs.hpp"

namespace cathflow::io {

namespace fs = std::filesystem;
using phantom::HeartModel;

namespace {

// A DICOM decimal string (at most 16 characters) as precise as fits.
std::string ds(double v) {
  if (std::abs(v) < 1e-12) v = 0;
  char buf[64];
  for (int prec = 15; prec >= 1; --prec) {
    std::snprintf(buf, sizeof buf, "%.*g", prec, v);
    if (std::string(buf).size() <= 16) return buf;
  }
  return "0";
}

std::string ds_list(std::initializer_list<double> vs) {
  std::string s;
  for (double v : vs) {
    if (!s.empty()) s += "\\";
    s += ds(v);
  }
  return s;
}

void put(DcmDataset* d, const DcmTagKey& tag, const std::string& value, const fs::path& file) {
  const OFCondition c = d->putAndInsertString(tag, value.c_str());
  if (c.bad())
    throw std::runtime_error("phantom: cannot set tag " + std::string(DcmTag(tag).getTagName()) +
                             " for " + file.string() + ": " + c.text());
}

E_TransferSyntax xfer_of(const std::string& uid) {
  if (uid.empty()) return EXS_LittleEndianExplicit;
  const DcmXfer x(uid.c_str());
  const E_TransferSyntax t = x.getXfer();
  if (t == EXS_LittleEndianExplicit || t == EXS_LittleEndianImplicit ||
      t == EXS_BigEndianExplicit || t == EXS_RLELossless || t == EXS_JPEGProcess14SV1 ||
      t == EXS_JPEGProcess14 || t == EXS_JPEGLSLossless)
    return t;
  throw std::invalid_argument("phantom: transfer syntax " + transfer_syntax_name(uid) +
                              " is not supported for writing (explicit/implicit little endian, "
                              "big endian, RLE, JPEG lossless, JPEG-LS lossless are)");
}

}  // namespace

int write_phase_dicom(const HeartModel& model, const Volume& v, int phase, const fs::path& dir,
                      const std::string& transfer_syntax_uid) {
  const E_TransferSyntax xfer = xfer_of(transfer_syntax_uid);
  if (xfer != EXS_LittleEndianExplicit && xfer != EXS_LittleEndianImplicit &&
      xfer != EXS_BigEndianExplicit)
    ensure_dicom_codecs();
  const phantom::PhantomOptions& o = model.options();
  const VolumeGeometry& g = v.geom;
  const int nx = g.size[0], ny = g.size[1], nz = g.size[2];
  const Mat4& A = g.index_to_patient;
  const Vec3 row = normalized(A.transform_vector({1, 0, 0}));
  const Vec3 col = normalized(A.transform_vector({0, 1, 0}));
  const Vec3 normal = normalized(cross(row, col));
  const std::string study = phantom::phantom_uid(o, "study");
  const std::string series = phantom::phantom_uid(o, "series");
  const std::string frame = phantom::phantom_uid(o, "frame-of-reference");
  std::vector<Uint16> pixels(static_cast<std::size_t>(nx) * ny);
  for (int k = 0; k < nz; ++k) {
    const int instance = phase * nz + k + 1;  // phase-major: each phase a contiguous volume
    char name[64];
    std::snprintf(name, sizeof name, "IM%05d.dcm", instance);
    const fs::path file = dir / name;
    DcmFileFormat ff;
    DcmDataset* d = ff.getDataset();
    const Vec3 ipp = A.transform_point({0, 0, double(k)});
    put(d, DCM_SpecificCharacterSet, "ISO_IR 100", file);
    put(d, DCM_ImageType, "ORIGINAL\\PRIMARY\\M\\NONE", file);
    put(d, DCM_SOPClassUID, UID_MRImageStorage, file);
    put(d, DCM_SOPInstanceUID,
        phantom::phantom_uid(o, "sop/" + std::to_string(phase) + "/" + std::to_string(k)), file);
    for (const auto& tag : {DCM_StudyDate, DCM_SeriesDate, DCM_AcquisitionDate, DCM_ContentDate})
      put(d, tag, "20260101", file);
    put(d, DCM_StudyTime, "120000", file);
    put(d, DCM_SeriesTime, "120500", file);
    put(d, DCM_Modality, "MR", file);
    put(d, DCM_Manufacturer, "cathflow", file);
    put(d, DCM_ManufacturerModelName, "beating-heart phantom", file);
    put(d, DCM_StudyDescription, "cathflow synthetic cardiac MRI", file);
    put(d, DCM_SeriesDescription, v.cine.series_description, file);
    put(d, DCM_PatientName, "Phantom^Cathflow", file);
    put(d, DCM_PatientID, "CATHFLOW-PHANTOM-" + std::to_string(o.seed), file);
    put(d, DCM_PatientBirthDate, "", file);
    put(d, DCM_PatientSex, "O", file);
    put(d, DCM_ScanningSequence, "GR", file);
    put(d, DCM_SequenceVariant, "SS", file);
    put(d, DCM_ScanOptions, "CG", file);  // cardiac gating
    put(d, DCM_MRAcquisitionType, "2D", file);
    put(d, DCM_SliceThickness, ds(g.spacing[2]), file);
    put(d, DCM_SpacingBetweenSlices, ds(g.spacing[2]), file);
    put(d, DCM_RepetitionTime, "3.2", file);
    put(d, DCM_EchoTime, "1.6", file);
    put(d, DCM_FlipAngle, o.contrast == "enhanced" ? "15" : "60", file);
    put(d, DCM_MagneticFieldStrength, "1.5", file);
    // Per slice: with heart-rate variability each slice's breath-hold has its own RR interval.
    put(d, DCM_TriggerTime, ds(model.slice_trigger_time_ms(phase, k)), file);
    put(d, DCM_NominalInterval, std::to_string(std::lround(model.slice_rr_ms(k))),
        file);  // IS
    put(d, DCM_CardiacNumberOfImages, std::to_string(model.phase_count()), file);
    put(d, DCM_HeartRate, std::to_string(std::lround(o.heart_rate_bpm)), file);  // IS
    put(d, DCM_PatientPosition, "HFS", file);
    put(d, DCM_StudyInstanceUID, study, file);
    put(d, DCM_SeriesInstanceUID, series, file);
    put(d, DCM_FrameOfReferenceUID, frame, file);
    put(d, DCM_StudyID, "1", file);
    put(d, DCM_SeriesNumber, "1", file);
    put(d, DCM_AcquisitionNumber, "1", file);
    put(d, DCM_InstanceNumber, std::to_string(instance), file);
    put(d, DCM_TemporalPositionIdentifier, std::to_string(phase + 1), file);
    put(d, DCM_NumberOfTemporalPositions, std::to_string(model.phase_count()), file);
    put(d, DCM_ImagePositionPatient, ds_list({ipp.x, ipp.y, ipp.z}), file);
    put(d, DCM_ImageOrientationPatient, ds_list({row.x, row.y, row.z, col.x, col.y, col.z}), file);
    put(d, DCM_SliceLocation, ds(dot(ipp, normal)), file);
    put(d, DCM_ImageComments,
        "cathflow phantom phase " + std::to_string(phase) + " slice " + std::to_string(k) +
            "; truth in truth.json",
        file);
    put(d, DCM_SamplesPerPixel, "1", file);
    put(d, DCM_PhotometricInterpretation, "MONOCHROME2", file);
    put(d, DCM_Rows, std::to_string(ny), file);
    put(d, DCM_Columns, std::to_string(nx), file);
    // PixelSpacing: row spacing (between rows, along the column direction) \ column spacing.
    put(d, DCM_PixelSpacing, ds_list({g.spacing[1], g.spacing[0]}), file);
    put(d, DCM_BitsAllocated, "16", file);
    put(d, DCM_BitsStored, "12", file);
    put(d, DCM_HighBit, "11", file);
    put(d, DCM_PixelRepresentation, "0", file);
    const double wc = o.contrast == "enhanced" ? 500 : 400;
    put(d, DCM_WindowCenter, ds(wc), file);
    put(d, DCM_WindowWidth, ds(2 * wc), file);
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        pixels[static_cast<std::size_t>(j) * nx + i] =
            static_cast<Uint16>(std::clamp(v.at(i, j, k), 0.0f, float(phantom::kPhantomMaxValue)));
    OFCondition c = d->putAndInsertUint16Array(DCM_PixelData, pixels.data(),
                                               static_cast<unsigned long>(pixels.size()));
    if (c.good() && xfer != EXS_LittleEndianExplicit && xfer != EXS_LittleEndianImplicit &&
        xfer != EXS_BigEndianExplicit) {
      c = d->chooseRepresentation(xfer, nullptr);
      if (c.good() && !d->canWriteXfer(xfer)) c = EC_CannotChangeRepresentation;
    }
    if (c.good()) c = ff.saveFile(file.c_str(), xfer, EET_ExplicitLength);
    if (c.bad())
      throw std::runtime_error("phantom: cannot write DICOM file " + file.string() + ": " +
                               c.text());
  }
  return nz;
}

void write_truth_file(const HeartModel& model, const fs::path& file,
                      const std::vector<phantom::CavityMasks>* masks) {
  nlohmann::ordered_json t = model.truth();
  if (!model.options().is_simple()) {
    const int n = model.phase_count();
    std::vector<phantom::CavityMasks> computed;
    if (!masks || static_cast<int>(masks->size()) != n) {
      computed.resize(n);
      cathflow::sys::parallel_for(0, n,
                                  [&](int p) { computed[p] = phantom::lv_cavity_masks(model, p); });
      masks = &computed;
    }
    const VolumeGeometry g = model.geometry();
    const double voxel_ml = g.spacing[0] * g.spacing[1] * g.spacing[2] / 1000.0;
    nlohmann::ordered_json image = nlohmann::ordered_json::array(),
                           corrected = nlohmann::ordered_json::array();
    for (int p = 0; p < n; ++p) {
      const auto& m = (*masks)[p];
      image.push_back(phantom::mask_to_rle(m.image, g));
      corrected.push_back(phantom::mask_to_rle(m.corrected, g));
      std::size_t count = 0;
      for (auto v : m.image) count += v;
      t["phases"][p]["lv_cavity_mask_ml"] = count * voxel_ml;
    }
    t["lv_cavity_masks"] = {
        {"encoding",
         "per phase, per slice (k = 0..nz-1) a flat array [start, length, ...] of runs of cavity "
         "voxels; start = j * nx + i within the slice; a voxel is cavity when at least half of "
         "it is LV cavity (papillary muscles included)"},
        {"size", {g.size[0], g.size[1], g.size[2]}},
        {"index_to_patient", nlohmann::ordered_json(g.index_to_patient.m)},
        {"image", image},
        {"corrected", corrected}};
  }
  write_file_atomic(file, t.dump(2) + "\n");
}

void write_gray_png(const fs::path& file, int w, int h, const std::vector<std::uint8_t>& pixels) {
  if (w <= 0 || h <= 0 || pixels.size() != static_cast<std::size_t>(w) * h)
    throw std::runtime_error("write_gray_png: " + file.string() + ": expected " +
                             std::to_string(w) + " x " + std::to_string(h) + " pixels");
  auto be32 = [](std::string& s, std::uint32_t v) {
    for (int i = 3; i >= 0; --i) s.push_back(static_cast<char>((v >> (8 * i)) & 255));
  };
  auto chunk = [&](std::string& out, const char* type, const std::string& data) {
    be32(out, static_cast<std::uint32_t>(data.size()));
    const std::string td = std::string(type, 4) + data;
    out += td;
    be32(out, static_cast<std::uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(td.data()),
                                               static_cast<uInt>(td.size()))));
  };
  std::string raw;
  for (int y = 0; y < h; ++y) {
    raw.push_back(0);  // filter: none
    raw.append(reinterpret_cast<const char*>(&pixels[static_cast<std::size_t>(y) * w]), w);
  }
  uLongf n = compressBound(static_cast<uLong>(raw.size()));
  std::string z(n, '\0');
  if (compress2(reinterpret_cast<Bytef*>(z.data()), &n, reinterpret_cast<const Bytef*>(raw.data()),
                static_cast<uLong>(raw.size()), 9) != Z_OK)
    throw std::runtime_error("write_gray_png: " + file.string() + ": compression failed");
  z.resize(n);
  std::string png = "\x89PNG\r\n\x1a\n", ihdr;
  be32(ihdr, static_cast<std::uint32_t>(w));
  be32(ihdr, static_cast<std::uint32_t>(h));
  ihdr += std::string("\x08\x00\x00\x00\x00", 5);  // 8-bit greyscale
  chunk(png, "IHDR", ihdr);
  chunk(png, "IDAT", z);
  chunk(png, "IEND", "");
  write_file_atomic(file, png);
}

NodeDecl add_realism_params(NodeDecl d) {
  auto flag = [](const char* name, const char* doc) {
    return ParamDecl::choice(name, "preset", {"preset", "on", "off"},
                             std::string(doc) + " (preset: on for realism = patient)");
  };
  auto amount = [](const char* name, double hi, const char* doc, const char* unit = "") {
    auto p = ParamDecl::real(name, -1, std::string(doc) + " (-1: the realism preset's value)")
                 .range(-1, hi);
    return *unit ? std::move(p).with_unit(unit) : std::move(p);
  };
  return std::move(d)
      .param(ParamDecl::choice(
          "realism", "simple", {"simple", "patient"},
          "simple: the plain phantom (LV ring, RV crescent); patient: the anatomy and artefacts of "
          "real short-axis cine MRI (outflow tract, atrium, thin basal septum, papillary muscles, "
          "stomach, lungs, coil shading, flow voids, per-slice shifts and heart-rate "
          "variability); each can be set below"))
      .param(flag("outflow_tract", "LV outflow tract and aortic root continuous with the LV"))
      .param(flag("left_atrium", "left atrium beyond a thin, moving mitral valve plane"))
      .param(flag("rv_wrap", "RV wrapping the septum, septum thinning to 2.2 mm at the base"))
      .param(flag("papillary", "dark papillary muscles and trabeculae inside the cavity"))
      .param(flag("extra_structure", "a bright stomach near the apex"))
      .param(flag("thorax", "dark lungs beside the heart and a subcutaneous fat layer"))
      .param(amount("coil_shading", 0.9,
                    "receive-coil shading: amplitude of the smooth multiplicative field (patient "
                    "0.3 = +-30 %)"))
      .param(amount("flow_voids", 1,
                    "depth of the systolic flow void in the outflow tract, 0..1 (patient 0.7)"))
      .param(amount("slice_shift_mm", 20,
                    "per-slice in-plane shift (breath-holds): each component uniform in "
                    "+-this (patient 4)",
                    "mm"))
      .param(amount("hrv", 0.1,
                    "heart-rate variability between the slices' breath-holds: relative SD of the "
                    "RR interval (patient 0.04)"))
      .param(flag("partial_volume",
                  "partial volume across the slab thickness (preset: on for both; off: each "
                  "slice samples its mid plane only)"));
}

void read_realism_params(const Params& p, phantom::PhantomOptions& o) {
  o.apply_preset(p.get_enum("realism"));
  auto flag = [&](const char* name, bool& v) {
    const std::string s = p.get_enum(name);
    if (s != "preset") v = s == "on";
  };
  auto amount = [&](const char* name, double& v) {
    const double x = p.get_float(name);
    if (x >= 0) v = x;
  };
  flag("outflow_tract", o.outflow_tract);
  flag("left_atrium", o.left_atrium);
  flag("rv_wrap", o.rv_wrap);
  flag("papillary", o.papillary);
  flag("extra_structure", o.extra_structure);
  flag("thorax", o.thorax);
  amount("coil_shading", o.coil_shading);
  amount("flow_voids", o.flow_voids);
  amount("slice_shift_mm", o.slice_shift_mm);
  amount("hrv", o.hrv);
  flag("partial_volume", o.partial_volume);
}

PhantomWriteResult write_phantom(const HeartModel& model, const fs::path& out,
                                 const std::function<void(double)>& progress) {
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec)
    throw std::runtime_error("phantom: cannot create folder " + out.string() + ": " + ec.message());
  PhantomWriteResult r;
  r.dicom_dir = out / "dicom";
  r.truth_file = out / "truth.json";
  const std::string tag = std::to_string(::getpid());
  const fs::path tmp = out / (".dicom.tmp-" + tag);
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (ec)
    throw std::runtime_error("phantom: cannot create folder " + tmp.string() + ": " + ec.message());
  try {
    const int n = model.phase_count();
    std::atomic<int> done{0}, files{0};
    std::mutex progress_mutex;
    std::exception_ptr failure;
    const bool realistic = !model.options().is_simple();
    std::vector<phantom::CavityMasks> masks(realistic ? n : 0);
    cathflow::sys::parallel_for(0, n, [&](int p) {
      try {
        const Volume v = phantom::render_phase(model, p, realistic ? &masks[p] : nullptr);
        files += write_phase_dicom(model, v, p, tmp);
      } catch (...) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        if (!failure) failure = std::current_exception();
        return;
      }
      const int d = ++done;
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress(double(d) / n);
      }
    });
    if (failure) std::rethrow_exception(failure);
    r.files = files;
    // Swap the finished folder into place.
    const fs::path old = out / (".dicom.old-" + tag);
    if (fs::exists(r.dicom_dir)) fs::rename(r.dicom_dir, old);
    fs::rename(tmp, r.dicom_dir);
    fs::remove_all(old, ec);
    write_truth_file(model, r.truth_file, realistic ? &masks : nullptr);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  return r;
}

}  // namespace cathflow::io
