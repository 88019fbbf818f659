// sitenav-sim: the simulator service binary.
#include "common/client.h"
#include "common/config.h"
#include "common/service_runtime.h"
#include "sim/sim_service.h"
#include "sim/world_library.h"

int main(int argc, char** argv) {
  sitenav::ServiceRuntime runtime("sim", argc, argv);
  // Building worlds come from the BIM service (--bim_addr); the channel connects on first use. Calls fail
  // fast (after the channel's retries) when it is down: a session create answers UNAVAILABLE at once
  // instead of holding the caller for the download deadline.
  sitenav::ChannelOptions bim_options;
  bim_options.wait_for_ready = false;
  auto bim = sitenav::NewChannel(sitenav::PeerAddress("bim"), bim_options);
  sitenav::sim::SimServiceImpl service(sitenav::sim::SimServiceOptions::FromFlags(),
                                       bim.ok() ? std::make_unique<sitenav::sim::BimWorldFetcher>(*bim) : nullptr);
  runtime.AddService(&service);
  return runtime.Run();
}
