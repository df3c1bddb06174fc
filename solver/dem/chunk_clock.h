#pragma once
#include <vector>

namespace bedtwin::dem {

// What each chunk of a pass cost its thread: seconds summed over the calls since the split was
// made, with the work units the split gave each chunk. Timing decides only where the chunks end,
// never a result (see parallel_bounds).
struct ChunkClock {
  struct alignas(64) Seconds {  // a cache line each: every thread adds to its own
    double s = 0.0;
  };
  std::vector<Seconds> busy;
  std::vector<double> work;   // per chunk, in the split being timed
  std::vector<double> share;  // each chunk's target share of the work (empty: equal)
};

}  // namespace bedtwin::dem
