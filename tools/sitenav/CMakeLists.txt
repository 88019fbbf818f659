# build/bin/sitenav: the command-line client of every SiteNav service.
sitenav_library(sitenav_cli
  SOURCES commands.cc health_command.cc diagnostics_commands.cc bim_command.cc sim_command.cc vlm_command.cc
          map_command.cc plan_command.cc
  DEPS sitenav_common sitenav_health_proto sitenav_reflection_proto sitenav_bim_ingest sitenav_sim_session sitenav_image_proto sitenav_sha256 sitenav_bim_client
       opencv_core opencv_imgproc sitenav_mapping_proto
       sitenav_planner_routes sitenav_planner_route_choice sitenav_text_metrics)
# `sitenav plan grid` (RunPlanGrid, plan_grid_command.h): the grid planners on an occupancy PNG.
target_sources(sitenav_cli PRIVATE plan_grid_command.cc)
target_link_libraries(sitenav_cli PUBLIC sitenav_planner_grid_proto)
# `sitenav run` (RunRun): one episode through sitenav-orchestrator, followed live.
target_sources(sitenav_cli PRIVATE run_command.cc)
# `sitenav bench` (RunBench): an episode set as a benchmark through sitenav-orchestrator, with its report.
target_sources(sitenav_cli PRIVATE bench_command.cc bench_agents.cc)
target_link_libraries(sitenav_cli PRIVATE sitenav_orchestrator_benchmark_report)
# `sitenav sets` (RunSets): episode sets generated and exported through sitenav-orchestrator.
target_sources(sitenav_cli PRIVATE set_command.cc)
target_link_libraries(sitenav_cli PRIVATE sitenav_orchestrator_episode_set)
sitenav_executable(sitenav SOURCES main.cc DEPS sitenav_cli)
# The --agents parser of `sitenav bench` (bench_agents.h).
if(SITENAV_BUILD_TESTS)
  sitenav_test(bench_agents_test SOURCES bench_agents_test.cc DEPS sitenav_cli)
endif()
