find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
find_package(NLopt REQUIRED)

add_library(bedtwin_analysis STATIC benchlog.cpp import.cpp signal.cpp track_model.cpp causes.cpp synth.cpp compare.cpp diagnose.cpp plot.cpp report.cpp blind.cpp reduce.cpp confirm.cpp)
target_include_directories(bedtwin_analysis PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(bedtwin_analysis PUBLIC bedtwin_db bedtwin_common bedtwin_loading bedtwin_coupling nlohmann_json::nlohmann_json
                      Eigen3::Eigen PkgConfig::FFTW3 PkgConfig::CAIRO NLopt::nlopt OpenMP::OpenMP_CXX)
