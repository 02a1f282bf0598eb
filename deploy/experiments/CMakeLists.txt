# Experiment tools that are not services (docs/RESULTS.md names the commands).
# switch_blend: the switch and blend tests of issue 13 on a trained run (not named direx-*:
# those are services and answer --describe, tests/integration/describe_test.cc).
add_executable(switch_blend switch_blend.cc)
target_compile_options(switch_blend PRIVATE ${DIREX_WARNINGS})
target_link_libraries(switch_blend PRIVATE direx_sim direx_learner direx_monitor_behaviour
                      direx_idl nlohmann_json::nlohmann_json)
