protobuf_generate_cpp(TAXEL_MODEL_PROTO_SRCS TAXEL_MODEL_PROTO_HDRS taxel_model.proto)
add_library(taxel_schemas ${TAXEL_MODEL_PROTO_SRCS})
# Generated headers are included as "schemas/taxel_model.pb.h".
target_include_directories(taxel_schemas PUBLIC $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}>)
target_link_libraries(taxel_schemas PUBLIC protobuf::libprotobuf)
target_compile_options(taxel_schemas PRIVATE -w)
