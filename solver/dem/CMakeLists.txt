add_library(bedtwin_dem
  material.cpp
  clump.cpp
  system.cpp
  generate.cpp
  vtk_writer.cpp
  scene.cpp
  verification.cpp
  impact_reference.cpp
  bench_cases.cpp
  checkpoint.cpp
  mesh.cpp
  mesh_contact.cpp
  reorder.cpp
  resume_journal.cpp
)
target_include_directories(bedtwin_dem PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(bedtwin_dem PUBLIC bedtwin_common Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
