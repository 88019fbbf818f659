// The seven SiteNav services: names, binaries, gRPC service names and default ports.
//
// The one table every part of SiteNav reads (the shared runtime for defaults, the `sitenav` client for
// `health`, the native stack launcher through `sitenav services`), so ports are written down once.
//
//   const ServiceSpec* spec = FindService("bim");  // spec->grpc_port == 50051
#ifndef SITENAV_COMMON_SERVICES_H_
#define SITENAV_COMMON_SERVICES_H_

#include <array>
#include <string_view>

namespace sitenav {

struct ServiceSpec {
  // Short name used in flags, environment variables and logs: "bim" -> --bim_addr, SITENAV_BIM_ADDR.
  const char* name;
  // Executable in build/bin.
  const char* binary;
  // Full name of the gRPC service the binary exists for (it also serves Diagnostics, health, reflection).
  const char* grpc_service;
  // Default gRPC port.
  int grpc_port;
  // Default port of the Prometheus /metrics endpoint.
  int metrics_port;
};

inline constexpr std::array<ServiceSpec, 7> kServices = {{
    {"orchestrator", "sitenav-orchestrator", "sitenav.v1.OrchestratorService", 50050, 9100},
    {"bim", "sitenav-bim", "sitenav.v1.BimService", 50051, 9101},
    {"planner", "sitenav-planner", "sitenav.v1.PlannerService", 50052, 9102},
    {"mapping", "sitenav-mapping", "sitenav.v1.MappingService", 50053, 9103},
    {"vlm", "sitenav-vlm", "sitenav.v1.VlmService", 50054, 9104},
    {"trigger", "sitenav-trigger", "sitenav.v1.TriggerService", 50055, 9105},
    {"sim", "sitenav-sim", "sitenav.v1.SimService", 50056, 9106},
}};

// The diagnostics service every binary serves beside its own (proto/sitenav/v1/diagnostics.proto).
inline constexpr const char* kDiagnosticsService = "sitenav.v1.Diagnostics";

// The spec named `name`, or nullptr.
inline const ServiceSpec* FindService(std::string_view name) {
  for (const ServiceSpec& spec : kServices) {
    if (name == spec.name) return &spec;
  }
  return nullptr;
}

}  // namespace sitenav

#endif  // SITENAV_COMMON_SERVICES_H_
