add_library(opportune_client opportune_client.cc)
    target_link_libraries(opportune_client PUBLIC opportune_core opportune_proto
                              gRPC::grpc++ PRIVATE opportune_content_hash)
opportune_glue(opportune_client)
