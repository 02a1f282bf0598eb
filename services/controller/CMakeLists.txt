# See the top-level CMakeLists.txt for direx_library().
# The homeokinetic controller as a library without DDS (specs/homeokinesis.md §1–2).
direx_library(direx_homeokinesis
  SOURCES homeokinesis.cc sensor_noise.cc motor_noise.cc
  DEPS Eigen3::Eigen
  TESTS homeokinesis_test.cc homeokinesis_alloc_test.cc sensor_noise_test.cc motor_noise_test.cc)

# ControllerConfig (protobuf) -> Params.
direx_library(direx_controller_config
  SOURCES controller_config.cc
  DEPS direx_homeokinesis direx_idl
  TESTS controller_config_test.cc)

# The controller as a component over a Bus (in its own process or in direx-node).
direx_library(direx_controller_component
  SOURCES controller_component.cc
  DEPS direx_controller_config direx_runtime
  TESTS controller_component_test.cc)

# Google Benchmark of the control step (docs/benchmarks/controller.md).
add_executable(controller_bench ${PROJECT_SOURCE_DIR}/tests/bench/controller_bench.cc)
target_compile_options(controller_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(controller_bench PRIVATE direx_homeokinesis benchmark::benchmark)
