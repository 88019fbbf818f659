# C++ code for every SiteNav contract (sitenav_proto) and for the standard gRPC health and reflection
# contracts.

file(GLOB sitenav_protos CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sitenav/v1/*.proto)
sitenav_generate_protos(sitenav_proto_srcs ${CMAKE_CURRENT_SOURCE_DIR} ${sitenav_protos})
add_library(sitenav_proto STATIC ${sitenav_proto_srcs})
target_include_directories(sitenav_proto SYSTEM PUBLIC ${CMAKE_BINARY_DIR}/proto_gen)
target_link_libraries(sitenav_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

# grpc.health.v1: SiteNav servers implement it themselves (common/health_service.h), clients call it.
sitenav_generate_protos(health_proto_srcs ${SITENAV_GRPC_PROTO_DIR}
  ${SITENAV_GRPC_PROTO_DIR}/grpc/health/v1/health.proto)
add_library(sitenav_health_proto STATIC ${health_proto_srcs})
target_include_directories(sitenav_health_proto SYSTEM PUBLIC ${CMAKE_BINARY_DIR}/proto_gen)
target_link_libraries(sitenav_health_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

# grpc.reflection.v1alpha for clients only: servers get it from gRPC's grpc++_reflection, which holds
# its own copy of these descriptors, so one binary must never link both.
sitenav_generate_protos(reflection_proto_srcs ${SITENAV_GRPC_PROTO_DIR}
  ${SITENAV_GRPC_PROTO_DIR}/grpc/reflection/v1alpha/reflection.proto)
add_library(sitenav_reflection_proto STATIC ${reflection_proto_srcs})
target_include_directories(sitenav_reflection_proto SYSTEM PUBLIC ${CMAKE_BINARY_DIR}/proto_gen)
target_link_libraries(sitenav_reflection_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
