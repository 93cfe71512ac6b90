# volseg_proto: the generated C++ of proto/volseg/v1/*.proto (messages and gRPC stubs).
# Only server/ and client/ link it; core/ never sees gRPC or protobuf.
file(GLOB VOLSEG_PROTOS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/volseg/v1/*.proto)
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
set(_gen ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${_gen})

set(VOLSEG_PROTO_SOURCES)
foreach(proto ${VOLSEG_PROTOS})
  get_filename_component(name ${proto} NAME_WE)
  set(base ${_gen}/volseg/v1/${name})
  add_custom_command(
    OUTPUT ${base}.pb.cc ${base}.pb.h ${base}.grpc.pb.cc ${base}.grpc.pb.h
    COMMAND protobuf::protoc
            --proto_path=${CMAKE_CURRENT_SOURCE_DIR} --cpp_out=${_gen} --grpc_out=${_gen}
            --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN} ${proto}
    DEPENDS ${VOLSEG_PROTOS} protobuf::protoc
    COMMENT "protoc ${name}.proto"
    VERBATIM)
  list(APPEND VOLSEG_PROTO_SOURCES ${base}.pb.cc ${base}.grpc.pb.cc)
endforeach()

add_library(volseg_proto STATIC ${VOLSEG_PROTO_SOURCES} support/part_checksum.cpp)
add_library(volseg::proto ALIAS volseg_proto)
# Generated code: SYSTEM so that our warning flags do not apply to it.
target_include_directories(volseg_proto SYSTEM PUBLIC ${_gen})
target_include_directories(volseg_proto PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(volseg_proto PUBLIC protobuf::libprotobuf gRPC::grpc++ PRIVATE OpenSSL::Crypto)
set_target_properties(volseg_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
