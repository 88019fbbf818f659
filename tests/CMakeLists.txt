# Tests that span more than one library: the test-only proto, contract tests of every service binary and
# the native stack test. Unit tests live beside the code they test.

sitenav_generate_protos(test_proto_srcs ${CMAKE_CURRENT_SOURCE_DIR}/proto
  ${CMAKE_CURRENT_SOURCE_DIR}/proto/sitenav/test/echo.proto)
add_library(sitenav_test_proto STATIC ${test_proto_srcs})
target_include_directories(sitenav_test_proto SYSTEM PUBLIC ${CMAKE_BINARY_DIR}/proto_gen)
target_link_libraries(sitenav_test_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

# Helpers shared by tests.
sitenav_library(sitenav_test_support SOURCES support/http_get.cc support/service_process.cc support/in_process_server.cc
                DEPS sitenav_common CURL::libcurl gRPC::grpc++ PRIVATE_DEPS nlohmann_json::nlohmann_json)

# One contract test program; ctest runs it once per service so failures name the service.
sitenav_test(contract_test SOURCES contract_test.cc
             DEPS sitenav_test_support sitenav_proto sitenav_health_proto sitenav_reflection_proto NO_CTEST)
foreach(service orchestrator bim planner mapping vlm trigger sim)
  add_test(NAME contract_${service} COMMAND contract_test --gtest_filter=*/ContractTest.*/${service})
  set_tests_properties(contract_${service} PROPERTIES TIMEOUT 120 LABELS contract
                       ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
endforeach()

# The native stack: tools/stack up, sitenav health on all seven, tools/stack down.
add_test(NAME stack_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/stack_test.sh)
set_tests_properties(stack_test PROPERTIES TIMEOUT 120 LABELS stack RUN_SERIAL TRUE
                     ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin")

# Mutual TLS between the real binaries and the sitenav client.
add_test(NAME tls_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tls_test.sh)
set_tests_properties(tls_test PROPERTIES TIMEOUT 60 LABELS tls ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin")

# The sample building: the committed IFC is what the generator writes, and it has the seed's statistics
# (checked by an independent reader).
find_program(SITENAV_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
add_test(NAME sample_building_generated COMMAND ${SITENAV_PYTHON3} ${PROJECT_SOURCE_DIR}/tools/gen_sample_building.py --check)
add_test(NAME sample_building_statistics COMMAND ${SITENAV_PYTHON3} ${PROJECT_SOURCE_DIR}/tools/check_sample_building.py)
set_tests_properties(sample_building_generated sample_building_statistics PROPERTIES TIMEOUT 120 LABELS sample_building)

# sitenav bim ingest locally and through sitenav-bim: same products, persistence, errors.
add_test(NAME bim_cli_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bim_cli_test.sh ${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc)
set_tests_properties(bim_cli_test PROPERTIES TIMEOUT 120 LABELS bim ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin")

# sitenav sim render / path on the sample building.
add_test(NAME sim_cli_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/sim_cli_test.sh ${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc)
set_tests_properties(sim_cli_test PROPERTIES TIMEOUT 120 LABELS sim ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin")

# sitenav vlm ask against sitenav-vlm's built-in baseline.
add_test(NAME vlm_cli_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/vlm_cli_test.sh ${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc)
set_tests_properties(vlm_cli_test PROPERTIES TIMEOUT 120 LABELS vlm ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin")

# sitenav plan route locally and through sitenav-planner + sitenav-bim; sitenav plan eval.
add_test(NAME planner_cli_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/plan_cli_test.sh ${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc)
set_tests_properties(planner_cli_test PROPERTIES TIMEOUT 120 LABELS planner ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin")

# sitenav-sim on a building fetched from sitenav-bim, both as real processes on loopback.
sitenav_test(bim_sim_processes_test SOURCES bim_sim_processes_test.cc DEPS sitenav_test_support sitenav_proto sitenav_common sitenav_bim_client)
target_compile_definitions(bim_sim_processes_test PRIVATE
                           SITENAV_SAMPLE_BUILDING="${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc")

# sitenav map integrate on a rendered depth image of the sample building.
add_test(NAME map_cli_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/map_cli_test.sh ${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc)
set_tests_properties(map_cli_test PROPERTIES TIMEOUT 120 LABELS mapping ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin")

# sitenav run inspect through the native stack (tools/stack with a port offset) on the sample building.
add_test(NAME run_cli_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_cli_test.sh ${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc)
set_tests_properties(run_cli_test PROPERTIES TIMEOUT 300 LABELS orchestrator RUN_SERIAL TRUE
                     ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin")

# sitenav sets generate / export through the native stack (tools/stack with a port offset) on the sample building.
add_test(NAME sets_cli_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/sets_cli_test.sh ${PROJECT_SOURCE_DIR}/sim/scenes/sample_building.ifc)
set_tests_properties(sets_cli_test PROPERTIES TIMEOUT 300 LABELS orchestrator RUN_SERIAL TRUE
                     ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin")

# tests/contract/run (the contract suite against a running stack) against a live native stack.
add_test(NAME contract_run_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/contract/run_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(contract_run_test PROPERTIES TIMEOUT 120 LABELS "contract;stack" RUN_SERIAL TRUE
                     ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin")

# The Python client (tools/python) against a live native stack; stubs are generated into the build folder.
add_test(NAME python_client_test COMMAND ${SITENAV_PYTHON3} -m unittest discover -s ${PROJECT_SOURCE_DIR}/tools/python/tests -v)
set_tests_properties(python_client_test PROPERTIES TIMEOUT 120 LABELS python RUN_SERIAL TRUE
                     ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin;SITENAV_PY_GEN_DIR=${CMAKE_BINARY_DIR}/python_gen")

# deploy/ and docker-compose.yml: structure against common/services.h, kustomize, compose config, promtool;
# and the image builder's configure (deploy/docker/Dockerfile: no tests, no benchmarks) in a temporary folder.
add_test(NAME deploy_test COMMAND ${SITENAV_PYTHON3} -m unittest discover -s ${PROJECT_SOURCE_DIR}/deploy/tests -v)
set_tests_properties(deploy_test PROPERTIES TIMEOUT 120 LABELS deploy)

# The stack in containers (issue 10): base image, image builds, compose up, contract suite, CLI and Python
# episodes, Prometheus targets, the simulator killed mid-episode, down -v. Skipped (exit 77, said in the
# output) where no Docker engine runs. Uses the default ports, so it runs alone.
add_test(NAME compose_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/compose_test.sh)
set_tests_properties(compose_test PROPERTIES TIMEOUT 3600 LABELS docker RUN_SERIAL TRUE SKIP_RETURN_CODE 77
                     ENVIRONMENT "SITENAV_BUILD_DIR=${CMAKE_BINARY_DIR};SITENAV_PY_GEN_DIR=${CMAKE_BINARY_DIR}/python_gen")
