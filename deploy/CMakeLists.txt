# The launcher: `direx run SPEC`.
direx_library(direx_launcher_lib
  SOURCES launcher/run_summary.cc
  DEPS direx_hk_loop direx_mcap direx_runtime nlohmann_json::nlohmann_json)
add_executable(direx launcher/launcher.cc)
target_compile_options(direx PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx PRIVATE direx_launcher_lib CLI11::CLI11)
