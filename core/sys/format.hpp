// Numbers in messages, as people write them.
#pragma once

#include <cstdio>
#include <sstream>
#include <string>

namespace cathflow {

/// A number with up to 6 significant digits and no trailing zeros: 0.2, 814.286, 500 — not
/// std::to_string's 0.200000 (use it for doubles in error and warning messages).
inline std::string num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

/// A number with a fixed count of decimals: fixed(23.6676, 1) = "23.7" (positions in mm, pixels,
/// volumes in tables and figures).
inline std::string fixed(double v, int digits) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

}  // namespace cathflow
