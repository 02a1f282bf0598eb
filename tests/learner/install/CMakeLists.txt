# An outside project that uses the installed direx learner package only.
cmake_minimum_required(VERSION 3.25)
project(direx_learner_user LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(direx 0.1 REQUIRED)
add_executable(user main.cc)
target_link_libraries(user PRIVATE direx::learner)
