// Runs a function over [0, n) in contiguous blocks, on the calling thread or with TBB.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace inspire {

// Calls fn(begin, end) on disjoint blocks covering [0, n): once with (0, n) on the calling
// thread when threads == 1 or n <= grain, else in blocks of about `grain` items over TBB's
// threads, in a task arena of `threads` when threads > 1 (0: TBB's default concurrency).
// fn must be safe to call from several threads at once in the parallel case.
template <class Fn>
void parallel_blocks(int n, int threads, int grain, const Fn& fn) {
  if (n <= 0) return;
  if (threads == 1 || n <= grain) {
    fn(0, n);
    return;
  }
  auto body = [&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, n, grain),
                      [&](const tbb::blocked_range<int>& r) { fn(r.begin(), r.end()); });
  };
  if (threads > 1) {
    tbb::task_arena arena(threads);
    arena.execute(body);
  } else {
    body();
  }
}

}  // namespace inspire
