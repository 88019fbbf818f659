# sitenav-planner: the route planner service.
sitenav_executable(sitenav-planner SOURCES main.cc DEPS sitenav_service_runtime sitenav_proto)
