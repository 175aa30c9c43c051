// Number formatting for the device nodes' messages.
#pragma once

#include <sstream>
#include <string>

namespace cathflow::devices {

/// A duration in seconds as people write it in messages: 0.2, 1.5, 30 (not 0.200000).
inline std::string seconds_text(double s) {
  std::ostringstream o;
  o << s;
  return o.str();
}

}  // namespace cathflow::devices
