add_subdirectory(common)
add_subdirectory(dem)
add_subdirectory(program)
