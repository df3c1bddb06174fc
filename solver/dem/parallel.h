#pragma once
// parallel_range: [0, n) split into one contiguous chunk per thread of an OpenMP team when
// threads > 1; one call over the whole range otherwise. A serial `#pragma omp parallel
// if(false)` region still enters the runtime (team set-up, barrier, futex calls) every time,
// which small systems stepped millions of times (calibration tests, one stone per thread) must
// not pay for; and the loop stays inside the body, so it compiles as the plain loop it was.
// Results never depend on the split (each index writes only its own outputs).
#include <omp.h>

namespace bedtwin::dem {

template <class F>
inline void parallel_range(int n, int threads, F&& f) {
  if (threads > 1 && n > 1) {
#pragma omp parallel num_threads(threads)
    {
      const long long t = omp_get_thread_num(), nt = omp_get_num_threads();
      f(static_cast<int>(n * t / nt), static_cast<int>(n * (t + 1) / nt));
    }
  } else {
    f(0, n);
  }
}

}  // namespace bedtwin::dem
