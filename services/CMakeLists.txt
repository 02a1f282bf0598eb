add_subdirectory(runtime)
add_subdirectory(demo)
add_subdirectory(controller)
