# SiteNav: BIM-grounded vision-language navigation backend for construction-site inspection robots.
cmake_minimum_required(VERSION 3.22)
project(SiteNav VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(SITENAV_BUILD_TESTS "Build the unit, contract and stack tests" ON)
option(SITENAV_WERROR "Treat compiler warnings as errors" OFF)
option(SITENAV_JEMALLOC "Link the SiteNav programs with jemalloc (libjemalloc-dev) instead of glibc's malloc" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

include(cmake/SitenavDependencies.cmake)
include(cmake/SitenavTargets.cmake)

if(SITENAV_BUILD_TESTS)
  enable_testing()
endif()

add_subdirectory(proto)
add_subdirectory(common)
add_subdirectory(services/orchestrator)
add_subdirectory(services/bim_ingest)
add_subdirectory(services/route_planner)
add_subdirectory(services/mapping)
add_subdirectory(services/vlm_proxy)
add_subdirectory(services/mode_decision)
add_subdirectory(sim)
add_subdirectory(tools)
if(SITENAV_BUILD_TESTS)
  add_subdirectory(tests)
endif()
