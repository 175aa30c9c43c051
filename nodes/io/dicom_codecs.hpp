// nodes/io/dicom_codecs.hpp — registers DCMTK's pixel-data codecs exactly once per process
// (JPEG baseline/extended/lossless through dcmjpeg, JPEG-LS through dcmjpls, RLE through dcmdata),
// decoders and encoders. Debian's DCMTK has no JPEG 2000 codec: readers report that clearly.
#pragma once

#include <string>

namespace cathflow::io {

/// Idempotent and thread-safe.
void ensure_dicom_codecs();

/// A readable name of a transfer syntax UID ("JPEG 2000 Image Compression (Lossless Only)"), or
/// the UID itself when DCMTK does not know it.
std::string transfer_syntax_name(const std::string& uid);

/// True for the JPEG 2000 family (which Debian's DCMTK cannot decode).
bool is_jpeg2000(const std::string& uid);

}  // namespace cathflow::io
