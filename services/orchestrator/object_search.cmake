# The object-search agents (issue 9 item 1; seeds 001 and 003).

# The object detectors: simulated (ground-truth visibility with miss and false-positive rates) and the
# VLM proxy's DetectTarget.
sitenav_library(sitenav_orchestrator_detector SOURCES detector.cc DEPS sitenav_proto absl::status
                PRIVATE_DEPS absl::strings sitenav_common sitenav_image_proto opencv_core)

# Map writes (value updates, depth integration) in order on a background thread.
sitenav_library(sitenav_orchestrator_call_queue SOURCES call_queue.cc DEPS gRPC::grpc++ Threads::Threads)

# The frontier and value-map policies live in the runner library, since MakePolicy (policy.cc) builds them.
target_sources(sitenav_orchestrator_runner PRIVATE object_search_policy.cc)
target_link_libraries(sitenav_orchestrator_runner PUBLIC sitenav_orchestrator_detector
                      PRIVATE sitenav_orchestrator_call_queue)

if(SITENAV_BUILD_TESTS)
  sitenav_test(orchestrator_call_queue_test SOURCES call_queue_test.cc DEPS sitenav_orchestrator_call_queue)
  # The VLM detector against the real sitenav-vlm binary (baseline backend).
  sitenav_test(orchestrator_detector_test SOURCES detector_test.cc
               DEPS sitenav_orchestrator_detector sitenav_test_support sitenav_proto sitenav_image_proto opencv_core)
  # ObjectNav episodes against the real sitenav-bim, sitenav-sim, sitenav-mapping and sitenav-vlm binaries.
  sitenav_test(orchestrator_object_search_test SOURCES object_search_policy_test.cc
               DEPS sitenav_orchestrator_runner sitenav_orchestrator_sample_building_testing sitenav_test_support sitenav_common TIMEOUT 600)
  target_compile_definitions(orchestrator_object_search_test PRIVATE
                             SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  # ObjectNav with the VLM agent (the VLM as detector): baseline backend and a fake model.
  sitenav_test(orchestrator_vlm_object_search_test SOURCES vlm_object_search_test.cc
               DEPS sitenav_orchestrator_runner sitenav_orchestrator_sample_building_testing sitenav_test_support
                    sitenav_fake_openai_server sitenav_common TIMEOUT 300)
  target_compile_definitions(orchestrator_vlm_object_search_test PRIVATE
                             SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
