# See the top-level CMakeLists.txt for direx_library().
# Simbody robot models (sphere with three masses, hexapod) as a library without DDS.
direx_library(direx_sim SIMBODY
  SOURCES world.cc model.cc params.cc
  DEPS direx_idl)
