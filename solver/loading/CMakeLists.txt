add_library(bedtwin_loading STATIC loading.cpp actuator.cpp)
target_include_directories(bedtwin_loading PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(bedtwin_loading PUBLIC nlohmann_json::nlohmann_json)
