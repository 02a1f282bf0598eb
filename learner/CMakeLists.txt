# See the top-level CMakeLists.txt for direx_library().
direx_library(direx_learner
  SOURCES esn.cc conceptor.cc kernels.cc kernels_avx2.cc kernels_avx512.cc metrics.cc signals.cc model_io.cc series_io.cc primitives.cc
  DEPS Eigen3::Eigen direx_idl
  TESTS esn_test.cc conceptor_test.cc learner_metrics_test.cc model_io_test.cc series_io_test.cc primitives_test.cc)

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

# ---------------------------------------------------------------------------
# Installation (component "learner"): headers, libdirex_learner.a, the
# generated protobuf headers and library of its model files (libdirex_idl.a),
# and a CMake package: find_package(direx) gives direx::learner (and
# direx::idl), which bring Eigen and libprotobuf along.
#   cmake --install build --component learner --prefix /opt/direx
set_target_properties(direx_learner PROPERTIES EXPORT_NAME learner POSITION_INDEPENDENT_CODE ON)
set_target_properties(direx_idl PROPERTIES EXPORT_NAME idl)
# The build tree's include paths, replaced by the prefix's once installed.
set_property(TARGET direx_learner PROPERTY INTERFACE_INCLUDE_DIRECTORIES
             $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include>)
set_property(TARGET direx_idl PROPERTY INTERFACE_INCLUDE_DIRECTORIES
             $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/idl/direx/idl>
             $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/idl>
             $<INSTALL_INTERFACE:include/direx/idl> $<INSTALL_INTERFACE:include>)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS direx_learner direx_idl EXPORT direxTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT learner)
install(TARGETS direx-esn RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT learner)
install(FILES conceptor.h esn.h kernels.h metrics.h model_io.h series_io.h signals.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/learner COMPONENT learner)
install(DIRECTORY ${PROJECT_BINARY_DIR}/idl/direx/idl/
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/direx/idl COMPONENT learner
        FILES_MATCHING PATTERN "*.pb.h")
set(DIREX_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/direx)
install(EXPORT direxTargets NAMESPACE direx:: DESTINATION ${DIREX_CMAKE_DIR} COMPONENT learner)
configure_package_config_file(direxConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/direxConfig.cmake
                              INSTALL_DESTINATION ${DIREX_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/direxConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/direxConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/direxConfigVersion.cmake
        DESTINATION ${DIREX_CMAKE_DIR} COMPONENT learner)

# Installs into a temporary prefix, then configures, builds and runs an
# outside project against it (tests/learner/install/).
add_test(NAME learner_install_package
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
                 -DSOURCE_DIR=${PROJECT_SOURCE_DIR}/tests/learner/install
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_test
                 -P ${PROJECT_SOURCE_DIR}/tests/learner/install/run.cmake)
set_tests_properties(learner_install_package PROPERTIES TIMEOUT 120)

add_subdirectory(python)
