add_library(bedtwin_common STATIC atomic_file.cpp folder_lock.cpp)
target_include_directories(bedtwin_common PUBLIC ${PROJECT_SOURCE_DIR})
