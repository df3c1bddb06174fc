find_package(Qhull REQUIRED CONFIG)
add_library(bedtwin_bed
  stone.cpp
  sphere_fill.cpp
  gradation.cpp
  calibrate.cpp
  verification.cpp
  geometry.cpp
  deposit.cpp
  builder.cpp
)
target_include_directories(bedtwin_bed PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(bedtwin_bed PUBLIC bedtwin_dem Eigen3::Eigen nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX PRIVATE Qhull::qhull_r)
