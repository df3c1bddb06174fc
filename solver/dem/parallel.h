#pragma once
// parallel_range: [0, n) split into one contiguous chunk per thread of an OpenMP team when
// threads > 1; one call over the whole range otherwise. A serial `#pragma omp parallel
// if(false)` region still enters the runtime (team set-up, barrier, futex calls) every time,
// which small systems stepped millions of times (calibration tests, one stone per thread) must
// not pay for; and the loop stays inside the body, so it compiles as the plain loop it was.
// Results never depend on the split (each index writes only its own outputs).
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <vector>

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

// The same with the chunk boundaries given (bounds[t] .. bounds[t+1] for thread t, `threads` + 1
// entries ending at n), so chunks of unequal length can carry equal work. Boundaries that do not
// fit (another thread count or length) fall back to the even split. A team smaller than asked
// for takes the chunks round-robin. Results never depend on the split, as above.
template <class F>
inline void parallel_bounds(int n, const std::vector<int>& bounds, int threads, F&& f) {
  if (threads <= 1 || n <= 1 || static_cast<int>(bounds.size()) != threads + 1 || bounds.front() != 0 || bounds.back() != n) {
    parallel_range(n, threads, f);
    return;
  }
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num(), nt = omp_get_num_threads();
    for (int k = t; k < threads; k += nt) f(bounds[k], bounds[k + 1]);
  }
}

// Boundaries splitting [0, weight.size()) into `threads` contiguous chunks of about equal total
// weight (each chunk's end is the first index where the running sum reaches its share).
inline std::vector<int> balanced_bounds(const std::vector<std::int64_t>& weight, int threads) {
  const int n = static_cast<int>(weight.size());
  std::vector<int> b(static_cast<std::size_t>(std::max(threads, 1)) + 1, n);
  b[0] = 0;
  std::int64_t total = 0;
  for (std::int64_t w : weight) total += w;
  std::int64_t run = 0;
  int i = 0;
  for (int t = 1; t < threads; ++t) {
    const std::int64_t share = total * t / threads;
    while (i < n && run < share) run += weight[static_cast<std::size_t>(i++)];
    b[static_cast<std::size_t>(t)] = i;
  }
  return b;
}

}  // namespace bedtwin::dem
