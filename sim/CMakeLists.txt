# Simulator: the libraries of sitenav-sim, each in its own .cmake file (world and motion, CPU rendering,
# navmesh), and the service binary.
include(world.cmake OPTIONAL)
include(render.cmake OPTIONAL)
include(navmesh.cmake OPTIONAL)

# sitenav-sim: the simulator service.
sitenav_executable(sitenav-sim SOURCES main.cc DEPS sitenav_service_runtime sitenav_proto)
