# Multi-process integration tests: real processes over DDS on loopback, each
# test on its own domain id (see the comment at the top of each file).
add_library(direx_test_support STATIC ${PROJECT_SOURCE_DIR}/tests/support/support.cc)
target_include_directories(direx_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(direx_test_support PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx_test_support PUBLIC direx_runtime Threads::Threads)
target_compile_definitions(direx_test_support PRIVATE DIREX_DEFAULT_BIN_DIR="${CMAKE_BINARY_DIR}/bin")

direx_test(demo_test demo_test.cc DEPS direx_runtime direx_test_support LABELS integration)
direx_test(describe_test describe_test.cc DEPS direx_runtime direx_test_support LABELS integration)
direx_test(network_safety_test network_safety_test.cc DEPS direx_test_support LABELS integration)
direx_test(lockstep_test lockstep_test.cc DEPS direx_test_support LABELS integration)
direx_test(launcher_test launcher_test.cc DEPS direx_test_support LABELS integration)
direx_test(failover_test failover_test.cc DEPS direx_test_support LABELS integration)
# One label only: a second one is lost on its way through gtest_discover_tests
# (the test then ran in the default suite, 208 s).
direx_test(scale_long_test scale_long_test.cc DEPS direx_test_support nlohmann_json::nlohmann_json
           LABELS long)
# tests/bench/soak.sh for 5 minutes (docs/BENCHMARKS.md "Soak").
direx_test(soak_long_test soak_long_test.cc DEPS direx_test_support LABELS long)

# The deliberately late reader of the start-barrier test.
add_executable(direx-test-slow-reader slow_reader.cc)
target_compile_options(direx-test-slow-reader PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-test-slow-reader PRIVATE direx_runtime)
target_link_libraries(launcher_test PRIVATE direx_mcap direx_idl)
add_dependencies(launcher_test direx direx-node direx-sim direx-controller direx-monitor
                 direx-test-slow-reader)

# Explore, train, tour (docs/primitives.md), in one process and over DDS.
direx_test(primitives_run_test primitives_run_test.cc DEPS direx_test_support direx_idl nlohmann_json::nlohmann_json
           LABELS integration)
add_dependencies(primitives_run_test direx direx-node direx-sim direx-controller direx-monitor
                 direx-trainer direx-player)
# The player's motors win over the controller's; kill -9 hands the robot back.
direx_test(ownership_test ownership_test.cc DEPS direx_test_support direx_learner LABELS integration)
add_dependencies(ownership_test direx-sim direx-controller direx-player)
direx_test(sweep_test sweep_test.cc DEPS direx_test_support LABELS integration)
add_dependencies(sweep_test direx direx-node direx-sim direx-controller direx-monitor)
direx_test(sweep_slurm_test sweep_slurm_test.cc DEPS direx_test_support LABELS integration)
add_dependencies(sweep_slurm_test direx direx-node direx-sim direx-controller direx-monitor)
# Every integration test builds the binaries the integration tests start, so
# that `tests_integration` (deploy/test.sh's ThreadSanitizer scope) has them.
foreach(t demo_test describe_test network_safety_test lockstep_test failover_test launcher_test)
  add_dependencies(${t} direx direx-node direx-sim direx-controller direx-monitor
                   direx-demo-ping direx-demo-pong direx-test-slow-reader)
endforeach()

# DDS Security (docs/security.md): certificates, permissions, refused peers.
direx_test(security_test security_test.cc DEPS direx_test_support nlohmann_json::nlohmann_json
           LABELS integration)
add_dependencies(security_test direx direx-sim direx-controller direx-monitor direx-player
                 direx-trainer)
# Across hosts: network namespaces with their own sshd, made by the test (root only).
direx_test(hosts_test hosts_test.cc DEPS direx_test_support LABELS integration)
target_link_libraries(hosts_test PRIVATE direx_mcap direx_idl)
add_dependencies(hosts_test direx direx-node direx-sim direx-controller direx-monitor)

# Supervision (docs/runtime.md): restarts, a sim that holds, the recorder's
# segments; chaos: random SIGKILLs of a free-running run (the 10-minute one is `long`).
direx_test(supervision_test supervision_test.cc DEPS direx_test_support nlohmann_json::nlohmann_json
           LABELS integration)
direx_test(chaos_test chaos_test.cc DEPS direx_test_support nlohmann_json::nlohmann_json
           LABELS integration)
direx_test(chaos_long_test chaos_test.cc DEPS direx_test_support nlohmann_json::nlohmann_json
           LABELS long)
target_compile_definitions(chaos_long_test PRIVATE DIREX_CHAOS_LONG)
foreach(t supervision_test chaos_test chaos_long_test)
  add_dependencies(${t} direx direx-sim direx-controller direx-monitor)
  # GCC 12 sees possible null pointers in nlohmann's inlined conversions.
  target_compile_options(${t} PRIVATE -Wno-null-dereference)
endforeach()
