# BIM ingestion: IFC (STEP Part-21) reading and the building model; sitenav-bim serves it.
# Tests labelled shared_data read the real IFC exports in ../shared/data/ifc (beside the repository).
sitenav_library(sitenav_bim SOURCES step_reader.cc ifc_geometry.cc ifc_model.cc scene_graph.cc
                DEPS absl::status absl::statusor absl::strings Eigen3::Eigen
                PRIVATE_DEPS absl::flat_hash_map)

# Floor plans: drawn with OpenCV, encoded through common/image_proto.
sitenav_library(sitenav_bim_floor_plan SOURCES floor_plan.cc DEPS sitenav_bim sitenav_image_proto
                PRIVATE_DEPS opencv_core opencv_imgproc)

# The ingestion end to end (ingest.h), its protos and JSON (building_proto.h) and the store on disk
# (building_store.h): what the service and `sitenav bim ingest` share.
sitenav_library(sitenav_bim_ingest SOURCES building_proto.cc ingest.cc building_store.cc
                DEPS sitenav_bim sitenav_proto sitenav_common
                PRIVATE_DEPS sitenav_bim_floor_plan sitenav_bim_world_mesh sitenav_geometry_proto sitenav_sha256)

# The gRPC layer.
sitenav_library(sitenav_bim_service SOURCES bim_service.cc
                DEPS sitenav_bim_ingest sitenav_proto gRPC::grpc++ prometheus-cpp::core
                PRIVATE_DEPS sitenav_sha256 sitenav_upload)
sitenav_executable(sitenav-bim SOURCES main.cc DEPS sitenav_service_runtime sitenav_bim_service)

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
  sitenav_test(bim_building_proto_test SOURCES building_proto_test.cc DEPS sitenav_bim_ingest LABELS shared_data)
  target_compile_definitions(bim_building_proto_test PRIVATE
    SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc"
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  sitenav_test(bim_building_store_test SOURCES building_store_test.cc DEPS sitenav_bim_ingest)
  target_compile_definitions(bim_building_store_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  sitenav_test(bim_service_test SOURCES bim_service_test.cc DEPS sitenav_bim_service sitenav_common sitenav_test_support
               sitenav_sha256 prometheus-cpp::core TIMEOUT 300)
  target_compile_definitions(bim_service_test PRIVATE
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
  sitenav_test(bim_building_topology_test SOURCES building_topology_test.cc DEPS sitenav_bim LABELS shared_data)
  target_compile_definitions(bim_building_topology_test PRIVATE
    SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc"
    SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
endif()
include(world_mesh.cmake)
