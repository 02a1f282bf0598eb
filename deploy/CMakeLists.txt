# The launcher: `direx run SPEC`. It links no physics and no algorithm: it
# loads, wires, starts, supervises, and leaves the analysis to direx-monitor.
direx_library(direx_launch
  SOURCES launcher/wiring.cc launcher/remote.cc launcher/restart.cc
  DEPS direx_idl nlohmann_json::nlohmann_json
  TESTS wiring_test.cc remote_test.cc restart_test.cc
  TEST_DEPS direx_runtime)
# Sweeps: `direx sweep SPEC` (sweep/runner.h), local pool or Slurm job arrays.
direx_library(direx_sweep
  SOURCES sweep/design.cc sweep/stats.cc sweep/results.cc sweep/plots.cc sweep/slurm.cc
          sweep/runner.cc sweep/command.cc
  DEPS direx_runtime nlohmann_json::nlohmann_json CLI11::CLI11
  TESTS sweep_design_test.cc sweep_stats_test.cc sweep_results_test.cc)
# DDS Security: `direx security init DIR` and the launcher's identity hand-out.
direx_library(direx_security_cli
  SOURCES security/security_cli.cc
  DEPS direx_runtime CLI11::CLI11)
add_executable(direx launcher/launcher.cc)
target_compile_options(direx PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx PRIVATE direx_launch direx_sweep direx_security_cli direx_runtime CLI11::CLI11)
add_subdirectory(experiments)
