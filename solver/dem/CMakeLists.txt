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
  surface_angle.cpp
)
target_include_directories(bedtwin_dem PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(bedtwin_dem PUBLIC bedtwin_common Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json PRIVATE bedtwin_version)
# The contact law takes several square roots per contact; without errno the compiler emits the
# bare instruction instead of a compare and a branch to the library call after each (the results
# are the same: the arguments are never negative, and nothing here reads errno).
set_source_files_properties(system.cpp mesh_contact.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
