add_library(bedtwin_analysis STATIC benchlog.cpp import.cpp)
target_include_directories(bedtwin_analysis PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(bedtwin_analysis PUBLIC bedtwin_db bedtwin_common nlohmann_json::nlohmann_json)
