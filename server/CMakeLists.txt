add_library(bedtwin_server STATIC server.cpp jobs.cpp http.cpp metrics.cpp)
target_link_libraries(bedtwin_server PUBLIC bedtwin_protocol bedtwin_program bedtwin_db spdlog::spdlog fmt::fmt Boost::boost Threads::Threads)
add_executable(bedtwin-server main.cpp)
target_link_libraries(bedtwin-server PRIVATE bedtwin_server bedtwin_version CLI11::CLI11)
