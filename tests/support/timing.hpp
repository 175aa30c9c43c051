// tests/support/timing.hpp — speed and memory bounds that only a plain build can be held to.
#pragma once

#include <catch2/catch.hpp>

namespace cathflow::test {

/// True in AddressSanitizer and ThreadSanitizer builds (scripts/test.sh's sanitizer stages), which
/// run 2-20x slower and keep freed memory in quarantine or shadow memory.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
inline constexpr bool kSanitizerBuild = true;
#else
inline constexpr bool kSanitizerBuild = false;
#endif

}  // namespace cathflow::test

/// A speed or memory bound: REQUIRE in plain builds; in sanitizer builds (where such bounds mean
/// nothing) a failed bound is only reported with WARN, and the rest of the test case still runs.
#define CATHFLOW_REQUIRE_TIMING(...)                                                  \
  do {                                                                                \
    if (::cathflow::test::kSanitizerBuild) {                                          \
      if (!(__VA_ARGS__)) WARN("bound not held in a sanitizer build: " #__VA_ARGS__); \
    } else {                                                                          \
      REQUIRE(__VA_ARGS__);                                                           \
    }                                                                                 \
  } while (false)
