# direx-controller: the DDS wiring of the homeokinesis library.
add_executable(direx-controller controller_service.cc)
target_compile_options(direx-controller PRIVATE ${DIREX_WARNINGS})
target_link_libraries(direx-controller PRIVATE direx_controller_component)
