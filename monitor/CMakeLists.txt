# See the top-level CMakeLists.txt for direx_library().
find_package(ZLIB REQUIRED)  # CRC32 of the MCAP records

# MCAP writer and reader, written from the public MCAP specification.
direx_library(direx_mcap
  SOURCES mcap_writer.cc mcap_reader.cc
  DEPS ZLIB::ZLIB
  TESTS mcap_test.cc)
