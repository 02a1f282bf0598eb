# The launcher: `direx run SPEC`. It links no physics and no algorithm: it
# loads, wires, starts, supervises, and leaves the analysis to direx-monitor.
direx_library(direx_launch
  SOURCES launcher/wiring.cc
  DEPS direx_idl nlohmann_json::nlohmann_json
  TESTS wiring_test.cc)
add_executable(direx launcher/launcher.cc)
target_compile_options(direx PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx PRIVATE direx_launch direx_runtime CLI11::CLI11)
