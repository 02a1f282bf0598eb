# The runtime demo: a ping publisher and a pong responder, two processes.
foreach(tool ping pong)
  add_executable(direx-demo-${tool} ${tool}.cc)
  target_compile_options(direx-demo-${tool} PRIVATE ${DIREX_WARNINGS})
  target_link_libraries(direx-demo-${tool} PRIVATE direx_runtime)
endforeach()
