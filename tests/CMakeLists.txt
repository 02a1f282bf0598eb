# Unit tests are declared next to their libraries (direx_library TESTS);
# this folder adds the multi-process integration tests and the benchmarks.
add_subdirectory(integration)
add_subdirectory(bench)
