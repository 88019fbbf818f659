# The orchestrator service: episode records (episode_store), top-down maps (top_down_map), the gRPC layer
# with its worker pool (orchestrator_service) and the binary.
sitenav_library(sitenav_orchestrator_store SOURCES episode_store.cc
                DEPS sitenav_proto PRIVATE_DEPS sitenav_common)
sitenav_library(sitenav_orchestrator_top_down_map SOURCES top_down_map.cc
                DEPS sitenav_proto PRIVATE_DEPS sitenav_image_proto opencv_core opencv_imgproc)
# The aggregate report of benchmark runs (tables, CSV, JSON).
sitenav_library(sitenav_orchestrator_benchmark_report SOURCES benchmark_report.cc DEPS sitenav_proto PRIVATE_DEPS sitenav_orchestrator_store)
# Its PNG bar plots (OpenCV).
sitenav_library(sitenav_orchestrator_benchmark_plots SOURCES benchmark_plots.cc
                DEPS sitenav_proto PRIVATE_DEPS sitenav_image_proto opencv_core opencv_imgproc)
# Episode sets under the data folder (episode_set_store).
sitenav_library(sitenav_orchestrator_episode_set_store SOURCES episode_set_store.cc
                DEPS sitenav_proto PRIVATE_DEPS sitenav_common)
sitenav_library(sitenav_orchestrator_service SOURCES orchestrator_service.cc
                DEPS sitenav_orchestrator_store sitenav_orchestrator_episode_set_store sitenav_orchestrator_runner sitenav_proto
                     gRPC::grpc++ prometheus-cpp::core
                PRIVATE_DEPS sitenav_orchestrator_top_down_map sitenav_orchestrator_episode_set sitenav_orchestrator_benchmark_report
                             sitenav_orchestrator_benchmark_plots
                             sitenav_orchestrator_episode_generator sitenav_common sitenav_sha256)

# sitenav-orchestrator: the orchestrator service.
sitenav_executable(sitenav-orchestrator SOURCES main.cc DEPS sitenav_service_runtime sitenav_orchestrator_service)

if(SITENAV_BUILD_TESTS)
  sitenav_test(orchestrator_episode_store_test SOURCES episode_store_test.cc DEPS sitenav_orchestrator_store sitenav_common)
  sitenav_test(orchestrator_benchmark_report_test SOURCES benchmark_report_test.cc
               DEPS sitenav_orchestrator_benchmark_report sitenav_orchestrator_benchmark_plots sitenav_image_proto opencv_core)
  sitenav_test(orchestrator_top_down_map_test SOURCES top_down_map_test.cc
               DEPS sitenav_orchestrator_top_down_map sitenav_image_proto opencv_core)
  # The service over gRPC with real sitenav-bim and sitenav-sim processes.
  sitenav_test(orchestrator_service_test SOURCES orchestrator_service_test.cc
               DEPS sitenav_orchestrator_service sitenav_orchestrator_sample_building_testing sitenav_test_support sitenav_common
                    sitenav_image_proto opencv_core prometheus-cpp::core
               TIMEOUT 300)
  target_compile_definitions(orchestrator_service_test PRIVATE
                             SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  # Episode sets and benchmarks over gRPC with real sitenav-bim and sitenav-sim processes.
  sitenav_test(orchestrator_benchmark_service_test SOURCES benchmark_service_test.cc
               DEPS sitenav_orchestrator_service sitenav_orchestrator_episode_set sitenav_orchestrator_sample_building_testing
                    sitenav_test_support sitenav_common TIMEOUT 400)
  target_compile_definitions(orchestrator_benchmark_service_test PRIVATE
                             SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
