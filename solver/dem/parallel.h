#pragma once
// parallel_for: an OpenMP static loop when threads > 1, a plain loop otherwise. A serial
// `#pragma omp parallel if(false)` region still enters the runtime (team set-up, barrier,
// futex calls) every time; small systems stepped millions of times (calibration tests, one
// stone per thread) must not pay for it.
namespace bedtwin::dem {

template <class F>
inline void parallel_for(int n, int threads, F&& f) {
  if (threads > 1) {
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int i = 0; i < n; ++i) f(i);
  } else {
    for (int i = 0; i < n; ++i) f(i);
  }
}

}  // namespace bedtwin::dem
