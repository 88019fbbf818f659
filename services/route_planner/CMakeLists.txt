# sitenav-planner: the route planner service. Scene-graph routes and texts (graph.cmake), grid planners
# and land-air trajectories (grid.cmake).
include(graph.cmake)
include(grid.cmake)

# The gRPC layer over the libraries, and the binary.
sitenav_library(sitenav_planner_service SOURCES planner_service.cc
                DEPS sitenav_planner_instructions sitenav_planner_routes sitenav_planner_route_choice
                     sitenav_planner_route_vlm sitenav_text_metrics sitenav_planner_grid_proto sitenav_proto gRPC::grpc++ prometheus-cpp::core
                PRIVATE_DEPS sitenav_common sitenav_sha256)
sitenav_executable(sitenav-planner SOURCES main.cc DEPS sitenav_service_runtime sitenav_planner_service)
if(SITENAV_BUILD_TESTS)
  # The service over loopback with an in-process BIM service and a VLM proxy backed by the fake OpenAI server.
  sitenav_test(planner_service_test SOURCES planner_service_test.cc
               DEPS sitenav_planner_service sitenav_bim_service sitenav_vlm_service sitenav_fake_openai_server
                    sitenav_test_support sitenav_common sitenav_bim_ingest sitenav_planner_grid_testing prometheus-cpp::core TIMEOUT 300)
  target_compile_definitions(planner_service_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
