# Micro-benchmarks of the contact kernels (Google Benchmark). The whole-case benchmarks side by
# side with the peer run through `bedtwin bench dem`.
if(BEDTWIN_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bedtwin-microbench microbench.cpp)
  target_link_libraries(bedtwin-microbench PRIVATE bedtwin_dem bedtwin_mfbd benchmark::benchmark)
endif()
