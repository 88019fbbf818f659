# sitenav-mapping: the mapping library (octree, 2-D products, value maps), its gRPC layer and the binary.

# The algorithms: no gRPC, no protos.
sitenav_library(sitenav_mapping
  SOURCES depth_scan.cc occupancy_map.cc internal/scan_inserter.cc floor_map.cc value_map.cc map_session.cc
  DEPS ${OCTOMAP_LIBRARIES} Eigen3::Eigen absl::status absl::statusor
  PRIVATE_DEPS absl::strings opencv_core opencv_imgproc)

# Proto <-> library conversions, request validation and PNG renders (the service and `sitenav map`).
sitenav_library(sitenav_mapping_proto SOURCES mapping_proto.cc
  DEPS sitenav_mapping sitenav_proto
  PRIVATE_DEPS sitenav_common sitenav_geometry_proto sitenav_image_proto opencv_core opencv_imgproc)

# The gRPC layer: sessions, validation, metrics.
sitenav_library(sitenav_mapping_service SOURCES mapping_service.cc
  DEPS sitenav_mapping_proto sitenav_proto gRPC::grpc++
  PRIVATE_DEPS sitenav_common sitenav_geometry_proto sitenav_image_proto prometheus-cpp::core)
sitenav_executable(sitenav-mapping SOURCES main.cc DEPS sitenav_service_runtime sitenav_mapping_service)

# Depth frames of known geometry (the simulator's renderer) for the tests and tools/bench; not in the binary.
sitenav_library(sitenav_mapping_testing SOURCES testing/depth_frames.cc
                DEPS sitenav_mapping sitenav_world_mesh PRIVATE_DEPS sitenav_sim_render)

if(SITENAV_BUILD_TESTS)
  sitenav_test(mapping_occupancy_test SOURCES occupancy_map_test.cc
               DEPS sitenav_mapping sitenav_mapping_testing sitenav_sim_test_scenes TIMEOUT 300)
  target_compile_definitions(mapping_occupancy_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  sitenav_test(mapping_floor_map_test SOURCES floor_map_test.cc
               DEPS sitenav_mapping sitenav_mapping_testing sitenav_sim_test_scenes)
  sitenav_test(mapping_value_map_test SOURCES value_map_test.cc DEPS sitenav_mapping)
  sitenav_test(mapping_service_test SOURCES mapping_service_test.cc mapping_proto_fuzz_test.cc
               DEPS sitenav_mapping_service sitenav_mapping_testing sitenav_test_support sitenav_common
                    sitenav_geometry_proto sitenav_image_proto sitenav_sim_test_scenes opencv_core prometheus-cpp::core)
endif()
