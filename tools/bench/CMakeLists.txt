# Benchmarks: build in Release (the default build type) and quote medians of several runs.
sitenav_executable(bim_ingest_bench SOURCES bim_ingest_bench.cc DEPS sitenav_bim)
target_compile_definitions(bim_ingest_bench PRIVATE SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc"
                           SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")

# The simulator's CPU renderer (issue 4 targets: 640x480 at 200 fps, 1280x720 at 80 fps on one core).
sitenav_executable(sim_render_bench SOURCES sim_render_bench.cc DEPS sitenav_sim_test_scenes sitenav_sim_clutter)
target_compile_definitions(sim_render_bench PRIVATE
                           SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")

# The simulator's navmesh: build time and query latency on the sample building.
sitenav_executable(sim_navmesh_bench SOURCES sim_navmesh_bench.cc DEPS sitenav_sim_navmesh sitenav_sim_test_scenes)
target_compile_definitions(sim_navmesh_bench PRIVATE
                           SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")

# The simulator's physics: ms per action (sweeps, ground following) on the sample building with clutter.
sitenav_executable(sim_motion_bench SOURCES sim_motion_bench.cc DEPS sitenav_sim_world sitenav_sim_test_scenes)
target_compile_definitions(sim_motion_bench PRIVATE
                           SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")

# A session's action step (physics + one render; issue 4 target: under 10 ms) on the sample building.
sitenav_executable(sim_step_bench SOURCES sim_step_bench.cc DEPS sitenav_sim_session sitenav_bim_ingest sitenav_common)
target_compile_definitions(sim_step_bench PRIVATE
                           SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")

# The VLM proxy's transport and the whole service over gRPC: median time added to a 20-frame
# decide-actions call and 50 concurrent calls against the loopback fake server (issue 5 target: under 20 ms
# median).
if(TARGET sitenav_fake_openai_server)
  sitenav_executable(vlm_client_bench SOURCES vlm_client_bench.cc
                     DEPS sitenav_vlm_openai sitenav_vlm_json sitenav_fake_openai_server opencv_core opencv_imgproc
                          opencv_imgcodecs sitenav_vlm_service sitenav_test_support prometheus-cpp::core)
endif()

# The mapping's depth integration: ms per 640x480 frame, OctoMap's insertPointCloud against the fast path
# (issue 7 target: 10x faster and under 50 ms per frame at 5 cm) on simulator frames of the sample building.
sitenav_executable(mapping_integrate_bench SOURCES mapping_integrate_bench.cc
                   DEPS sitenav_mapping sitenav_mapping_testing sitenav_sim_test_scenes)
target_compile_definitions(mapping_integrate_bench PRIVATE
                           SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")

# The trigger policies of seed 002 table I on a scripted curtain corridor, through TriggerService and
# VlmService over gRPC with the fake endpoint answering after 3 s (issue 8: time, energy, flight, calls).
if(TARGET sitenav_fake_openai_server)
  sitenav_executable(trigger_policy_bench SOURCES trigger_policy_bench.cc
                     DEPS sitenav_trigger_service sitenav_vlm_service sitenav_fake_openai_server sitenav_test_support
                          sitenav_image_proto opencv_core)
endif()

# Scene-graph route planning: K = 5 candidates on the sample building and a generated 1,000-node building
# (issue 6 target: under 5 ms).
sitenav_executable(planner_route_bench SOURCES planner_route_bench.cc DEPS sitenav_planner_routes sitenav_bim_ingest sitenav_common)
target_compile_definitions(planner_route_bench PRIVATE
                           SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")

# Grid A* and Hybrid-A* across the sample building's ground floor at 5 cm cells (issue 6 target: under
# 50 ms median; Nav2's Smac Hybrid-A*: 2-20 ms on 147k-cell maps).
sitenav_executable(planner_grid_bench SOURCES planner_grid_bench.cc
                   DEPS sitenav_planner_grid sitenav_bim_ingest sitenav_bim_world_mesh sitenav_common opencv_core opencv_imgproc)
target_compile_definitions(planner_grid_bench PRIVATE
                           SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")

# The orchestrator's overhead per ObjectNav step (everything but VLM latency) with EpisodeRunner in-process
# against the real bim, sim, mapping and vlm binaries on loopback (issue 9 target: under 15 ms median at
# 640x480 with mapping on).
if(SITENAV_BUILD_TESTS)
  sitenav_executable(orchestrator_step_bench SOURCES orchestrator_step_bench.cc
                     DEPS sitenav_orchestrator_runner sitenav_orchestrator_sample_building_testing sitenav_test_support
                          gRPC::grpc++)
  target_compile_definitions(orchestrator_step_bench PRIVATE
                             SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
