add_library(bedtwin_protocol STATIC jsonrpc.cpp client.cpp)
target_include_directories(bedtwin_protocol PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(bedtwin_protocol PUBLIC nlohmann_json::nlohmann_json Boost::boost Threads::Threads)
