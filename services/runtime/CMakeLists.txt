# The shared service runtime: bus interface, Fast DDS and in-memory buses,
# typed topics, spec loading and service conventions.
set(DEFAULTS_PBTXT ${PROJECT_SOURCE_DIR}/deploy/experiments/defaults.pbtxt)
set(DEFAULTS_CC ${CMAKE_CURRENT_BINARY_DIR}/default_spec.cc)
add_custom_command(
  OUTPUT ${DEFAULTS_CC}
  COMMAND ${CMAKE_COMMAND} -DIN=${DEFAULTS_PBTXT} -DOUT=${DEFAULTS_CC}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake
  DEPENDS ${DEFAULTS_PBTXT} ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake
  COMMENT "Embedding deploy/experiments/defaults.pbtxt")

direx_library(direx_runtime
  SOURCES bus.cc envelope.cc memory_bus.cc dds_bus.cc syscall_shim.cc spec.cc spec_check.cc shm_clean.cc service.cc component.cc process.cc security.cc ${DEFAULTS_CC}
  DEPS direx_idl fastrtps fastcdr OpenSSL::Crypto CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json
  TESTS bus_test.cc spec_test.cc syscall_shim_test.cc process_test.cc shm_clean_test.cc
        security_files_test.cc
  TEST_DEPS direx_test_support
  LABELS runtime)
target_compile_definitions(direx_runtime PUBLIC DIREX_VERSION="${PROJECT_VERSION}")
