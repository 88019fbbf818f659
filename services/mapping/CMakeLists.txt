# sitenav-mapping: the mapping service.
sitenav_executable(sitenav-mapping SOURCES main.cc DEPS sitenav_service_runtime sitenav_proto)
