# Every third-party dependency of SiteNav, found once here (Debian 12 packages; see tools/setup).
find_package(Threads REQUIRED)
find_package(Protobuf 3.21 REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(Eigen3 3.4 CONFIG REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(octomap CONFIG REQUIRED)
find_package(Bullet REQUIRED)
find_package(CURL REQUIRED)
find_package(OpenSSL 3 REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)
find_package(TinyGLTF CONFIG REQUIRED)
# The GLU tessellator (libglu1-mesa-dev) triangulates polygons with holes; it needs no GL context.
find_library(SITENAV_GLU_LIBRARY GLU REQUIRED)
if(SITENAV_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
endif()
# jemalloc for the programs (sitenav_executable): the services allocate and free per frame (octree nodes,
# protobuf messages, image buffers), where glibc's malloc cost the mapping service a third of its depth
# integration time (tools/bench/mapping_integrate_bench).
if(SITENAV_JEMALLOC)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(JEMALLOC REQUIRED IMPORTED_TARGET jemalloc)
endif()

find_program(SITENAV_PROTOC protoc REQUIRED)
find_program(SITENAV_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
find_path(SITENAV_GRPC_PROTO_DIR grpc/health/v1/health.proto
          PATHS /usr/share/grpc-proto REQUIRED
          DOC "Folder holding grpc/health/v1/health.proto (Debian package grpc-proto)")

# Recast/Detour (librecast-dev) ships headers and libraries only, no CMake or pkg-config file: imported
# targets named as upstream's recastnavigation-config.cmake names them, so a newer install drops in.
find_path(SITENAV_RECAST_INCLUDE_DIR Recast.h PATH_SUFFIXES recastnavigation REQUIRED)
foreach(component Recast Detour)
  find_library(SITENAV_${component}_LIBRARY ${component} REQUIRED)
  add_library(RecastNavigation::${component} UNKNOWN IMPORTED)
  set_target_properties(RecastNavigation::${component} PROPERTIES
    IMPORTED_LOCATION ${SITENAV_${component}_LIBRARY} INTERFACE_INCLUDE_DIRECTORIES ${SITENAV_RECAST_INCLUDE_DIR})
endforeach()
