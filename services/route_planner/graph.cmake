# The route planner's graph half (issue 6 items 1-5): instruction parsing, scene-graph search, route
# selection, route text and text metrics. Plain libraries with their unit tests beside them; the gRPC
# layer (planner_service) is in CMakeLists.txt.

# A* and Yen's K shortest loopless paths on a plain multigraph.
sitenav_library(sitenav_planner_search SOURCES graph_search.cc DEPS Eigen3::Eigen)

# Candidate routes on a building's scene graph (costs, constraints, legs, turns, landmarks, text).
sitenav_library(sitenav_planner_routes SOURCES scene_routes.cc
                DEPS sitenav_planner_search sitenav_proto absl::status absl::statusor
                PRIVATE_DEPS sitenav_geometry_proto sitenav_common absl::strings absl::str_format)

# Instruction -> start and target places (codes, names, long names, kinds on floors).
sitenav_library(sitenav_planner_instructions SOURCES instruction_parser.cc
                DEPS sitenav_planner_routes sitenav_proto PRIVATE_DEPS absl::strings)

# The VLM proxy as route selection and route text use it, and the gRPC client of it.
sitenav_library(sitenav_planner_route_vlm SOURCES route_vlm.cc
                DEPS sitenav_proto absl::statusor absl::time gRPC::grpc++ PRIVATE_DEPS sitenav_common)

# Route selection (deterministic scorer or VLM) and route text (templates or VLM), validated.
sitenav_library(sitenav_planner_route_choice SOURCES route_choice.cc route_text.cc
                DEPS sitenav_planner_route_vlm sitenav_planner_routes sitenav_proto
                PRIVATE_DEPS sitenav_common sitenav_geometry_proto absl::strings absl::str_format)

# Corpus BLEU-4 (sacrebleu's numbers), ROUGE-L F1 and Token F1 on whitespace tokens.
sitenav_library(sitenav_text_metrics SOURCES text_metrics.cc DEPS absl::status absl::statusor
                PRIVATE_DEPS absl::strings)

if(SITENAV_BUILD_TESTS)
  sitenav_test(planner_graph_search_test SOURCES graph_search_test.cc DEPS sitenav_planner_search)
  sitenav_test(planner_scene_routes_test SOURCES scene_routes_test.cc
               DEPS sitenav_planner_routes sitenav_bim_ingest sitenav_common)
  target_compile_definitions(planner_scene_routes_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  sitenav_test(planner_instruction_parser_test SOURCES instruction_parser_test.cc
               DEPS sitenav_planner_instructions sitenav_bim_ingest sitenav_common)
  target_compile_definitions(planner_instruction_parser_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  sitenav_test(planner_route_choice_test SOURCES route_choice_test.cc route_text_test.cc
               DEPS sitenav_planner_route_choice sitenav_bim_ingest sitenav_common)
  target_compile_definitions(planner_route_choice_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  sitenav_test(planner_text_metrics_test SOURCES text_metrics_test.cc DEPS sitenav_text_metrics)
endif()
