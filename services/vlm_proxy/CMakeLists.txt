include(vlm.cmake)
# sitenav-vlm: the VLM proxy service.
sitenav_executable(sitenav-vlm SOURCES main.cc DEPS sitenav_service_runtime sitenav_proto)
