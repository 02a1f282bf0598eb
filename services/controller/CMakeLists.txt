# See the top-level CMakeLists.txt for direx_library().
