# libFuzzer targets (configure with -DDIREX_FUZZ=ON and Debian's clang-14;
# tests/fuzz/run.sh does both, builds them and runs each on its corpus).
# Everything in such a build is compiled with -fsanitize=fuzzer-no-link plus
# AddressSanitizer and UndefinedBehaviorSanitizer (top-level CMakeLists.txt);
# the targets link libFuzzer's main.
#
# The runtime parts under test are compiled here from their sources, not
# through direx_runtime, so that the fuzz build does not compile the Fast DDS
# bus (the CI budget: docs/BENCHMARKS.md "Fuzzing").
set(runtime ${PROJECT_SOURCE_DIR}/services/runtime)
set(FUZZ_DEFAULTS_CC ${CMAKE_CURRENT_BINARY_DIR}/default_spec.cc)
add_custom_command(
  OUTPUT ${FUZZ_DEFAULTS_CC}
  COMMAND ${CMAKE_COMMAND} -DIN=${PROJECT_SOURCE_DIR}/deploy/experiments/defaults.pbtxt
          -DOUT=${FUZZ_DEFAULTS_CC} -P ${runtime}/embed_text.cmake
  DEPENDS ${PROJECT_SOURCE_DIR}/deploy/experiments/defaults.pbtxt ${runtime}/embed_text.cmake)
add_library(direx_fuzz_runtime STATIC ${runtime}/bus.cc ${runtime}/envelope.cc ${runtime}/spec.cc
                                      ${runtime}/spec_check.cc ${FUZZ_DEFAULTS_CC})
target_include_directories(direx_fuzz_runtime PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(direx_fuzz_runtime PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx_fuzz_runtime PUBLIC direx_idl)

# The model loader and what it needs of the learner (not series_io,
# primitives, signals).
set(learner ${PROJECT_SOURCE_DIR}/learner)
add_library(direx_fuzz_learner STATIC ${learner}/model_io.cc ${learner}/conceptor.cc
            ${learner}/esn.cc ${learner}/kernels.cc ${learner}/kernels_avx2.cc
            ${learner}/kernels_avx512.cc ${learner}/metrics.cc)
set_source_files_properties(${learner}/kernels_avx2.cc PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
set_source_files_properties(${learner}/kernels_avx512.cc PROPERTIES COMPILE_OPTIONS
  "-mavx2;-mfma;-mavx512f;-mavx512vl;-mavx512dq")
target_include_directories(direx_fuzz_learner PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(direx_fuzz_learner PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx_fuzz_learner PUBLIC direx_idl Eigen3::Eigen)

set(fuzz_targets envelope spec mcap model)
set(deps_envelope direx_fuzz_runtime direx_proto_schema)
set(deps_spec direx_fuzz_runtime)
set(deps_mcap direx_mcap)
set(deps_model direx_fuzz_learner)
add_custom_target(fuzz_targets)
foreach(t ${fuzz_targets})
  add_executable(fuzz_${t} ${t}_fuzz.cc)
  target_compile_options(fuzz_${t} PRIVATE ${DIREX_WARNINGS})
  target_link_libraries(fuzz_${t} PRIVATE ${deps_${t}})
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${t} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  add_dependencies(fuzz_targets fuzz_${t})
endforeach()

# The seed corpora's generator (tests/fuzz/make_seeds.cc); not run by the tests.
add_executable(fuzz_make_seeds make_seeds.cc)
target_compile_options(fuzz_make_seeds PRIVATE ${DIREX_WARNINGS})
target_compile_definitions(fuzz_make_seeds PRIVATE DIREX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(fuzz_make_seeds PRIVATE direx_fuzz_runtime direx_proto_schema direx_mcap
                                              direx_learner)
set_target_properties(fuzz_make_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
