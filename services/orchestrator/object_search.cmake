# The object-search agents (issue 9 item 1; seeds 001 and 003).

# The simulated object detector: ground-truth visibility with miss and false-positive rates.
sitenav_library(sitenav_orchestrator_detector SOURCES detector.cc DEPS sitenav_proto absl::status
                PRIVATE_DEPS absl::strings)

# The frontier and value-map policies live in the runner library, since MakePolicy (policy.cc) builds them.
target_sources(sitenav_orchestrator_runner PRIVATE object_search_policy.cc)
target_link_libraries(sitenav_orchestrator_runner PUBLIC sitenav_orchestrator_detector)

if(SITENAV_BUILD_TESTS)
  sitenav_test(orchestrator_detector_test SOURCES detector_test.cc DEPS sitenav_orchestrator_detector)
  # ObjectNav episodes against the real sitenav-bim, sitenav-sim, sitenav-mapping and sitenav-vlm binaries.
  sitenav_test(orchestrator_object_search_test SOURCES object_search_policy_test.cc
               DEPS sitenav_orchestrator_runner sitenav_orchestrator_sample_building_testing sitenav_test_support sitenav_common TIMEOUT 600)
  target_compile_definitions(orchestrator_object_search_test PRIVATE
                             SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
