# Benchmarks (not tests): built into build/bench/, run by hand; numbers go to
# docs/BENCHMARKS.md with the command that produced them.
add_executable(transport_bench transport_bench.cc)
target_compile_options(transport_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(transport_bench PRIVATE direx_runtime direx_test_support CLI11::CLI11)
target_compile_definitions(transport_bench PRIVATE DIREX_DEFAULT_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
set_target_properties(transport_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
