# Simulator: the libraries of sitenav-sim, each in its own .cmake file (world and motion, CPU rendering,
# navmesh, the test scenes), and the service binary.
include(world.cmake OPTIONAL)
include(render.cmake OPTIONAL)
include(navmesh.cmake OPTIONAL)
include(testing.cmake OPTIONAL)

# The worlds sessions run in: uploaded GLBs, GLBs of the data folder, BIM world meshes.
sitenav_library(sitenav_sim_worlds SOURCES world_library.cc spaces.cc
                DEPS sitenav_world_mesh sitenav_proto absl::status absl::statusor absl::time Eigen3::Eigen
                PRIVATE_DEPS sitenav_common sitenav_bim_client sitenav_sha256 sitenav_geometry_proto gRPC::grpc++)
if(SITENAV_BUILD_TESTS)
  sitenav_test(sim_world_library_test SOURCES world_library_test.cc DEPS sitenav_sim_worlds sitenav_bim_service sitenav_test_support
               sitenav_common)
  target_compile_definitions(sim_world_library_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()

# Robot profiles <-> sitenav.v1.RobotProfile.
sitenav_library(sitenav_sim_profile_proto SOURCES profile_proto.cc DEPS sitenav_sim_world sitenav_proto
                PRIVATE_DEPS sitenav_geometry_proto sitenav_common)
if(SITENAV_BUILD_TESTS)
  sitenav_test(sim_profile_proto_test SOURCES profile_proto_test.cc DEPS sitenav_sim_profile_proto)
endif()

# Construction-site content: the object catalogue, the seeded layout generator, placements.
sitenav_library(sitenav_sim_clutter SOURCES clutter.cc DEPS sitenav_sim_world PRIVATE_DEPS absl::strings)
if(SITENAV_BUILD_TESTS)
  sitenav_test(sim_clutter_test SOURCES clutter_test.cc DEPS sitenav_sim_clutter sitenav_sim_test_scenes)
  target_compile_definitions(sim_clutter_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()

# A session: world, motion, cameras, navmesh, odometry, video buffer, content; the bounded registry.
sitenav_library(sitenav_sim_session SOURCES session.cc
                DEPS sitenav_sim_world sitenav_sim_navmesh sitenav_sim_render sitenav_sim_worlds sitenav_sim_clutter
                PRIVATE_DEPS sitenav_common sitenav_sha256)
if(SITENAV_BUILD_TESTS)
  sitenav_test(sim_session_test SOURCES session_test.cc DEPS sitenav_sim_session sitenav_sim_test_scenes
               sitenav_bim_ingest TIMEOUT 300)
  target_compile_definitions(sim_session_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()

# The gRPC layer and the binary.
sitenav_library(sitenav_sim_service SOURCES sim_service.cc
                DEPS sitenav_sim_session sitenav_sim_profile_proto sitenav_proto gRPC::grpc++
                PRIVATE_DEPS sitenav_upload sitenav_image_proto sitenav_geometry_proto sitenav_common opencv_core
                             opencv_imgproc)
sitenav_executable(sitenav-sim SOURCES main.cc DEPS sitenav_service_runtime sitenav_sim_service)
if(SITENAV_BUILD_TESTS)
  sitenav_test(sim_service_test SOURCES sim_service_test.cc DEPS sitenav_sim_service sitenav_bim_ingest sitenav_common sitenav_test_support
               sitenav_image_proto opencv_core TIMEOUT 300)
  target_compile_definitions(sim_service_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
