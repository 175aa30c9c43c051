// Process-wide heap settings for programs that handle large frames continuously (the CLI, the
// editor, the overlay benchmark).
#pragma once

#include <malloc.h>

namespace cathflow::sys {

/// Keeps freed memory in the process for reuse instead of returning it to the kernel at once.
/// Every live frame allocates megabytes (a 1024² RGB image is 3 MB; llvmpipe bins its scenes):
/// with glibc's defaults such blocks are mmapped and unmapped, or the heap top trimmed and grown
/// again, frame after frame, and faulting the fresh pages in costs several ms per frame (measured
/// with bench/overlay --steady-malloc). Blocks under 32 MB come from the heap; up to 256 MB of
/// free heap top is kept. Call once at the start of main(); a no-op under sanitizers' allocators.
inline void keep_freed_memory_for_reuse() {
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
}

}  // namespace cathflow::sys
