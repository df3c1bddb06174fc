add_library(bedtwin_mfbd STATIC hex8.cpp mesh.cpp model.cpp modal.cpp beam_theory.cpp pad.cpp rail.cpp vtk.cpp verification.cpp)
target_include_directories(bedtwin_mfbd PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(bedtwin_mfbd PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json bedtwin_common)
