# Benchmarks (not tests): built into build/bench/, run by hand; numbers go to
# docs/BENCHMARKS.md with the command that produced them.
add_executable(transport_bench transport_bench.cc)
target_compile_options(transport_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(transport_bench PRIVATE direx_runtime direx_test_support CLI11::CLI11)
target_compile_definitions(transport_bench PRIVATE DIREX_DEFAULT_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
set_target_properties(transport_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

# The primitive player and the trainer (issue 13; docs/BENCHMARKS.md "Primitives").
add_executable(player_loop_bench player_loop_bench.cc)
target_compile_options(player_loop_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(player_loop_bench PRIVATE direx_player_component direx_sim_runner
                      direx_test_support CLI11::CLI11)
target_compile_definitions(player_loop_bench PRIVATE DIREX_DEFAULT_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
                                                     DIREX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(player_loop_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
add_dependencies(player_loop_bench direx-sim direx-player)

add_executable(trainer_live_bench trainer_live_bench.cc)
target_compile_options(trainer_live_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(trainer_live_bench PRIVATE direx_runtime direx_test_support CLI11::CLI11)
target_compile_definitions(trainer_live_bench PRIVATE DIREX_DEFAULT_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
                                                      DIREX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(trainer_live_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
add_dependencies(trainer_live_bench direx-sim direx-controller direx-trainer)

# The physics alone of a fleet (issue 15; docs/BENCHMARKS.md "Fleet speed").
add_executable(fleet_physics_bench fleet_physics_bench.cc)
target_compile_options(fleet_physics_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(fleet_physics_bench PRIVATE direx_sim direx_runtime CLI11::CLI11)
target_include_directories(fleet_physics_bench PRIVATE ${PROJECT_SOURCE_DIR})
set_target_properties(fleet_physics_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
