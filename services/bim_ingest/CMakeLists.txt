# BIM ingestion: IFC (STEP Part-21) reading and the building model; sitenav-bim serves it.
# Tests labelled shared_data read the real IFC exports in ../shared/data/ifc (beside the repository).
sitenav_library(sitenav_bim SOURCES step_reader.cc DEPS absl::status absl::statusor absl::strings
                PRIVATE_DEPS absl::flat_hash_map)

sitenav_executable(sitenav-bim SOURCES main.cc DEPS sitenav_service_runtime sitenav_proto sitenav_bim)

if(SITENAV_BUILD_TESTS)
  sitenav_test(bim_step_reader_test SOURCES step_reader_test.cc DEPS sitenav_bim LABELS shared_data)
  target_compile_definitions(bim_step_reader_test PRIVATE SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc")
  sitenav_test(bim_step_fuzz_test SOURCES step_fuzz.cc step_fuzz_test.cc DEPS sitenav_bim TIMEOUT 300 LABELS shared_data)
  target_compile_definitions(bim_step_fuzz_test PRIVATE SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc")
endif()
