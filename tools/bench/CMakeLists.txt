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

# The VLM proxy's transport: median time added to a 20-frame decide-actions call and 50 concurrent calls
# against the loopback fake server (issue 5 target: under 20 ms median).
if(TARGET sitenav_fake_openai_server)
  sitenav_executable(vlm_client_bench SOURCES vlm_client_bench.cc
                     DEPS sitenav_vlm_openai sitenav_vlm_json sitenav_fake_openai_server opencv_core opencv_imgproc
                          opencv_imgcodecs)
endif()
