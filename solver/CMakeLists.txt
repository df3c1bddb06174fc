add_subdirectory(dem)
