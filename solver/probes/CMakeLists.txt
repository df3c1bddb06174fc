add_library(bedtwin_probes STATIC probes.cpp)
target_include_directories(bedtwin_probes PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(bedtwin_probes PUBLIC bedtwin_bed bedtwin_loading bedtwin_common nlohmann_json::nlohmann_json)
