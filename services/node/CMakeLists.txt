# direx-node: several components in one process on the in-memory bus.
add_executable(direx-node node_main.cc)
target_compile_options(direx-node PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-node PRIVATE direx_sim_runner direx_controller_component direx_trainer_component direx_player_component direx_monitor_bus)
