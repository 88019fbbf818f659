# The VLM agent of inspection episodes (issue 9 item 1; seed 000): route planning stage and control loop.

# They live in the runner library, since MakePolicy (policy.cc) builds the VLM policy.
target_sources(sitenav_orchestrator_runner PRIVATE route_stage.cc vlm_policy.cc)

if(SITENAV_BUILD_TESTS)
  # A running sitenav-bim with the sample building and the peers an episode needs, for the episode tests.
  sitenav_library(sitenav_orchestrator_sample_building_testing SOURCES sample_building_testing.cc
                  DEPS sitenav_test_support sitenav_proto gRPC::grpc++ absl::statusor absl::time
                  PRIVATE_DEPS sitenav_orchestrator_runner sitenav_orchestrator_service sitenav_bim_client sitenav_common GTest::gtest)
  # Route planning and inspection episodes against the real sitenav-bim, sitenav-planner, sitenav-sim,
  # sitenav-vlm and sitenav-trigger binaries, and a misbehaving endpoint behind sitenav-vlm.
  sitenav_test(orchestrator_vlm_policy_test SOURCES vlm_policy_test.cc
               DEPS sitenav_orchestrator_runner sitenav_orchestrator_sample_building_testing sitenav_fake_openai_server sitenav_common
               TIMEOUT 900)
  target_compile_definitions(orchestrator_vlm_policy_test PRIVATE
                             SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
