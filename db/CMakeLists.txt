find_package(OpenSSL REQUIRED COMPONENTS Crypto)
add_library(bedtwin_db STATIC sqlite.cpp store.cpp run_file.cpp)
target_include_directories(bedtwin_db PUBLIC ${PROJECT_SOURCE_DIR} PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(bedtwin_db PUBLIC bedtwin_common SQLite::SQLite3 PRIVATE ${HDF5_C_LIBRARIES} OpenSSL::Crypto)
