# BIM ingestion: IFC (STEP Part-21) reading and the building model; sitenav-bim serves it.
# Tests labelled shared_data read the real IFC exports in ../shared/data/ifc (beside the repository).
sitenav_library(sitenav_bim SOURCES step_reader.cc ifc_geometry.cc ifc_model.cc scene_graph.cc building_json.cc
                DEPS absl::status absl::statusor absl::strings Eigen3::Eigen
                PRIVATE_DEPS absl::flat_hash_map nlohmann_json::nlohmann_json)

# Floor plans: drawn with OpenCV, encoded through common/image_proto.
sitenav_library(sitenav_bim_floor_plan SOURCES floor_plan.cc DEPS sitenav_bim sitenav_image_proto
                PRIVATE_DEPS opencv_core opencv_imgproc)

sitenav_executable(sitenav-bim SOURCES main.cc DEPS sitenav_service_runtime sitenav_proto sitenav_bim)

if(SITENAV_BUILD_TESTS)
  sitenav_test(bim_step_reader_test SOURCES step_reader_test.cc DEPS sitenav_bim LABELS shared_data)
  target_compile_definitions(bim_step_reader_test PRIVATE SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc")
  sitenav_test(bim_step_fuzz_test SOURCES step_fuzz.cc step_fuzz_test.cc DEPS sitenav_bim TIMEOUT 300 LABELS shared_data)
  target_compile_definitions(bim_step_fuzz_test PRIVATE SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc")
  sitenav_test(bim_ifc_geometry_test SOURCES ifc_geometry_test.cc DEPS sitenav_bim)
  sitenav_test(bim_ifc_model_test SOURCES ifc_model_test.cc DEPS sitenav_bim TIMEOUT 300 LABELS shared_data)
  target_compile_definitions(bim_ifc_model_test PRIVATE SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc")
  sitenav_test(bim_scene_graph_test SOURCES scene_graph_test.cc DEPS sitenav_bim)
  sitenav_test(bim_floor_plan_test SOURCES floor_plan_test.cc
               DEPS sitenav_bim_floor_plan opencv_core opencv_imgcodecs LABELS shared_data)
  target_compile_definitions(bim_floor_plan_test PRIVATE
    SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc"
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  sitenav_test(bim_building_topology_test SOURCES building_topology_test.cc DEPS sitenav_bim LABELS shared_data)
  target_compile_definitions(bim_building_topology_test PRIVATE
    SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc"
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
