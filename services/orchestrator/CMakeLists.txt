# Episode metrics as habitat-lab computes them.
sitenav_library(sitenav_orchestrator_metrics SOURCES episode_metrics.cc DEPS Eigen3::Eigen)
# The seed 004 expert: a PD rule along the navmesh shortest path.
sitenav_library(sitenav_orchestrator_expert SOURCES expert_agent.cc DEPS Eigen3::Eigen)
# One episode against the services: the runner sets it up, an agent's policy drives it (policy.h).
sitenav_library(sitenav_orchestrator_runner SOURCES episode_runner.cc episode_context.cc policy.cc expert_policy.cc
                DEPS sitenav_orchestrator_metrics sitenav_orchestrator_expert sitenav_orchestrator_episode_set sitenav_proto gRPC::grpc++
                PRIVATE_DEPS sitenav_common sitenav_geometry_proto)
include(vlm_policy.cmake)
include(object_search.cmake)

# The service, its records and maps, and the sitenav-orchestrator binary.
include(service.cmake)

if(SITENAV_BUILD_TESTS)
  sitenav_test(orchestrator_episode_metrics_test SOURCES episode_metrics_test.cc DEPS sitenav_orchestrator_metrics)
  # Episodes against the real sitenav-bim and sitenav-sim binaries.
  sitenav_test(orchestrator_episode_runner_test SOURCES episode_runner_test.cc
               DEPS sitenav_orchestrator_runner sitenav_orchestrator_sample_building_testing sitenav_common TIMEOUT 300)
  target_compile_definitions(orchestrator_episode_runner_test PRIVATE
                             SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  sitenav_test(orchestrator_expert_agent_test SOURCES expert_agent_test.cc DEPS sitenav_orchestrator_expert)
endif()

include(episode_sets.cmake)
include(dataset.cmake)
