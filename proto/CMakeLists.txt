# C++ code generated from the wire contract with Debian's protoc and grpc_cpp_plugin.
set(OPPORTUNE_PROTOS google/rpc/status.proto grpc/health/v1/health.proto
    opportune/v1/opportune.proto)
set(generated_dir ${CMAKE_CURRENT_BINARY_DIR})
set(generated_sources)
foreach(proto ${OPPORTUNE_PROTOS})
  string(REGEX REPLACE "\\.proto$" "" base ${proto})
  set(outputs ${generated_dir}/${base}.pb.cc ${generated_dir}/${base}.pb.h
              ${generated_dir}/${base}.grpc.pb.cc ${generated_dir}/${base}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outputs}
    COMMAND protobuf::protoc --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
            --cpp_out=${generated_dir} --grpc_out=${generated_dir}
            --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN} ${proto}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${proto}
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
    COMMENT "protoc ${proto}")
  list(APPEND generated_sources ${outputs})
endforeach()
add_library(opportune_proto STATIC ${generated_sources} status_details.cc)
opportune_glue(opportune_proto)
target_include_directories(opportune_proto SYSTEM PUBLIC ${generated_dir})
target_include_directories(opportune_proto PUBLIC ${PROJECT_SOURCE_DIR})
# Generated code is not ours to keep warning-free.
set_source_files_properties(${generated_sources} PROPERTIES COMPILE_OPTIONS -w)
target_link_libraries(opportune_proto PUBLIC opportune_core protobuf::libprotobuf gRPC::grpc++ absl::status
                      absl::strings absl::cord)
