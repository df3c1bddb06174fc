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

#include "solver/dem/chunk_clock.h"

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
// parallel_chunks: the same with each chunk's number given, f(k, lo, hi) for k < threads, and
// the even split where the boundaries do not fit; every chunk is called, empty ones too (a pass
// that keeps something per chunk finds it set up).
template <class F>
inline void parallel_chunks(int n, const std::vector<int>& bounds, int threads, F&& f) {
  const int nk = std::max(threads, 1);
  const bool fit = static_cast<int>(bounds.size()) == nk + 1 && bounds.front() == 0 && bounds.back() == n;
  auto lo = [&](int k) { return fit ? bounds[static_cast<std::size_t>(k)] : static_cast<int>(static_cast<long long>(n) * k / nk); };
  if (nk == 1 || n <= 1) {
    for (int k = 0; k < nk; ++k) f(k, lo(k), lo(k + 1));
    return;
  }
#pragma omp parallel num_threads(nk)
  {
    const int t = omp_get_thread_num(), nt = omp_get_num_threads();
    for (int k = t; k < nk; k += nt) f(k, lo(k), lo(k + 1));
  }
}

// With a clock whose chunk count matches, each chunk's time is added to it.
template <class F>
inline void parallel_bounds(int n, const std::vector<int>& bounds, int threads, F&& f, ChunkClock* clock = nullptr) {
  if (threads <= 1 || n <= 1 || static_cast<int>(bounds.size()) != threads + 1 || bounds.front() != 0 || bounds.back() != n) {
    parallel_range(n, threads, f);
    return;
  }
  if (clock && static_cast<int>(clock->busy.size()) != threads) clock = nullptr;
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num(), nt = omp_get_num_threads();
    for (int k = t; k < threads; k += nt) {
      const double t0 = clock ? omp_get_wtime() : 0.0;
      f(bounds[k], bounds[k + 1]);
      if (clock) clock->busy[static_cast<std::size_t>(k)].s += omp_get_wtime() - t0;
    }
  }
}

// Boundaries splitting [0, weight.size()) into `threads` contiguous chunks of about equal total
// weight, or of the given shares of it (`threads` fractions summing to one): each chunk's end is
// the first index where the running sum reaches the shares up to it.
inline std::vector<int> balanced_bounds(const std::vector<std::int64_t>& weight, int threads,
                                        const std::vector<double>& shares = {}) {
  const int n = static_cast<int>(weight.size());
  std::vector<int> b(static_cast<std::size_t>(std::max(threads, 1)) + 1, n);
  b[0] = 0;
  std::int64_t total = 0;
  for (std::int64_t w : weight) total += w;
  const bool given = static_cast<int>(shares.size()) == threads;
  std::int64_t run = 0;
  double upto = 0.0;
  int i = 0;
  for (int t = 1; t < threads; ++t) {
    upto += given ? shares[static_cast<std::size_t>(t - 1)] : 0.0;
    const std::int64_t share = given ? static_cast<std::int64_t>(static_cast<double>(total) * upto) : total * t / threads;
    while (i < n && run < share) run += weight[static_cast<std::size_t>(i++)];
    b[static_cast<std::size_t>(t)] = i;
  }
  return b;
}

// The clock's shares after the chunks it timed: each chunk's rate (work per second) measured,
// the shares moved halfway to those rates, none below half of equal (a thread held up once
// does not empty its chunk). Fewer than a millisecond timed changes nothing. The clock is
// then cleared for the next split.
inline void retune_shares(ChunkClock& c, int threads) {
  const auto nt = static_cast<std::size_t>(std::max(threads, 1));
  if (c.share.size() != nt) c.share.assign(nt, 1.0 / static_cast<double>(nt));
  bool timed = c.busy.size() == nt && c.work.size() == nt;
  double total_s = 0.0;
  for (std::size_t k = 0; timed && k < nt; ++k) {
    timed = c.busy[k].s > 0.0 && c.work[k] > 0.0;
    total_s += c.busy[k].s;
  }
  if (timed && total_s >= 1e-3) {
    std::vector<double> rate(nt);
    double sum = 0.0;
    for (std::size_t k = 0; k < nt; ++k) sum += rate[k] = c.work[k] / c.busy[k].s;
    const double floor = 0.5 / static_cast<double>(nt);
    double above = 0.0;  // the shares above the floor, scaled below so that all sum to one
    for (std::size_t k = 0; k < nt; ++k) {
      c.share[k] = std::max(0.5 * c.share[k] + 0.5 * rate[k] / sum, floor);
      above += c.share[k] - floor;
    }
    for (double& s : c.share) s = floor + (s - floor) * (1.0 - static_cast<double>(nt) * floor) / above;
  }
  c.busy.assign(nt, {});
  c.work.assign(nt, 0.0);
}

// The work each chunk of `bounds` holds (for the clock that times them).
inline void record_work(ChunkClock& c, const std::vector<std::int64_t>& weight, const std::vector<int>& bounds) {
  c.work.assign(bounds.size() > 0 ? bounds.size() - 1 : 0, 0.0);
  for (std::size_t k = 0; k + 1 < bounds.size(); ++k)
    for (int i = bounds[k]; i < bounds[k + 1]; ++i) c.work[k] += static_cast<double>(weight[static_cast<std::size_t>(i)]);
}

}  // namespace bedtwin::dem
