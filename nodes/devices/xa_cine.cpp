// nodes/devices/xa_cine.cpp — reading DICOM XA multi-frames with their embedded ECG (see
// xa_cine.hpp).
#include "nodes/devices/xa_cine.hpp"

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcrledrg.h>
#include <dcmtk/dcmdata/dcxfer.h>
#include <dcmtk/dcmjpeg/djdecode.h>
#include <dcmtk/dcmjpls/djdecode.h>

#include <cstdio>
#include <mutex>
#include <stdexcept>

namespace cathflow::devices {

namespace {
[[noreturn]] void fail(const std::string& file, const std::string& what) {
  throw std::runtime_error(file + ": " + what);
}

void register_codecs() {
  static std::once_flag once;
  std::call_once(once, [] {
    DJDecoderRegistration::registerCodecs();
    DJLSDecoderRegistration::registerCodecs();
    DcmRLEDecoderRegistration::registerCodecs();
  });
}
}  // namespace

XaCine load_xa_cine(const std::filesystem::path& path, bool decode_frames) {
  register_codecs();
  const std::string file = path.string();
  if (!std::filesystem::exists(path)) fail(file, "expected a DICOM file, found no such file");
  DcmFileFormat ff;
  OFCondition st = ff.loadFile(file.c_str());
  if (st.bad()) fail(file, std::string("expected a readable DICOM file, found: ") + st.text());
  DcmDataset* ds = ff.getDataset();
  XaCine c;
  c.source = file;
  Uint16 rows = 0, cols = 0, alloc = 0, stored = 0, spp = 1;
  if (ds->findAndGetUint16(DCM_Rows, rows).bad() || rows == 0)
    fail(file, "Rows (0028,0010): expected > 0, found none");
  if (ds->findAndGetUint16(DCM_Columns, cols).bad() || cols == 0)
    fail(file, "Columns (0028,0011): expected > 0, found none");
  ds->findAndGetUint16(DCM_BitsAllocated, alloc);
  ds->findAndGetUint16(DCM_BitsStored, stored);
  ds->findAndGetUint16(DCM_SamplesPerPixel, spp);
  if (spp != 1)
    fail(file, "Samples per Pixel (0028,0002): expected 1 (grey), found " + std::to_string(spp));
  if (alloc != 8 && alloc != 16)
    fail(file, "Bits Allocated (0028,0100): expected 8 or 16, found " + std::to_string(alloc));
  Sint32 nframes = 1;
  ds->findAndGetSint32(DCM_NumberOfFrames, nframes);
  if (nframes < 1)
    fail(file, "Number of Frames (0028,0008): expected >= 1, found " + std::to_string(nframes));
  Float64 ft = 0;
  if (ds->findAndGetFloat64(DCM_FrameTime, ft).bad() || !(ft > 0)) {
    Sint32 rate = 0;
    if (ds->findAndGetSint32(DCM_CineRate, rate).good() && rate > 0)
      ft = 1000.0 / rate;
    else
      fail(file,
           "Frame Time (0018,1063): expected a positive time in ms (or Cine Rate), found none");
  }
  c.width = cols;
  c.height = rows;
  c.bits = stored ? std::min<int>(stored, 16) : alloc;
  c.frame_count = nframes;
  c.frame_time_ms = ft;

  if (decode_frames) {
    st = ds->chooseRepresentation(EXS_LittleEndianExplicit, nullptr);
    if (st.bad() || !ds->canWriteXfer(EXS_LittleEndianExplicit)) {
      const DcmXfer xfer(ds->getOriginalXfer());
      fail(file, std::string("pixel data: expected a transfer syntax DCMTK can decode (JPEG, "
                             "JPEG-LS, RLE, uncompressed), found ") +
                     xfer.getXferName() +
                     (st.bad() ? std::string(" (") + st.text() + ")" : std::string()));
    }
    const std::size_t npix = static_cast<std::size_t>(rows) * cols;
    const std::size_t total = npix * static_cast<std::size_t>(nframes);
    c.frames.resize(static_cast<std::size_t>(nframes));
    if (alloc == 8) {
      const Uint8* px = nullptr;
      unsigned long n = 0;
      if (ds->findAndGetUint8Array(DCM_PixelData, px, &n).bad() || px == nullptr || n < total)
        fail(file, "Pixel Data (7fe0,0010): expected " + std::to_string(total) + " bytes, found " +
                       std::to_string(n));
      for (Sint32 f = 0; f < nframes; ++f) c.frames[f].assign(px + f * npix, px + (f + 1) * npix);
    } else {
      const Uint16* px = nullptr;
      unsigned long n = 0;
      if (ds->findAndGetUint16Array(DCM_PixelData, px, &n).bad() || px == nullptr || n < total)
        fail(file, "Pixel Data (7fe0,0010): expected " + std::to_string(total) +
                       " 16-bit values, found " + std::to_string(n));
      const Uint16 mask = static_cast<Uint16>(c.bits >= 16 ? 0xFFFF : (1u << c.bits) - 1);
      for (Sint32 f = 0; f < nframes; ++f) {
        c.frames[f].resize(npix);
        for (std::size_t i = 0; i < npix; ++i) c.frames[f][i] = px[f * npix + i] & mask;
      }
    }
  }

  // R-wave pointers.
  for (unsigned long i = 0;; ++i) {
    Uint16 v = 0;
    if (ds->findAndGetUint16(DCM_RWavePointer, v, i).bad()) break;
    c.r_wave_frames.push_back(v);
  }
  // Embedded ECG: the first curve group (5000-50FE) whose Type of Data is ECG.
  for (Uint16 g = 0x5000; g <= 0x50FE; g += 2) {
    OFString type;
    if (ds->findAndGetOFString(DcmTagKey(g, 0x0020), type).bad()) continue;
    if (type != "ECG") continue;
    Uint16 npts = 0, vr = 0, dims = 1;
    ds->findAndGetUint16(DcmTagKey(g, 0x0010), npts);
    ds->findAndGetUint16(DcmTagKey(g, 0x0103), vr);
    ds->findAndGetUint16(DcmTagKey(g, 0x0005), dims);
    char gname[16];
    std::snprintf(gname, sizeof gname, "(%04x,xxxx)", g);
    const std::string where = std::string("curve group ") + gname;
    if (npts == 0) fail(file, where + " Number of Points: expected > 0, found 0");
    DcmElement* el = nullptr;
    if (ds->findAndGetElement(DcmTagKey(g, 0x3000), el).bad() || el == nullptr)
      fail(file, where + " Curve Data: expected data, found none");
    // OW data is held as 16-bit words (host order), anything else as bytes.
    Uint8* bytes = nullptr;
    Uint16* words = nullptr;
    if (el->getUint16Array(words).good() && words != nullptr)
      bytes = reinterpret_cast<Uint8*>(words);
    else
      el->getUint8Array(bytes);
    const unsigned long len = el->getLength();
    const int width = (vr == 0 || vr == 1) ? 2 : (vr == 3 || vr == 4) ? 4 : 0;
    if (width == 0)
      fail(file, where +
                     " Data Value Representation: expected 0 (US), 1 (SS), 3 (SL) or 4 (UL), "
                     "found " +
                     std::to_string(vr));
    if (bytes == nullptr || len < static_cast<unsigned long>(npts) * width)
      fail(file, where + " Curve Data: expected " + std::to_string(npts * width) +
                     " bytes, found " + std::to_string(len));
    (void)dims;
    c.ecg.resize(npts);
    for (Uint16 i = 0; i < npts; ++i) {
      const Uint8* b = bytes + static_cast<std::size_t>(i) * width;
      double v;
      if (width == 2) {
        Uint16 u;
        if (words != nullptr)
          u = words[i];
        else
          u = static_cast<Uint16>(b[0] | (b[1] << 8));
        v = vr == 1 ? static_cast<double>(static_cast<Sint16>(u)) : u;
      } else {
        const Uint32 u = static_cast<Uint32>(b[0]) | (static_cast<Uint32>(b[1]) << 8) |
                         (static_cast<Uint32>(b[2]) << 16) | (static_cast<Uint32>(b[3]) << 24);
        v = vr == 3 ? static_cast<double>(static_cast<Sint32>(u)) : u;
      }
      c.ecg[i] = static_cast<float>(v);
    }
    c.ecg_rate_hz = npts / (nframes * ft / 1000.0);
    break;
  }
  return c;
}

}  // namespace cathflow::devices
