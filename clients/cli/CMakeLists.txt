add_executable(bedtwin main.cpp remote.cpp analysis_cmds.cpp bed_cmds.cpp)
target_link_libraries(bedtwin PRIVATE bedtwin_paper bedtwin_program bedtwin_analysis bedtwin_probes bedtwin_bed bedtwin_protocol bedtwin_coupling bedtwin_verify bedtwin_dem bedtwin_version CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt)
