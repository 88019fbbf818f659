# Benchmarks: build in Release (the default build type) and quote medians of several runs.
sitenav_executable(bim_ingest_bench SOURCES bim_ingest_bench.cc DEPS sitenav_bim)
target_compile_definitions(bim_ingest_bench PRIVATE SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc"
                           SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")
