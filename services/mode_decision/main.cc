// sitenav-trigger: the trigger and mode decision service binary.
#include "common/client.h"
#include "common/config.h"
#include "common/log.h"
#include "common/service_runtime.h"
#include "services/mode_decision/trigger_service.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("trigger", argc, argv);
  // Verdicts come from the VLM proxy (--vlm_addr); the channel connects on first use, and an unreachable
  // proxy makes decisions fall back to AIR rather than failing the calls.
  auto vlm = sitenav::NewChannel(sitenav::PeerAddress("vlm"));
  if (!vlm.ok()) {
    sitenav::log::Error("bad VLM proxy address", {{"vlm_addr", sitenav::PeerAddress("vlm")},
                                                 {"error", std::string(vlm.status().message())}});
    return 1;
  }
  sitenav::trigger::TriggerServiceImpl service(sitenav::trigger::TriggerServiceOptions::FromFlags(),
                                               std::make_unique<sitenav::trigger::VlmTraversabilityJudge>(*vlm),
                                               &runtime.metrics());
  runtime.AddService(&service);
  return runtime.Run();
}
