# sitenav-bim: the BIM ingestion service.
sitenav_executable(sitenav-bim SOURCES main.cc DEPS sitenav_service_runtime sitenav_proto)
