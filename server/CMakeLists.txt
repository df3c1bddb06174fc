add_executable(bedtwin-server main.cpp)
target_link_libraries(bedtwin-server PRIVATE bedtwin_version CLI11::CLI11 spdlog::spdlog fmt::fmt Boost::boost Threads::Threads)
