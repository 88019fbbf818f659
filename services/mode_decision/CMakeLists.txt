# sitenav-trigger: the trigger and mode decision service.
sitenav_executable(sitenav-trigger SOURCES main.cc DEPS sitenav_service_runtime sitenav_proto)
