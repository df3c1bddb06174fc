add_library(bedtwin_verify STATIC report.cpp)
target_link_libraries(bedtwin_verify PUBLIC bedtwin_dem bedtwin_mfbd bedtwin_bed)
