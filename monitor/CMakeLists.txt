# See the top-level CMakeLists.txt for direx_library().
find_package(ZLIB REQUIRED)  # CRC32 of the MCAP records

# MCAP writer and reader, written from the public MCAP specification.
direx_library(direx_mcap
  SOURCES mcap_writer.cc mcap_reader.cc segments.cc
  DEPS ZLIB::ZLIB
  TESTS mcap_test.cc)

# Schemas without generated code: descriptor sets and a JSON decoder.
direx_library(direx_proto_schema
  SOURCES proto_schema.cc
  DEPS protobuf::libprotobuf
  TESTS proto_schema_test.cc
  TEST_DEPS direx_idl)
add_dependencies(proto_schema_test direx_descriptor_set)  # reads direx.desc
# Paths for tests, compiled in (the ctest ENVIRONMENT is not relied on).
target_compile_definitions(proto_schema_test PRIVATE
  DIREX_DESCRIPTOR_SET="${CMAKE_BINARY_DIR}/direx.desc")

# The independent readers (@mcap/core + protobufjs on node, python3-protobuf)
# decode recordings written by direx_mcap.
direx_test(independent_readers_test ${PROJECT_SOURCE_DIR}/tests/monitor/independent_readers_test.cc
  DEPS direx_mcap direx_proto_schema direx_idl nlohmann_json::nlohmann_json)
target_compile_definitions(independent_readers_test PRIVATE
  DIREX_MONITOR_TEST_DIR="${PROJECT_SOURCE_DIR}/tests/monitor")

# Run metrics (TLE, NRMSE, rates, drops) from a message stream.
direx_library(direx_monitor_metrics
  SOURCES metrics.cc
  DEPS direx_idl nlohmann_json::nlohmann_json
  TESTS metrics_test.cc)

# Behaviour of a run from its per-step record (onset, speed, travel, switches).
direx_library(direx_monitor_behaviour
  SOURCES behaviour.cc descriptors.cc
  DEPS Eigen3::Eigen
  TESTS behaviour_test.cc descriptors_test.cc)

# report.md with gnuplot plots from a run folder, and its behaviour summary.
direx_library(direx_monitor_report
  SOURCES report.cc run_summary.cc primitives_report.cc gaps.cc
  DEPS direx_monitor_metrics direx_monitor_behaviour direx_mcap direx_idl direx_runtime
  TESTS report_test.cc run_summary_test.cc gaps_test.cc
  TEST_DEPS direx_proto_schema)

# Recorder and replay on the direx Bus (Fast DDS or in-memory).
direx_library(direx_monitor_bus
  SOURCES recorder.cc replay.cc
  DEPS direx_mcap direx_proto_schema direx_monitor_metrics direx_runtime
  TESTS recorder_test.cc)

# The live view bridge: Foxglove WebSocket protocol and the page, on
# websocketpp with standalone asio (header-only Debian packages).
find_path(WEBSOCKETPP_INCLUDE_DIR websocketpp/server.hpp)
find_path(ASIO_INCLUDE_DIR asio.hpp)
if(NOT WEBSOCKETPP_INCLUDE_DIR OR NOT ASIO_INCLUDE_DIR)
  message(FATAL_ERROR "direx-monitor bridge needs libwebsocketpp-dev and libasio-dev (deploy/install.sh)")
endif()
direx_library(direx_monitor_bridge
  SOURCES bridge_server.cc bridge.cc
  DEPS direx_monitor_bus direx_mcap direx_proto_schema direx_runtime nlohmann_json::nlohmann_json
       Threads::Threads
  TESTS bridge_server_test.cc)
target_include_directories(direx_monitor_bridge SYSTEM PRIVATE ${WEBSOCKETPP_INCLUDE_DIR} ${ASIO_INCLUDE_DIR})
target_compile_definitions(direx_monitor_bridge PRIVATE ASIO_STANDALONE)
# GCC 12 sees possible null pointers in asio's and nlohmann's inlined code.
set_source_files_properties(bridge_server.cc PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
target_compile_options(bridge_server_test PRIVATE -Wno-null-dereference)

# The live view page: its own files and the dist files of its npm packages
# (monitor/web/install.sh puts them in monitor/web/node_modules), copied into
# build/share/direx/liveview; nothing is fetched when the page runs.
set(DIREX_LIVEVIEW_DIR ${CMAKE_BINARY_DIR}/share/direx/liveview)
set(web ${CMAKE_CURRENT_SOURCE_DIR}/web)
set(web_modules ${web}/node_modules)
set(liveview_sources ${web}/index.html ${web}/live.js ${web}/live.css)
set(liveview_vendor
  ${web_modules}/three/build/three.module.js
  ${web_modules}/three/build/three.core.js
  ${web_modules}/uplot/dist/uPlot.iife.min.js
  ${web_modules}/uplot/dist/uPlot.min.css
  ${web_modules}/protobufjs/dist/protobuf.js
  ${web_modules}/protobufjs/ext/descriptor/index.js
  ${web_modules}/protobufjs/google/protobuf/descriptor.json)
set(have_modules TRUE)
foreach(f ${liveview_vendor})
  if(NOT EXISTS ${f})
    set(have_modules FALSE)
  endif()
endforeach()
if(have_modules)
  add_custom_command(
    OUTPUT ${DIREX_LIVEVIEW_DIR}/index.html
    COMMAND ${CMAKE_COMMAND} -DOUT=${DIREX_LIVEVIEW_DIR} -DWEB=${web}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/web/bundle.cmake
    DEPENDS ${liveview_sources} ${liveview_vendor} ${web}/bundle.cmake
    COMMENT "Bundling the live view page")
  add_custom_target(direx_liveview_page ALL DEPENDS ${DIREX_LIVEVIEW_DIR}/index.html)
else()
  message(WARNING "live view page not bundled: run monitor/web/install.sh (npm), then configure again")
  add_custom_target(direx_liveview_page)
endif()

# The binary: record, topic list/echo/hz, replay, report, bridge.
add_executable(direx-monitor main.cc)
target_compile_options(direx-monitor PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-monitor PRIVATE direx_monitor_bus direx_monitor_report direx_monitor_bridge
                      direx_runtime)
add_dependencies(direx-monitor direx_liveview_page)

# A publisher of known streams for the multi-process tests and the benchmark.
add_executable(direx-monitor-test-publisher ${PROJECT_SOURCE_DIR}/tests/monitor/test_publisher.cc)
target_compile_options(direx-monitor-test-publisher PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-monitor-test-publisher PRIVATE direx_runtime)

# Multi-process tests of the binary on Fast DDS (loopback/SHM only).
direx_test(monitor_cli_test ${PROJECT_SOURCE_DIR}/tests/monitor/monitor_cli_test.cc
  DEPS direx_mcap nlohmann_json::nlohmann_json direx_test_support)
add_dependencies(monitor_cli_test direx-monitor direx-monitor-test-publisher)
target_compile_definitions(monitor_cli_test PRIVATE
  DIREX_MONITOR_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
  DIREX_MONITOR_TEST_DIR="${PROJECT_SOURCE_DIR}/tests/monitor")

# The bridge against real runs, with npm @foxglove/ws-protocol as the client
# and the live view page in Debian's headless Chromium (playwright-core).
direx_test(bridge_test ${PROJECT_SOURCE_DIR}/tests/monitor/bridge_test.cc
  DEPS direx_mcap direx_idl direx_learner nlohmann_json::nlohmann_json direx_test_support
  LABELS integration)
add_dependencies(bridge_test direx direx-sim direx-controller direx-trainer direx-player
                 direx-monitor)
target_compile_options(bridge_test PRIVATE -Wno-null-dereference)  # nlohmann, inlined

# Throughput benchmark of the recorder beside a raw DDS receiver (timed CLI).
add_executable(monitor_throughput_bench ${PROJECT_SOURCE_DIR}/tests/bench/monitor_throughput_bench.cc)
target_compile_options(monitor_throughput_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(monitor_throughput_bench PRIVATE direx_mcap direx_runtime nlohmann_json::nlohmann_json)
set_target_properties(monitor_throughput_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
add_dependencies(monitor_throughput_bench direx-monitor direx-monitor-test-publisher)

# Recorder cost without DDS (Google Benchmark).
add_executable(monitor_recorder_bench ${PROJECT_SOURCE_DIR}/tests/bench/monitor_recorder_bench.cc)
target_compile_options(monitor_recorder_bench PRIVATE ${DIREX_WARNINGS})
target_link_libraries(monitor_recorder_bench PRIVATE direx_monitor_bus benchmark::benchmark)
set_target_properties(monitor_recorder_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
