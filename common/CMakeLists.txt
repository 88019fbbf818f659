# What every SiteNav service and client shares.

execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE SITENAV_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT SITENAV_GIT_REVISION)
  set(SITENAV_GIT_REVISION unknown)
endif()

# Status helpers, logs, configuration, transport and the client channel factory: for servers and clients.
sitenav_library(sitenav_common
  SOURCES status.cc log.cc config.cc transport.cc client.cc file.cc
  DEPS sitenav_proto absl::status absl::statusor absl::strings absl::time absl::flags absl::flags_parse
       absl::flags_reflection absl::flags_usage absl::flags_config gRPC::grpc++
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
target_compile_definitions(sitenav_common PRIVATE SITENAV_SOURCE_ROOT="${PROJECT_SOURCE_DIR}/")

# The server runtime: health, reflection, Diagnostics, metrics, drain. Server binaries only (it links
# gRPC's reflection, which clashes with the client-side reflection descriptors).
sitenav_library(sitenav_service_runtime
  SOURCES service_runtime.cc metrics.cc health_service.cc diagnostics_service.cc
  DEPS sitenav_common sitenav_health_proto prometheus-cpp::pull prometheus-cpp::core
  PRIVATE_DEPS gRPC::grpc++_reflection)
target_compile_definitions(sitenav_service_runtime PRIVATE SITENAV_VERSION="${PROJECT_VERSION}"
                           SITENAV_GIT_REVISION="${SITENAV_GIT_REVISION}")

# Eigen <-> geometry messages.
sitenav_library(sitenav_geometry_proto SOURCES geometry_proto.cc DEPS sitenav_proto sitenav_common Eigen3::Eigen)

# SHA-256 of content-addressed files, and bounded chunked uploads (checked by size and hash).
sitenav_library(sitenav_sha256 SOURCES sha256.cc PRIVATE_DEPS OpenSSL::Crypto)
sitenav_library(sitenav_upload SOURCES upload.cc DEPS sitenav_sha256 absl::status absl::strings gRPC::grpc++)

# Calls to the BIM service shared by its clients.
sitenav_library(sitenav_bim_client SOURCES bim_client.cc DEPS sitenav_proto absl::statusor absl::time
                PRIVATE_DEPS sitenav_common sitenav_sha256)

# OpenCV <-> image messages.
sitenav_library(sitenav_image_proto SOURCES image_proto.cc DEPS sitenav_proto sitenav_common
                PRIVATE_DEPS opencv_core opencv_imgproc opencv_imgcodecs)

# Building world meshes and their GLB (binary glTF) form.
sitenav_library(sitenav_world_mesh SOURCES world_mesh.cc DEPS absl::status absl::statusor Eigen3::Eigen
                PRIVATE_DEPS absl::strings TinyGLTF::TinyGLTF)

if(SITENAV_BUILD_TESTS)
  sitenav_test(common_status_test SOURCES status_test.cc DEPS sitenav_common)
  sitenav_test(common_config_test SOURCES config_test.cc DEPS sitenav_common)
  sitenav_test(common_log_test SOURCES log_test.cc DEPS sitenav_common nlohmann_json::nlohmann_json)
  sitenav_test(common_client_test SOURCES client_test.cc DEPS sitenav_common sitenav_test_proto nlohmann_json::nlohmann_json)
  sitenav_test(common_service_runtime_test SOURCES service_runtime_test.cc DEPS sitenav_service_runtime)
  sitenav_test(common_health_service_test SOURCES health_service_test.cc DEPS sitenav_service_runtime)
  sitenav_test(common_metrics_test SOURCES metrics_test.cc DEPS sitenav_service_runtime sitenav_test_proto sitenav_test_support)
  sitenav_test(common_transport_test SOURCES transport_test.cc DEPS sitenav_common sitenav_test_proto LABELS tls)
  sitenav_test(common_file_test SOURCES file_test.cc DEPS sitenav_common)
  sitenav_test(common_sha256_test SOURCES sha256_test.cc DEPS sitenav_sha256)
  sitenav_test(common_geometry_proto_test SOURCES geometry_proto_test.cc DEPS sitenav_geometry_proto)
  sitenav_test(common_image_proto_test SOURCES image_proto_test.cc DEPS sitenav_image_proto opencv_core opencv_imgcodecs)
  sitenav_test(common_world_mesh_test SOURCES world_mesh_test.cc DEPS sitenav_world_mesh TinyGLTF::TinyGLTF)
endif()
