add_library(bedtwin_program STATIC program.cpp analysis_jobs.cpp bed_jobs.cpp bed_figures.cpp)
target_link_libraries(bedtwin_program PUBLIC bedtwin_paper bedtwin_probes bedtwin_bed bedtwin_analysis bedtwin_coupling bedtwin_dem bedtwin_db bedtwin_version nlohmann_json::nlohmann_json fmt::fmt)
