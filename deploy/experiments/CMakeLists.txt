# Experiment tools that are not services (docs/RESULTS.md names the commands).
# direx-switch-blend: the switch and blend tests of issue 13 on a trained run.
add_executable(direx-switch-blend switch_blend.cc)
target_compile_options(direx-switch-blend PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-switch-blend PRIVATE direx_sim direx_learner direx_monitor_behaviour
                      direx_idl nlohmann_json::nlohmann_json)
