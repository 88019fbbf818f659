# Trigger and mode decision (issue 8; seed 002 OITT, seed 000 VLM call gate); sitenav-trigger serves it.

# The algorithm library: eq. (2), the consensus, brake-and-wait, energy, the call gate, sessions. It knows
# the VLM proxy only through TraversabilityJudge.
sitenav_library(sitenav_trigger SOURCES oitt.cc brake_and_wait.cc energy_ledger.cc vlm_query_gate.cc
                trigger_session.cc traversability_judge.cc
                DEPS sitenav_proto absl::status absl::statusor absl::time gRPC::grpc++
                PRIVATE_DEPS sitenav_common sitenav_geometry_proto absl::strings)

# The gRPC layer, and the binary.
sitenav_library(sitenav_trigger_service SOURCES trigger_service.cc
                DEPS sitenav_trigger sitenav_proto gRPC::grpc++ prometheus-cpp::core
                PRIVATE_DEPS sitenav_common absl::flags absl::strings)
sitenav_executable(sitenav-trigger SOURCES main.cc DEPS sitenav_service_runtime sitenav_trigger_service)

if(SITENAV_BUILD_TESTS)
  sitenav_test(trigger_oitt_test SOURCES oitt_test.cc DEPS sitenav_trigger)
  sitenav_test(trigger_brake_and_wait_test SOURCES brake_and_wait_test.cc DEPS sitenav_trigger)
  sitenav_test(trigger_energy_ledger_test SOURCES energy_ledger_test.cc DEPS sitenav_trigger)
  sitenav_test(trigger_vlm_query_gate_test SOURCES vlm_query_gate_test.cc DEPS sitenav_trigger)
  sitenav_test(trigger_session_test SOURCES trigger_session_test.cc DEPS sitenav_trigger)
  # Over real gRPC against the VLM proxy in process: its baseline, and the fake OpenAI endpoint.
  sitenav_test(trigger_service_test SOURCES trigger_service_test.cc
               DEPS sitenav_trigger_service sitenav_vlm_service sitenav_fake_openai_server sitenav_test_support
                    sitenav_common sitenav_image_proto opencv_core prometheus-cpp::core)
endif()
