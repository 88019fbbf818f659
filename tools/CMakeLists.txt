# Command-line tools: the `sitenav` client (stack launcher, setup and image scripts sit beside it).
add_subdirectory(sitenav)
# Benchmarks (tools/bench): off in the container images, which ship only the services and the CLI.
option(SITENAV_BUILD_BENCHMARKS "Build the benchmark programs in tools/bench" ON)
if(SITENAV_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
