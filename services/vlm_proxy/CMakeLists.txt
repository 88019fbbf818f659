include(vlm.cmake)

# The built-in baseline backend (no model).
sitenav_library(sitenav_vlm_baseline SOURCES baseline.cc DEPS sitenav_vlm_tasks Eigen3::Eigen PRIVATE_DEPS absl::str_format)

# The gRPC layer over the tasks, and the binary.
sitenav_library(sitenav_vlm_service SOURCES vlm_service.cc
                DEPS sitenav_vlm_tasks sitenav_vlm_baseline sitenav_vlm_backends sitenav_vlm_trace sitenav_vlm_metrics
                     sitenav_vlm_cache sitenav_proto gRPC::grpc++
                PRIVATE_DEPS sitenav_image_proto sitenav_common opencv_core opencv_imgproc)
sitenav_executable(sitenav-vlm SOURCES main.cc DEPS sitenav_service_runtime sitenav_vlm_service)
if(SITENAV_BUILD_TESTS)
  sitenav_test(vlm_baseline_test SOURCES baseline_test.cc DEPS sitenav_vlm_baseline)
  # The baseline on frames the simulator renders of the sample building.
  sitenav_test(vlm_baseline_render_test SOURCES baseline_render_test.cc
               DEPS sitenav_vlm_baseline sitenav_sim_session sitenav_bim_ingest sitenav_common)
  target_compile_definitions(vlm_baseline_render_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  sitenav_test(vlm_service_test SOURCES vlm_service_test.cc
               DEPS sitenav_vlm_service sitenav_fake_openai_server sitenav_test_support sitenav_common sitenav_image_proto opencv_core)
  # Replay, cache, trace file, DetectTarget, backend management and metrics through the gRPC service.
  sitenav_test(vlm_service_features_test SOURCES vlm_service_features_test.cc
               DEPS sitenav_vlm_service sitenav_fake_openai_server sitenav_test_support sitenav_service_runtime
                    sitenav_common sitenav_image_proto opencv_core prometheus-cpp::core)
endif()
