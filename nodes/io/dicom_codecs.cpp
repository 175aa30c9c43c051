// nodes/io/dicom_codecs.cpp — one-time registration of DCMTK's codecs (see the header).
#include "nodes/io/dicom_codecs.hpp"

#include <dcmtk/dcmdata/dcrledrg.h>
#include <dcmtk/dcmdata/dcrleerg.h>
#include <dcmtk/dcmdata/dcxfer.h>
#include <dcmtk/dcmjpeg/djdecode.h>
#include <dcmtk/dcmjpeg/djencode.h>
#include <dcmtk/dcmjpls/djdecode.h>
#include <dcmtk/dcmjpls/djencode.h>

#include <mutex>

namespace cathflow::io {

void ensure_dicom_codecs() {
  static std::once_flag once;
  std::call_once(once, [] {
    DJDecoderRegistration::registerCodecs();
    DJEncoderRegistration::registerCodecs();
    DJLSDecoderRegistration::registerCodecs();
    DJLSEncoderRegistration::registerCodecs();
    DcmRLEDecoderRegistration::registerCodecs();
    DcmRLEEncoderRegistration::registerCodecs();
  });
}

std::string transfer_syntax_name(const std::string& uid) {
  const DcmXfer x(uid.c_str());
  if (x.getXfer() == EXS_Unknown) return uid;
  return std::string(x.getXferName()) + " (" + uid + ")";
}

bool is_jpeg2000(const std::string& uid) {
  return uid.rfind("1.2.840.10008.1.2.4.9", 0) == 0 || uid.rfind("1.2.840.10008.1.2.4.20", 0) == 0;
}

}  // namespace cathflow::io
