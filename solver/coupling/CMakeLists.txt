add_library(bedtwin_coupling STATIC interface.cpp coupled.cpp rails.cpp scene.cpp set_aside.cpp verification.cpp)
target_include_directories(bedtwin_coupling PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(bedtwin_coupling PUBLIC bedtwin_dem bedtwin_mfbd bedtwin_bed bedtwin_probes)
