# See the top-level CMakeLists.txt for direx_library().
direx_library(direx_learner
  SOURCES esn.cc conceptor.cc kernels.cc kernels_avx2.cc kernels_avx512.cc metrics.cc signals.cc model_io.cc series_io.cc
  DEPS Eigen3::Eigen direx_idl
  TESTS esn_test.cc conceptor_test.cc learner_metrics_test.cc model_io_test.cc series_io_test.cc)

# Only these files are built for AVX2 + FMA (and AVX-512); they are called
# after a CPU check and keep their Eigen instantiations private (see them).
set_source_files_properties(kernels_avx2.cc PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
set_source_files_properties(kernels_avx512.cc PROPERTIES COMPILE_OPTIONS
  "-mavx2;-mfma;-mavx512f;-mavx512vl;-mavx512dq")

add_executable(direx-esn cli/direx_esn.cc cli/experiments.cc cli/sweep.cc cli/user_data.cc)
set_target_properties(direx-esn PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_compile_options(direx-esn PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-esn PRIVATE direx_learner CLI11::CLI11 nlohmann_json::nlohmann_json)

# Benchmarks (tests/bench/learner_*.cc); not part of the test run.
add_executable(learner_bench ${PROJECT_SOURCE_DIR}/tests/bench/learner_bench.cc)
target_compile_options(learner_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(learner_bench PRIVATE direx_learner benchmark::benchmark)

# Runs the real direx-esn on users' files (tests/learner/esn_cli_test.cc).
direx_test(esn_cli_test ${PROJECT_SOURCE_DIR}/tests/learner/esn_cli_test.cc DEPS direx_learner)
target_sources(esn_cli_test PRIVATE cli/experiments.cc)
add_dependencies(esn_cli_test direx-esn)
