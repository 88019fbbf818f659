# Benchmarks: build in Release (the default build type) and quote medians of several runs.
sitenav_executable(step_bench SOURCES step_bench.cc DEPS sitenav_bim)
target_compile_definitions(step_bench PRIVATE SITENAV_IFC_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/ifc")
