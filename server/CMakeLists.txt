# The dashboard page is compiled into the server (no files to install next to it).
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS dashboard/index.html)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/dashboard/index.html BEDTWIN_DASHBOARD_HTML)
configure_file(dashboard/dashboard_html.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/dashboard_html.cpp @ONLY)
add_library(bedtwin_server STATIC server.cpp jobs.cpp http.cpp metrics.cpp ${CMAKE_CURRENT_BINARY_DIR}/dashboard_html.cpp)
target_link_libraries(bedtwin_server PUBLIC bedtwin_analysis bedtwin_protocol bedtwin_program bedtwin_db spdlog::spdlog fmt::fmt Boost::boost Threads::Threads)
add_executable(bedtwin-server main.cpp)
target_link_libraries(bedtwin-server PRIVATE bedtwin_server bedtwin_version CLI11::CLI11)
