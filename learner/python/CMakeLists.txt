# The direx Python package (learner/python/direx) with its C++ module
# _direx, built into ${CMAKE_BINARY_DIR}/python/direx: put
# ${CMAKE_BINARY_DIR}/python on PYTHONPATH. Debian's pybind11-dev and python3-dev;
# skipped (with a note) if they are missing.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  # Debian's interpreter, which has python3-numpy (not a pyenv shim on PATH).
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG QUIET)
set(DIREX_PYTHON_DIR ${CMAKE_BINARY_DIR}/python)
if(Python3_Development.Module_FOUND AND pybind11_FOUND)
  pybind11_add_module(_direx bindings.cc ../cli/experiments.cc)
  target_link_libraries(_direx PRIVATE direx_learner)
  target_compile_options(_direx PRIVATE -Wall -Wextra)
  set_target_properties(_direx PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${DIREX_PYTHON_DIR}/direx)
  add_custom_command(TARGET _direx POST_BUILD
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/direx/__init__.py
            ${DIREX_PYTHON_DIR}/direx/__init__.py)
  set(DIREX_PYTHON_MODULE built)
else()
  message(STATUS "direx Python module not built (needs pybind11-dev and python3-dev)")
  set(DIREX_PYTHON_MODULE absent)
endif()

# The Python suite (tests/learner/python): skips if the module was not built,
# fails if it was built but does not import or work.
if(Python3_Interpreter_FOUND)
  add_test(NAME learner_python
           COMMAND ${Python3_EXECUTABLE} -m unittest discover -s
                   ${PROJECT_SOURCE_DIR}/tests/learner/python -p "*_test.py" -v)
  set_tests_properties(learner_python PROPERTIES ENVIRONMENT
    "PYTHONPATH=${DIREX_PYTHON_DIR};DIREX_PYTHON_MODULE=${DIREX_PYTHON_MODULE};DIREX_BIN_DIR=${CMAKE_BINARY_DIR}/bin;DIREX_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
    TIMEOUT 120)
endif()
