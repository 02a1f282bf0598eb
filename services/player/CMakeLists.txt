# See the top-level CMakeLists.txt for direx_library().
# The primitive player as a component over a Bus (docs/primitives.md).
direx_library(direx_player_component
  SOURCES player_component.cc
  DEPS direx_learner direx_runtime
  TESTS player_component_test.cc)

add_executable(direx-player player_main.cc)
target_compile_options(direx-player PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-player PRIVATE direx_player_component)
