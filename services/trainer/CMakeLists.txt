# See the top-level CMakeLists.txt for direx_library().
# The conceptor trainer as a component over a Bus (docs/primitives.md).
direx_library(direx_trainer_component
  SOURCES trainer_component.cc
  DEPS direx_learner direx_monitor_behaviour direx_runtime nlohmann_json::nlohmann_json
  TESTS trainer_component_test.cc)

add_executable(direx-trainer trainer_main.cc)
target_compile_options(direx-trainer PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-trainer PRIVATE direx_trainer_component direx_monitor_bus CLI11::CLI11)
