// cathflow::sys::parallel_for — tbb::parallel_for for node code, with the hand-over to TBB's
// workers visible to ThreadSanitizer.
//
// A node that splits its own work with tbb::parallel_for writes its inputs on the calling thread
// and reads them on TBB's workers; the edge between the two lies in libtbb.so, which TSan cannot
// see, so every such read would be reported. These wrappers give TBB a body that releases at its
// address whenever it is copied into a task (the caller's state, then each splitting thread's),
// acquires there before it runs a chunk, and releases each chunk's results to the caller, which
// acquires them after the loop. Chunks run on different threads get no edge between them except
// through a split, so most races between two chunks are still reported. Outside TSan builds these
// are tbb::parallel_for.
#pragma once

#include <tbb/parallel_for.h>

#include "core/sys/tsan.hpp"

namespace cathflow::sys {

#if defined(CATHFLOW_TSAN)
namespace detail {
// The body as TBB copies it into its tasks (one copy per split, made on the splitting thread, run
// on whichever thread steals it): released at its address by each copy, acquired there before
// the copy is read; each run releases `end`, which the caller acquires after the loop.
template <class Body>
struct TsanBody {
  const Body* body;
  char* end;
  TsanBody(const Body& b, char* e) : body(&b), end(e) { tsan_release(this); }
  TsanBody(const TsanBody& o) {
    tsan_acquire(&o);
    body = o.body;
    end = o.end;
    tsan_release(this);
  }
  TsanBody& operator=(const TsanBody&) = delete;
  template <class Arg>
  void operator()(const Arg& a) const {
    tsan_acquire(this);
    (*body)(a);
    tsan_release(end);
  }
};
}  // namespace detail
#endif

/// tbb::parallel_for(range, body).
template <class Range, class Body>
void parallel_for(const Range& range, const Body& body) {
#if defined(CATHFLOW_TSAN)
  char end = 0;  // the sync object of this call's "a chunk ended" -> "the loop returned"
  tbb::parallel_for(range, detail::TsanBody<Body>(body, &end));
  tsan_acquire(&end);
#else
  tbb::parallel_for(range, body);
#endif
}

/// tbb::parallel_for(first, last, body): body(i) for every i in [first, last).
template <class Index, class Body>
void parallel_for(Index first, Index last, const Body& body) {
#if defined(CATHFLOW_TSAN)
  char end = 0;
  tbb::parallel_for(first, last, detail::TsanBody<Body>(body, &end));
  tsan_acquire(&end);
#else
  tbb::parallel_for(first, last, body);
#endif
}

}  // namespace cathflow::sys
