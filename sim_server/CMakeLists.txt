# See the top-level CMakeLists.txt for direx_library().
# Simbody robot models (sphere with three masses, hexapod) as a library without DDS.
direx_library(direx_sim SIMBODY
  SOURCES world.cc model.cc params.cc
  DEPS direx_idl
  TESTS world_test.cc sphere_test.cc hexapod_test.cc energy_test.cc orientation_limit_test.cc)

# Long experiments (integrator sweeps against the error-controlled reference).
direx_test(sim_accuracy_long_test ${PROJECT_SOURCE_DIR}/tests/sim_server/sim_accuracy_long_test.cc
           DEPS direx_sim LABELS long)

# Speed benchmark: in-process, 100 Hz control (docs/benchmarks/sim.md).
add_executable(sim_bench ${PROJECT_SOURCE_DIR}/tests/bench/sim_bench.cc)
target_compile_options(sim_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(sim_bench PRIVATE direx_sim benchmark::benchmark)

# direx-sim: the models as a service on the DDS runtime.
direx_library(direx_sim_runner
  SOURCES runner.cc
  DEPS direx_sim direx_runtime
  TESTS sim_runner_test.cc
  TEST_DEPS direx_test_support)
add_executable(direx-sim sim_main.cc)
target_compile_options(direx-sim PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-sim PRIVATE direx_sim_runner)

# The numbers of docs/results/sim.md.
add_executable(sim_results ${PROJECT_SOURCE_DIR}/tests/bench/sim_results.cc)
target_compile_options(sim_results PRIVATE ${DIREX_WARNINGS})
target_link_libraries(sim_results PRIVATE direx_sim)
