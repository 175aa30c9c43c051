// nodes/io/nifti_volume.cpp — NIfTI-1 reading/writing through nifticlib (see the header), and the
// `io.NiftiVolume` node.
#include "nodes/io/nifti_volume.hpp"

#include <nifti1_io.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <stdexcept>

#include "core/graph/node.hpp"

namespace cathflow::io {

namespace fs = std::filesystem;

namespace {

struct NimFree {
  void operator()(nifti_image* n) const { nifti_image_free(n); }
};
using NimPtr = std::unique_ptr<nifti_image, NimFree>;

std::mutex& nifti_mutex() {  // nifticlib keeps global state (debug level, messages)
  static std::mutex m;
  return m;
}

template <class T>
void convert(const void* data, std::size_t n, std::vector<float>& out, std::size_t offset,
             std::size_t count) {
  const T* p = static_cast<const T*>(data);
  for (std::size_t i = 0; i < count; ++i) out[i] = static_cast<float>(p[offset + i]);
  (void)n;
}

}  // namespace

std::vector<Volume> read_nifti(const fs::path& file, NiftiInfo* info) {
  if (!fs::exists(file))
    throw std::runtime_error("NIfTI file " + file.string() + " does not exist");
  NimPtr nim;
  {
    std::lock_guard<std::mutex> lock(nifti_mutex());
    nifti_set_debug_level(0);
    nim.reset(nifti_image_read(file.c_str(), 1));
  }
  if (!nim)
    throw std::runtime_error("cannot read NIfTI file " + file.string() +
                             " (nifticlib could not parse it)");
  if (!nim->data)
    throw std::runtime_error("NIfTI file " + file.string() + ": no voxel data could be read");
  for (int d = 5; d <= 7; ++d)
    if (nim->ndim >= d && nim->dim[d] > 1)
      throw std::runtime_error("NIfTI file " + file.string() + ": dim[" + std::to_string(d) +
                               "] is " + std::to_string(nim->dim[d]) +
                               "; at most 4 dimensions (x, y, z, t) are supported");
  const int nx = std::max(1, nim->nx), ny = std::max(1, nim->ny), nz = std::max(1, nim->nz);
  const int nt = nim->ndim >= 4 ? std::max(1, nim->nt) : 1;
  double space = 1;
  switch (XYZT_TO_SPACE(nim->xyz_units)) {
    case NIFTI_UNITS_METER:
      space = 1000;
      break;
    case NIFTI_UNITS_MICRON:
      space = 0.001;
      break;
    default:
      space = 1;
  }
  double time = 1;
  switch (XYZT_TO_TIME(nim->time_units)) {
    case NIFTI_UNITS_SEC:
      time = 1000;
      break;
    case NIFTI_UNITS_MSEC:
      time = 1;
      break;
    case NIFTI_UNITS_USEC:
      time = 0.001;
      break;
    default:
      time = nim->dt < 20 ? 1000 : 1;  // unknown: seconds for small steps, as is customary
  }
  mat44 M;
  std::string which;
  if (nim->sform_code > 0) {
    M = nim->sto_xyz;
    which = "sform (code " + std::to_string(nim->sform_code) + ")";
  } else if (nim->qform_code > 0) {
    M = nim->qto_xyz;
    which = "qform (code " + std::to_string(nim->qform_code) + ")";
  } else {
    std::memset(&M, 0, sizeof M);
    M.m[0][0] = nim->dx > 0 ? nim->dx : 1;
    M.m[1][1] = nim->dy > 0 ? nim->dy : 1;
    M.m[2][2] = nim->dz > 0 ? nim->dz : 1;
    M.m[3][3] = 1;
    which = "pixdim only (no qform/sform)";
  }
  Mat4 A;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c)
      A(r, c) = double(M.m[r][c]) * space * (r < 2 ? -1.0 : 1.0);  // RAS -> LPS
  A(3, 0) = A(3, 1) = A(3, 2) = 0;
  A(3, 3) = 1;
  Mat4 check;
  if (!invert(A, check))
    throw std::runtime_error("NIfTI file " + file.string() + ": the " + which +
                             " matrix is singular");
  VolumeGeometry g;
  g.size = {nx, ny, nz};
  for (int c = 0; c < 3; ++c)
    g.spacing[static_cast<std::size_t>(c)] =
        norm(A.transform_vector(Vec3{c == 0 ? 1.0 : 0, c == 1 ? 1.0 : 0, c == 2 ? 1.0 : 0}));
  g.index_to_patient = A;
  const std::size_t per = g.voxel_count();
  const double slope =
      (nim->scl_slope != 0 && std::isfinite(nim->scl_slope)) ? nim->scl_slope : 1.0;
  const double inter =
      (nim->scl_slope != 0 && std::isfinite(nim->scl_inter)) ? nim->scl_inter : 0.0;
  const double dt_ms = nim->dt * time;
  const double t0_ms = nim->toffset * time;
  std::vector<Volume> out(static_cast<std::size_t>(nt));
  for (int t = 0; t < nt; ++t) {
    Volume& v = out[static_cast<std::size_t>(t)];
    v.geom = g;
    v.voxels.resize(per);
    const std::size_t off = per * static_cast<std::size_t>(t);
    const std::size_t n = nim->nvox;
    switch (nim->datatype) {
      case DT_UINT8:
        convert<std::uint8_t>(nim->data, n, v.voxels, off, per);
        break;
      case DT_INT8:
        convert<std::int8_t>(nim->data, n, v.voxels, off, per);
        break;
      case DT_INT16:
        convert<std::int16_t>(nim->data, n, v.voxels, off, per);
        break;
      case DT_UINT16:
        convert<std::uint16_t>(nim->data, n, v.voxels, off, per);
        break;
      case DT_INT32:
        convert<std::int32_t>(nim->data, n, v.voxels, off, per);
        break;
      case DT_UINT32:
        convert<std::uint32_t>(nim->data, n, v.voxels, off, per);
        break;
      case DT_INT64:
        convert<std::int64_t>(nim->data, n, v.voxels, off, per);
        break;
      case DT_UINT64:
        convert<std::uint64_t>(nim->data, n, v.voxels, off, per);
        break;
      case DT_FLOAT32:
        convert<float>(nim->data, n, v.voxels, off, per);
        break;
      case DT_FLOAT64:
        convert<double>(nim->data, n, v.voxels, off, per);
        break;
      default:
        throw std::runtime_error("NIfTI file " + file.string() + ": datatype " +
                                 std::to_string(nim->datatype) + " (" +
                                 nifti_datatype_string(nim->datatype) +
                                 ") is not supported (expected a real scalar type)");
    }
    if (slope != 1.0 || inter != 0.0)
      for (float& x : v.voxels) x = static_cast<float>(x * slope + inter);
    CineInfo& c = v.cine;
    c.phase_index = t;
    c.phase_count = nt;
    c.trigger_time_ms = t0_ms + t * dt_ms;
    c.nominal_interval_ms = nt > 1 ? nt * dt_ms : 0;
    c.cardiac_number_of_images = nt > 1 ? nt : 0;
    c.series_uid = file.filename().string();
    c.series_description = nim->descrip;
  }
  if (info) {
    info->transform = which;
    info->time_step_ms = dt_ms;
    info->time_points = nt;
  }
  return out;
}

void write_nifti(const fs::path& file, const std::vector<Volume>& vols, double time_step_ms) {
  if (vols.empty())
    throw std::runtime_error("cannot write NIfTI file " + file.string() + ": no volumes");
  const VolumeGeometry& g = vols.front().geom;
  for (const auto& v : vols)
    if (v.geom.size != g.size || v.voxels.size() != g.voxel_count())
      throw std::runtime_error("cannot write NIfTI file " + file.string() +
                               ": volumes differ in size");
  const int nt = static_cast<int>(vols.size());
  int dims[8] = {nt > 1 ? 4 : 3, g.size[0], g.size[1], g.size[2], nt, 1, 1, 1};
  std::string name = file.filename().string();
  std::string ext = ".nii";
  if (name.size() > 7 && name.substr(name.size() - 7) == ".nii.gz")
    ext = ".nii.gz";
  else if (file.extension() != ".nii")
    throw std::runtime_error("cannot write NIfTI file " + file.string() +
                             ": expected a .nii or .nii.gz name");
  const fs::path tmp = file.parent_path() / ("." + name.substr(0, name.size() - ext.size()) +
                                             ".tmp-" + std::to_string(::getpid()) + ext);
  std::lock_guard<std::mutex> lock(nifti_mutex());
  nifti_set_debug_level(0);
  NimPtr nim(nifti_make_new_nim(dims, DT_FLOAT32, 1));
  if (!nim)
    throw std::runtime_error("cannot write NIfTI file " + file.string() +
                             ": nifticlib failed to allocate");
  float* data = static_cast<float*>(nim->data);
  for (int t = 0; t < nt; ++t)
    std::copy(vols[static_cast<std::size_t>(t)].voxels.begin(),
              vols[static_cast<std::size_t>(t)].voxels.end(),
              data + g.voxel_count() * static_cast<std::size_t>(t));
  mat44 R;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      R.m[r][c] = static_cast<float>(g.index_to_patient(r, c) * ((r < 2) ? -1.0 : 1.0));
  nim->sform_code = NIFTI_XFORM_SCANNER_ANAT;
  nim->sto_xyz = R;
  nim->sto_ijk = nifti_mat44_inverse(R);
  nim->qform_code = NIFTI_XFORM_SCANNER_ANAT;
  float qb, qc, qd, qx, qy, qz, dx, dy, dz, qfac;
  nifti_mat44_to_quatern(R, &qb, &qc, &qd, &qx, &qy, &qz, &dx, &dy, &dz, &qfac);
  nim->quatern_b = qb;
  nim->quatern_c = qc;
  nim->quatern_d = qd;
  nim->qoffset_x = qx;
  nim->qoffset_y = qy;
  nim->qoffset_z = qz;
  nim->qfac = qfac;
  nim->qto_xyz = nifti_quatern_to_mat44(qb, qc, qd, qx, qy, qz, dx, dy, dz, qfac);
  nim->qto_ijk = nifti_mat44_inverse(nim->qto_xyz);
  nim->dx = nim->pixdim[1] = dx;
  nim->dy = nim->pixdim[2] = dy;
  nim->dz = nim->pixdim[3] = dz;
  nim->dt = nim->pixdim[4] = static_cast<float>(time_step_ms);
  nim->xyz_units = NIFTI_UNITS_MM;
  nim->time_units = NIFTI_UNITS_MSEC;
  std::strncpy(nim->descrip, vols.front().cine.series_description.c_str(),
               sizeof(nim->descrip) - 1);
  if (nifti_set_filenames(nim.get(), tmp.c_str(), 0, 1) != 0)
    throw std::runtime_error("cannot write NIfTI file " + file.string() + ": bad file name");
  std::error_code ec;
  fs::remove(tmp, ec);
  nifti_image_write(nim.get());
  if (!fs::exists(tmp) || fs::file_size(tmp) < 348)
    throw std::runtime_error("cannot write NIfTI file " + file.string() + " (nifticlib failed)");
  fs::rename(tmp, file, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error("cannot write NIfTI file " + file.string() + ": " + ec.message());
  }
}

namespace {

class NiftiVolume final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "io.NiftiVolume",
               "Reads a 3-D or 4-D NIfTI-1 image (.nii, .nii.gz, .hdr/.img) through nifticlib. "
               "The sform (or else the qform) is mapped from NIfTI RAS+ to DICOM LPS mm; "
               "scl_slope/scl_inter are applied. A 4-D image gives one Volume per time point "
               "as one set (time point t: trigger time = toffset + t * pixdim[4], in ms).")
        .source()
        .output("volume", "Volume", "one volume per time point (a 3-D image: one message)")
        .param(ParamDecl::path("path", "", "the NIfTI file"));
  }
  void configure(const Params& p) override {
    path_ = p.get_path("path");
    if (path_.empty())
      throw std::invalid_argument(
          "io.NiftiVolume: param 'path': expected a NIfTI file, found an empty path");
  }
  bool generate(Context& ctx) override {
    NiftiInfo info;
    auto vols = read_nifti(path_, &info);
    ctx.info("geometry from the " + info.transform + "; " + std::to_string(info.time_points) +
             " time points");
    if (info.transform.rfind("pixdim", 0) == 0)
      ctx.warn(path_.string() +
               " has neither sform nor qform: orientation assumed axis-aligned RAS");
    const int n = static_cast<int>(vols.size());
    const std::uint64_t id = std::hash<std::string>{}(ctx.node_id() + "|" + path_.string());
    for (int t = 0; t < n && !ctx.stop_requested(); ++t) {
      EmitMeta meta;
      meta.seq = static_cast<std::uint64_t>(t);
      meta.timestamp_ns = ctx.now_ns();
      meta.set = SetInfo{id, t, n};
      ctx.emit("volume",
               std::make_shared<const Volume>(std::move(vols[static_cast<std::size_t>(t)])), meta);
    }
    return false;
  }

 private:
  fs::path path_;
};
CATHFLOW_REGISTER_NODE(NiftiVolume);

}  // namespace

}  // namespace cathflow::io
