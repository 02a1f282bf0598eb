# See the top-level CMakeLists.txt for direx_library().
# The homeokinetic controller as a library without DDS (specs/homeokinesis.md §1–2).
direx_library(direx_homeokinesis
  SOURCES homeokinesis.cc sensor_noise.cc
  DEPS Eigen3::Eigen
  TESTS homeokinesis_test.cc homeokinesis_alloc_test.cc sensor_noise_test.cc)

# Google Benchmark of the control step (docs/benchmarks/controller.md).
add_executable(controller_bench ${PROJECT_SOURCE_DIR}/tests/bench/controller_bench.cc)
target_compile_options(controller_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(controller_bench PRIVATE direx_homeokinesis benchmark::benchmark)
