# sitenav-sim: the simulator service.
sitenav_executable(sitenav-sim SOURCES main.cc DEPS sitenav_service_runtime sitenav_proto)
