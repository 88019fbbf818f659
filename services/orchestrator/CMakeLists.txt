# sitenav-orchestrator: the orchestrator service.
sitenav_executable(sitenav-orchestrator SOURCES main.cc DEPS sitenav_service_runtime sitenav_proto)
