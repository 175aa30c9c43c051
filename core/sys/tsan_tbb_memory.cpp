// ThreadSanitizer builds only: TBB's memory entry points on top of the intercepted malloc.
//
// Debian's libtbb is not built with -fsanitize=thread. It keeps task objects, flow-graph
// buffers and queue pages in its own pools (small_object_pool, tbbmalloc) and hands freed memory
// to the next task on another thread, with the ordering in its own uninstrumented atomics. TSan
// sees a new task's fields written into memory that another thread wrote for the previous task
// and reports a race that is none (the shadow memory of a block is only reset by malloc/free,
// which it intercepts). These definitions replace libtbb's exported allocation functions for the
// whole process — libcathflow_core.so comes before libtbb.so.12 in every program's symbol lookup
// order, and libtbb calls these functions through its own PLT too, so every allocation and its
// deallocation take the same path — with malloc/free, which TSan tracks: each block is fresh
// memory to it. TBB's scheduling is unchanged; only where its small blocks come from.
//
// Nothing here is compiled into other builds.
#include "core/sys/tsan.hpp"

#if defined(CATHFLOW_TSAN)

#include <oneapi/tbb/cache_aligned_allocator.h>
#include <oneapi/tbb/detail/_small_object_pool.h>
#include <oneapi/tbb/tbb_allocator.h>

#include <cstdlib>
#include <new>

extern "C" void AnnotateIgnoreWritesBegin(const char* file, int line);
extern "C" void AnnotateIgnoreWritesEnd(const char* file, int line);

namespace tbb::detail::r1 {

namespace {
// TBB's headers keep the pool pointer they are given and pass it back on deallocation; it is
// never dereferenced outside these functions.
d1::small_object_pool* tsan_pool() {
  static char storage;
  return reinterpret_cast<d1::small_object_pool*>(&storage);
}
constexpr std::size_t kLine = 128;  // TBB's cache line size on x86-64 (two lines, as libtbb)
void* aligned(std::size_t n) {
  void* p = std::aligned_alloc(kLine, (n + kLine - 1) / kLine * kLine);
  if (!p) throw std::bad_alloc();
  return p;
}
void* plain(std::size_t n) {
  void* p = std::malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
// A block TBB frees was often written last by another thread (the one that created the task or
// queue page), with the hand-over in libtbb's atomics: free() would report that as a race with
// its own write. TBB decides these lifetimes, so the free itself is not checked; the block's
// contents were (every instrumented access to it before), and malloc() hands the memory out again
// as fresh.
void release(void* p) {
  AnnotateIgnoreWritesBegin(__FILE__, __LINE__);
  std::free(p);
  AnnotateIgnoreWritesEnd(__FILE__, __LINE__);
}
}  // namespace

void* __TBB_EXPORTED_FUNC allocate(d1::small_object_pool*& pool, std::size_t n,
                                   const d1::execution_data&) {
  pool = tsan_pool();
  return aligned(n);  // task objects are alignas(64)
}
void* __TBB_EXPORTED_FUNC allocate(d1::small_object_pool*& pool, std::size_t n) {
  pool = tsan_pool();
  return aligned(n);
}
void __TBB_EXPORTED_FUNC deallocate(d1::small_object_pool&, void* p, std::size_t,
                                    const d1::execution_data&) {
  release(p);
}
void __TBB_EXPORTED_FUNC deallocate(d1::small_object_pool&, void* p, std::size_t) {
  release(p);
}
void* __TBB_EXPORTED_FUNC cache_aligned_allocate(std::size_t n) {
  return aligned(n);
}
void __TBB_EXPORTED_FUNC cache_aligned_deallocate(void* p) {
  release(p);
}
void* __TBB_EXPORTED_FUNC allocate_memory(std::size_t n) {
  return plain(n);
}
void __TBB_EXPORTED_FUNC deallocate_memory(void* p) {
  release(p);
}

}  // namespace tbb::detail::r1

#endif  // CATHFLOW_TSAN
