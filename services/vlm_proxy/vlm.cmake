# The VLM proxy's libraries (issue 5): reply parsing and the OpenAI-compatible transport.

# Tolerant extraction of the JSON object in a model's reply, and strict schema validation.
sitenav_library(sitenav_vlm_json SOURCES json_extract.cc
                DEPS absl::status absl::statusor nlohmann_json::nlohmann_json PRIVATE_DEPS absl::strings)

# The `openai` backend: chat completions over libcurl with retries, breaker and concurrency limit.
sitenav_library(sitenav_vlm_openai SOURCES openai_client.cc
                DEPS absl::status absl::statusor absl::time
                PRIVATE_DEPS sitenav_common CURL::libcurl nlohmann_json::nlohmann_json absl::strings)

if(SITENAV_BUILD_TESTS)
  # A scripted OpenAI-compatible server on loopback (HTTP/1.1, optional TLS), for tests and the bench.
  sitenav_library(sitenav_fake_openai_server SOURCES ${PROJECT_SOURCE_DIR}/tests/support/fake_openai_server.cc
                  DEPS absl::status absl::statusor absl::time nlohmann_json::nlohmann_json
                  PRIVATE_DEPS absl::strings OpenSSL::SSL Threads::Threads)

  sitenav_test(vlm_json_extract_test SOURCES json_extract_test.cc DEPS sitenav_vlm_json)
  sitenav_test(vlm_openai_client_test SOURCES openai_client_test.cc
               DEPS sitenav_vlm_openai sitenav_fake_openai_server sitenav_common absl::strings LABELS tls)
endif()

# Versioned prompt templates (prompts/<id>.v<N>.txt + schema) and their renderer.
sitenav_library(sitenav_vlm_prompts SOURCES prompts.cc
                DEPS absl::status absl::statusor nlohmann_json::nlohmann_json
                PRIVATE_DEPS sitenav_vlm_json sitenav_common sitenav_sha256 absl::strings)
target_compile_definitions(sitenav_vlm_prompts PRIVATE SITENAV_VLM_PROMPT_DIR="${CMAKE_CURRENT_SOURCE_DIR}/prompts")

# The response cache: validated answers by request content, LRU-bounded by entries and bytes.
sitenav_library(sitenav_vlm_cache SOURCES response_cache.cc PRIVATE_DEPS sitenav_sha256 absl::strings)

# The typed tasks: prompt -> chat completion -> extracted, validated answer, repair re-ask, fallback.
sitenav_library(sitenav_vlm_tasks SOURCES tasks.cc
                DEPS sitenav_vlm_prompts sitenav_vlm_openai sitenav_vlm_cache absl::status absl::statusor absl::time
                PRIVATE_DEPS sitenav_vlm_json sitenav_common sitenav_sha256 absl::strings nlohmann_json::nlohmann_json)

# The call trace (JSONL file, ring of recent calls, request digests) and its replay index.
sitenav_library(sitenav_vlm_trace SOURCES call_trace.cc
                DEPS sitenav_proto absl::status absl::statusor nlohmann_json::nlohmann_json
                PRIVATE_DEPS sitenav_common sitenav_sha256 absl::strings)

# Backends by name (openai, baseline, replay) with their validation and counters; the sitenav_vlm_* metrics.
sitenav_library(sitenav_vlm_backends SOURCES backends.cc
                DEPS sitenav_vlm_tasks sitenav_vlm_trace sitenav_vlm_openai sitenav_proto
                PRIVATE_DEPS sitenav_common absl::strings)
sitenav_library(sitenav_vlm_metrics SOURCES vlm_metrics.cc
                DEPS sitenav_vlm_tasks sitenav_vlm_openai sitenav_vlm_cache sitenav_proto prometheus-cpp::core)

if(SITENAV_BUILD_TESTS)
  sitenav_test(vlm_response_cache_test SOURCES response_cache_test.cc DEPS sitenav_vlm_cache)
  sitenav_test(vlm_call_trace_test SOURCES call_trace_test.cc DEPS sitenav_vlm_trace sitenav_proto sitenav_common)
  sitenav_test(vlm_prompts_test SOURCES prompts_test.cc DEPS sitenav_vlm_prompts sitenav_common)
  sitenav_test(vlm_tasks_test SOURCES tasks_test.cc
               DEPS sitenav_vlm_tasks sitenav_fake_openai_server sitenav_common absl::strings)
endif()
