cmake_minimum_required(VERSION 3.25)
project(direx VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
# Binaries side by side, so the launcher and tests find each other.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

find_package(Threads REQUIRED)
find_package(Protobuf REQUIRED)
find_package(fastcdr REQUIRED)
find_package(fastrtps 2.9 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Simbody 3.7 REQUIRED CONFIG)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenSSL REQUIRED)  # DDS Security: checking identity files (services/runtime/security.h)

enable_testing()

# Sanitizer builds (deploy/test.sh builds build-asan and build-tsan with these):
# -DDIREX_SANITIZE=address,undefined or -DDIREX_SANITIZE=thread. Any finding
# fails the test that hit it; benchmarks are left out of `all`.
set(DIREX_SANITIZE "" CACHE STRING "Sanitizers to build with: address,undefined or thread")
if(DIREX_SANITIZE)
  add_compile_options(-fsanitize=${DIREX_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${DIREX_SANITIZE})
  if(DIREX_SANITIZE MATCHES "undefined")
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
endif()

# Fuzzing (tests/fuzz/, tests/fuzz/run.sh): -DDIREX_FUZZ=ON with clang builds
# every library for libFuzzer, with AddressSanitizer and UBSan, and adds the
# fuzz targets; configure only the areas they need (DIREX_AREAS).
option(DIREX_FUZZ "Build the libFuzzer targets (clang)" OFF)
if(DIREX_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "DIREX_FUZZ needs clang (CMAKE_CXX_COMPILER=clang++-14)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Warnings for our own code, fatal.
set(DIREX_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
    -Wold-style-cast -Wcast-align -Woverloaded-virtual -Wnull-dereference -Werror)
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  # GCC-only names in `#pragma GCC diagnostic` (the fuzz build uses clang).
  list(APPEND DIREX_WARNINGS -Wno-unknown-warning-option)
endif()

# direx_library(NAME SOURCES a.cc ... [DEPS lib ...] [TESTS a_test.cc ...]
#               [TEST_DEPS lib ...] [SIMBODY])
# Declares a static library of this folder and one GoogleTest executable per
# test source; test sources live in tests/<folder>/ (e.g. tests/learner/).
# SIMBODY marks code that includes Simbody headers: Debian's libsimbody is
# built without NDEBUG and its inline layout depends on it (specs/simbody.md).
# Such a library compiles, and its tests compile, with -UNDEBUG; its public
# headers must not include Simbody (pimpl), so that its users keep NDEBUG.
function(direx_library name)
  cmake_parse_arguments(A "SIMBODY" "" "SOURCES;DEPS;TESTS;TEST_DEPS;LABELS" ${ARGN})
  add_library(${name} STATIC ${A_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_options(${name} PRIVATE ${DIREX_WARNINGS})
  target_link_libraries(${name} PUBLIC ${A_DEPS})
  if(A_SIMBODY)
    target_compile_options(${name} PRIVATE -UNDEBUG)
    target_link_libraries(${name} PRIVATE SimTKsimbody SimTKmath SimTKcommon)
  endif()
  file(RELATIVE_PATH area ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  foreach(test_src ${A_TESTS})
    get_filename_component(test_name ${test_src} NAME_WE)
    direx_test(${test_name} ${PROJECT_SOURCE_DIR}/tests/${area}/${test_src}
               DEPS ${name} ${A_TEST_DEPS} LABELS ${A_LABELS})
    if(A_SIMBODY)
      target_compile_options(${test_name} PRIVATE -UNDEBUG)
      target_link_libraries(${test_name} PRIVATE SimTKsimbody SimTKmath SimTKcommon)
    endif()
  endforeach()
endfunction()

# direx_test(NAME SOURCE [DEPS lib ...] [LABELS label ...])
# One GoogleTest executable registered with CTest, test by test.
function(direx_test name source)
  cmake_parse_arguments(A "" "" "DEPS;LABELS" ${ARGN})
  add_executable(${name} ${source})
  target_compile_options(${name} PRIVATE ${DIREX_WARNINGS})
  target_link_libraries(${name} PRIVATE ${A_DEPS} GTest::gtest GTest::gmock GTest::gtest_main)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  target_compile_definitions(${name} PRIVATE DIREX_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             DIREX_BUILD_DIR="${CMAKE_BINARY_DIR}")
  set(properties ENVIRONMENT "DIREX_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
  if(A_LABELS)
    list(APPEND properties LABELS "${A_LABELS}")
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 30 PROPERTIES ${properties})
  # tests_<label> builds every test executable of a label (the TSan scope).
  foreach(label ${A_LABELS})
    set_property(GLOBAL APPEND PROPERTY DIREX_TESTS_${label} ${name})
  endforeach()
endfunction()

include(GoogleTest)

# Development builds may configure a subset of the areas (the list below, in
# dependency order), e.g. -DDIREX_AREAS="services/runtime;services/demo".
set(DIREX_ALL_AREAS services/runtime sim_server services/controller services/controller/service
    learner monitor services/trainer services/player services/node services/demo deploy tests)
set(DIREX_AREAS "${DIREX_ALL_AREAS}" CACHE STRING "Areas to configure (development)")
# ... or leave some out (deploy/test.sh's ASan build: -DDIREX_EXCLUDE_AREAS=learner).
set(DIREX_EXCLUDE_AREAS "" CACHE STRING "Areas not to configure")
if(DIREX_EXCLUDE_AREAS)
  list(REMOVE_ITEM DIREX_AREAS ${DIREX_EXCLUDE_AREAS})
endif()
add_subdirectory(idl)
foreach(area ${DIREX_AREAS})
  add_subdirectory(${area})
endforeach()

if(DIREX_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

foreach(label runtime integration)
  add_custom_target(tests_${label})
  get_property(label_tests GLOBAL PROPERTY DIREX_TESTS_${label})
  if(label_tests)
    add_dependencies(tests_${label} ${label_tests})
  endif()
endforeach()

# Sanitizer builds skip the benchmarks (executables named *_bench, and
# sim_results): they are not tests, and they are slow to build.
function(direx_exclude_benchmarks dir)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  foreach(t ${targets})
    if(t MATCHES "_bench$|^sim_results$")
      set_target_properties(${t} PROPERTIES EXCLUDE_FROM_ALL ON)
    endif()
  endforeach()
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(sub ${subdirs})
    direx_exclude_benchmarks(${sub})
  endforeach()
endfunction()
if(DIREX_SANITIZE)
  direx_exclude_benchmarks(${PROJECT_SOURCE_DIR})
endif()
