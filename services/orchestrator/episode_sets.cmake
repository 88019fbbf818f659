# Episode sets: the JSON file format (habitat-lab field names plus SiteNav's, Y-up import) and the
# generator that samples sets on a building through the simulator.
find_package(ZLIB REQUIRED)
sitenav_library(sitenav_orchestrator_episode_set SOURCES episode_set.cc
                DEPS sitenav_proto PRIVATE_DEPS sitenav_common sitenav_geometry_proto nlohmann_json::nlohmann_json ZLIB::ZLIB)
sitenav_library(sitenav_orchestrator_episode_generator SOURCES episode_generator.cc
                DEPS sitenav_orchestrator_episode_set sitenav_proto gRPC::grpc++ PRIVATE_DEPS sitenav_common sitenav_geometry_proto)

if(SITENAV_BUILD_TESTS)
  sitenav_test(orchestrator_episode_set_test SOURCES episode_set_test.cc
               DEPS sitenav_orchestrator_episode_set sitenav_geometry_proto)
  # Generated sets on the sample building against the real sitenav-bim and sitenav-sim binaries.
  sitenav_test(orchestrator_episode_generator_test SOURCES episode_generator_test.cc
               DEPS sitenav_orchestrator_episode_generator sitenav_orchestrator_episode_set sitenav_test_support
                    sitenav_orchestrator_sample_building_testing sitenav_common sitenav_geometry_proto TIMEOUT 600)
  target_compile_definitions(orchestrator_episode_generator_test PRIVATE
                             SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()

# The land-air agent lives in the runner library, since MakePolicy (policy.cc) builds it.
target_sources(sitenav_orchestrator_runner PRIVATE land_air_policy.cc)
if(SITENAV_BUILD_TESTS)
  # A land-air episode with a curtain against the real bim, sim, planner, trigger, mapping and vlm binaries.
  sitenav_test(orchestrator_land_air_policy_test SOURCES land_air_policy_test.cc
               DEPS sitenav_orchestrator_runner sitenav_orchestrator_episode_generator sitenav_orchestrator_sample_building_testing
                    sitenav_test_support sitenav_fake_openai_server sitenav_common sitenav_geometry_proto TIMEOUT 600)
  target_compile_definitions(orchestrator_land_air_policy_test PRIVATE
                             SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
