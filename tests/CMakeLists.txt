# Unit tests are declared next to their libraries (direx_library TESTS);
# this folder adds the multi-process integration tests and the benchmarks.
add_subdirectory(integration)
add_subdirectory(bench)

# The C++ sources are clang-formatted (clang-format 14, the repo's
# .clang-format); the failure names the files. deploy/format.sh fixes them.
add_test(NAME clang_format COMMAND bash ${PROJECT_SOURCE_DIR}/deploy/format.sh --check)
set_tests_properties(clang_format PROPERTIES LABELS lint TIMEOUT 300)

# The fuzz targets' bodies on their corpora and on every crash they found
# (tests/fuzz/README.md); the fuzzers themselves build with DIREX_FUZZ=ON.
# Not in builds without the learner (deploy/test.sh's ASan build).
if(TARGET direx_learner AND TARGET direx_mcap)
  direx_test(fuzz_regression_test ${PROJECT_SOURCE_DIR}/tests/fuzz/regression_test.cc
             DEPS direx_runtime direx_proto_schema direx_mcap direx_learner)
endif()
