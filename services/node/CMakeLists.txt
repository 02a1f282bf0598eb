# direx-node: several components in one process on the in-memory bus.
add_executable(direx-node node_main.cc)
target_compile_options(direx-node PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-node PRIVATE direx_sim_runner direx_controller_component direx_trainer_component direx_player_component direx_monitor_bus)

# The sim and controller components in one process, as direx-node runs them.
direx_test(in_process_loop_test ${PROJECT_SOURCE_DIR}/tests/services/node/in_process_loop_test.cc
           DEPS direx_sim_runner direx_controller_component)
