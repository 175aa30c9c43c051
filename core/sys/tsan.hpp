// ThreadSanitizer annotations for hand-offs through Debian's uninstrumented libtbb.
//
// TSan cannot see the happens-before edges inside libtbb.so (spawn -> steal, enqueue -> run,
// wait_for_all() -> return). Code that hands data to TBB marks the edge itself: release(addr) on
// the giving side after the data is written, acquire(addr) on the taking side before it is read.
// In builds without -fsanitize=thread these are empty inline functions.
#pragma once

#if defined(__SANITIZE_THREAD__)
#define CATHFLOW_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define CATHFLOW_TSAN 1
#endif
#endif

#if defined(CATHFLOW_TSAN)
extern "C" void __tsan_acquire(void* addr);
extern "C" void __tsan_release(void* addr);
#endif

namespace cathflow::sys {

#if defined(CATHFLOW_TSAN)
inline void tsan_release(const void* a) {
  __tsan_release(const_cast<void*>(a));
}
inline void tsan_acquire(const void* a) {
  __tsan_acquire(const_cast<void*>(a));
}
#else
inline void tsan_release(const void*) {}
inline void tsan_acquire(const void*) {}
#endif

}  // namespace cathflow::sys
