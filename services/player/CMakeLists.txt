# See the top-level CMakeLists.txt for direx_library().
# The primitive player as a component over a Bus (docs/primitives.md).
direx_library(direx_player_component
  SOURCES player_component.cc
  DEPS direx_learner direx_runtime
  TESTS player_component_test.cc)

add_executable(direx-player player_main.cc)
target_compile_options(direx-player PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-player PRIVATE direx_player_component)

# Benchmark (not a test): one player step, library and component (docs/BENCHMARKS.md).
add_executable(player_bench ${PROJECT_SOURCE_DIR}/tests/bench/player_bench.cc)
target_compile_options(player_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(player_bench PRIVATE direx_player_component benchmark::benchmark)
set_target_properties(player_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
