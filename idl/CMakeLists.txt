# Every .proto in this folder is compiled into one library, direx_idl.
file(GLOB DIREX_PROTOS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.proto)
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/direx/idl)
add_library(direx_idl STATIC ${DIREX_PROTOS})
protobuf_generate(TARGET direx_idl LANGUAGE cpp
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR}/direx/idl)
target_include_directories(direx_idl PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/direx/idl
                                            ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(direx_idl PUBLIC protobuf::libprotobuf)
# Generated code is not ours: no warnings-as-errors for it.
set_target_properties(direx_idl PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The descriptor set of all schemas, installed next to the binaries so that
# tools without generated code (monitor, external decoders) can use it.
add_custom_command(
  OUTPUT ${CMAKE_BINARY_DIR}/direx.desc
  COMMAND protobuf::protoc --include_imports
          --descriptor_set_out=${CMAKE_BINARY_DIR}/direx.desc
          -I ${CMAKE_CURRENT_SOURCE_DIR} ${DIREX_PROTOS}
  DEPENDS ${DIREX_PROTOS}
  COMMENT "Descriptor set of direx schemas")
add_custom_target(direx_descriptor_set ALL DEPENDS ${CMAKE_BINARY_DIR}/direx.desc)
