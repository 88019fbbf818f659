"""The SiteNav stack from Python: one channel per service, a deadline on every call.

A Stack is not thread-safe to construct or close; its channels and stubs may be shared by threads once
made (grpcio channels are thread-safe). Addresses come from the constructor, else SITENAV_<SERVICE>_ADDR
(what `tools/stack env` prints), else 127.0.0.1 and the default port.
"""

import collections
import hashlib
import os
import time

import grpc

from sitenav.grpc_health.v1 import health_pb2, health_pb2_grpc
from sitenav.v1 import (bim_pb2, bim_pb2_grpc, diagnostics_pb2, diagnostics_pb2_grpc, mapping_pb2_grpc,
                        orchestrator_pb2, orchestrator_pb2_grpc, planner_pb2_grpc, sim_pb2_grpc, trigger_pb2_grpc,
                        types_pb2, vlm_pb2_grpc)

ServiceSpec = collections.namedtuple("ServiceSpec", "name binary grpc_port metrics_port grpc_service stub")

# The seven services as common/services.h lists them (a test checks this table against `sitenav services`).
SERVICES = collections.OrderedDict((s.name, s) for s in (
    ServiceSpec("orchestrator", "sitenav-orchestrator", 50050, 9100, "sitenav.v1.OrchestratorService",
                orchestrator_pb2_grpc.OrchestratorServiceStub),
    ServiceSpec("bim", "sitenav-bim", 50051, 9101, "sitenav.v1.BimService", bim_pb2_grpc.BimServiceStub),
    ServiceSpec("planner", "sitenav-planner", 50052, 9102, "sitenav.v1.PlannerService",
                planner_pb2_grpc.PlannerServiceStub),
    ServiceSpec("mapping", "sitenav-mapping", 50053, 9103, "sitenav.v1.MappingService",
                mapping_pb2_grpc.MappingServiceStub),
    ServiceSpec("vlm", "sitenav-vlm", 50054, 9104, "sitenav.v1.VlmService", vlm_pb2_grpc.VlmServiceStub),
    ServiceSpec("trigger", "sitenav-trigger", 50055, 9105, "sitenav.v1.TriggerService",
                trigger_pb2_grpc.TriggerServiceStub),
    ServiceSpec("sim", "sitenav-sim", 50056, 9106, "sitenav.v1.SimService", sim_pb2_grpc.SimServiceStub),
))

# The servers' receive limit (--max_message_mb, 64 by default).
MAX_MESSAGE_BYTES = 64 * 1024 * 1024
# Upload chunk size (the contract allows at most 4 MiB per IfcChunk).
UPLOAD_CHUNK_BYTES = 1024 * 1024

_HEALTH_NAMES = {v: k for k, v in health_pb2.HealthCheckResponse.ServingStatus.items()}
_FINAL_STATES = (orchestrator_pb2.EPISODE_STATE_COMPLETED, orchestrator_pb2.EPISODE_STATE_FAILED,
                 orchestrator_pb2.EPISODE_STATE_CANCELLED)


class StackError(Exception):
    """A call failed; `code` is the grpc.StatusCode (or None), the message says which service and call."""

    def __init__(self, message, code=None):
        super().__init__(message)
        self.code = code


def default_address(name):
    """SITENAV_<NAME>_ADDR, else 127.0.0.1:<default port>."""
    return os.environ.get("SITENAV_%s_ADDR" % name.upper()) or "127.0.0.1:%d" % SERVICES[name].grpc_port


class Stack:
    """Clients of the seven services.

    addresses: {name: "host:port"} overriding the defaults for some or all services.
    timeout_s: default deadline of unary calls (streams take their own).
    """

    def __init__(self, addresses=None, timeout_s=10.0):
        unknown = set(addresses or {}) - set(SERVICES)
        if unknown:
            raise ValueError("unknown services %s; known: %s" % (sorted(unknown), ", ".join(SERVICES)))
        self.addresses = {name: (addresses or {}).get(name) or default_address(name) for name in SERVICES}
        self.timeout_s = timeout_s
        self._channels = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        for channel in self._channels.values():
            channel.close()
        self._channels.clear()

    def channel(self, name):
        if name not in SERVICES:
            raise ValueError("unknown service %r; known: %s" % (name, ", ".join(SERVICES)))
        if name not in self._channels:
            self._channels[name] = grpc.insecure_channel(self.addresses[name], options=[
                ("grpc.max_receive_message_length", MAX_MESSAGE_BYTES),
                ("grpc.max_send_message_length", MAX_MESSAGE_BYTES),
            ])
        return self._channels[name]

    def stub(self, name):
        """The service's own stub, e.g. stack.stub("bim").ListBuildings(request, timeout=5)."""
        return SERVICES[name].stub(self.channel(name))

    def diagnostics(self, name):
        return diagnostics_pb2_grpc.DiagnosticsStub(self.channel(name))

    def _call(self, name, method, request, timeout_s=None, **kwargs):
        try:
            return method(request, timeout=timeout_s or self.timeout_s, **kwargs)
        except grpc.RpcError as error:
            raise StackError("%s (%s): %s: %s" % (name, self.addresses[name], error.code().name, error.details()),
                             error.code()) from None

    # --- health and diagnostics -----------------------------------------------------------------------

    def health(self, names=None, timeout_s=2.0, wait_for_ready=False):
        """{name: "SERVING" | "NOT_SERVING" | "UNKNOWN" | "UNREACHABLE (<code>)"} for the named services."""
        result = {}
        for name in names or SERVICES:
            stub = health_pb2_grpc.HealthStub(self.channel(name))
            try:
                response = stub.Check(health_pb2.HealthCheckRequest(), timeout=timeout_s,
                                      wait_for_ready=wait_for_ready)
                result[name] = _HEALTH_NAMES[response.status]
            except grpc.RpcError as error:
                result[name] = "UNREACHABLE (%s)" % error.code().name
        return result

    def wait_until_serving(self, names=None, timeout_s=15.0):
        """Polls health until every named service is SERVING; raises StackError with the states otherwise."""
        deadline = time.monotonic() + timeout_s
        while True:
            states = self.health(names, timeout_s=max(0.2, min(2.0, deadline - time.monotonic())),
                                 wait_for_ready=True)
            if all(state == "SERVING" for state in states.values()):
                return states
            if time.monotonic() >= deadline:
                raise StackError("not SERVING after %.0f s: %s" % (timeout_s, states))
            time.sleep(0.1)

    def server_info(self, name, timeout_s=None):
        return self._call(name, self.diagnostics(name).GetServerInfo, diagnostics_pb2.GetServerInfoRequest(),
                          timeout_s)

    def ping(self, name, payload=b"", timeout_s=None):
        """Round-trip time of one Diagnostics.Ping, in seconds."""
        start = time.monotonic()
        response = self._call(name, self.diagnostics(name).Ping, diagnostics_pb2.PingRequest(payload=payload),
                              timeout_s)
        if response.payload != payload:
            raise StackError("%s: Ping echoed a different payload" % name)
        return time.monotonic() - start

    # --- buildings ------------------------------------------------------------------------------------

    def upload_ifc(self, path, display_name="", timeout_s=120.0):
        """Streams an IFC file to BimService.UploadIfc; returns the IngestResult (keyed by content hash,
        so uploading the same file again is cheap and returns already_existed)."""
        with open(path, "rb") as f:
            data = f.read()
        header = bim_pb2.UploadIfcHeader(
            file=types_pb2.FileInfo(file_name=os.path.basename(path), size_bytes=len(data),
                                    sha256_hex=hashlib.sha256(data).hexdigest()),
            options=bim_pb2.IngestOptions(display_name=display_name))

        def chunks():
            yield bim_pb2.IfcChunk(header=header, data=data[:UPLOAD_CHUNK_BYTES])
            for offset in range(UPLOAD_CHUNK_BYTES, len(data), UPLOAD_CHUNK_BYTES):
                yield bim_pb2.IfcChunk(data=data[offset:offset + UPLOAD_CHUNK_BYTES])

        return self._call("bim", self.stub("bim").UploadIfc, chunks(), timeout_s).result

    # --- episodes -------------------------------------------------------------------------------------

    def create_episode(self, spec, agent, options=None, episode_id="", timeout_s=None):
        """OrchestratorService.CreateEpisode; returns the queued Episode."""
        request = orchestrator_pb2.CreateEpisodeRequest(episode_id=episode_id, spec=spec, agent=agent,
                                                        options=options or orchestrator_pb2.RunOptions())
        return self._call("orchestrator", self.stub("orchestrator").CreateEpisode, request, timeout_s).episode

    def watch_episode(self, episode_id, after_sequence=0, skip_steps=False, timeout_s=600.0):
        """Yields the episode's EpisodeEvents (past ones replayed) until it ends or timeout_s passes."""
        request = orchestrator_pb2.WatchEpisodeRequest(episode_id=episode_id, after_sequence=after_sequence,
                                                       skip_steps=skip_steps)
        stream = self.stub("orchestrator").WatchEpisode(request, timeout=timeout_s)
        try:
            for response in stream:
                yield response.event
        except grpc.RpcError as error:
            raise StackError("orchestrator: WatchEpisode %s: %s: %s" % (episode_id, error.code().name,
                                                                       error.details()), error.code()) from None
        finally:
            stream.cancel()

    def get_episode(self, episode_id, timeout_s=None):
        request = orchestrator_pb2.GetEpisodeRequest(episode_id=episode_id)
        return self._call("orchestrator", self.stub("orchestrator").GetEpisode, request, timeout_s).episode

    def run_episode(self, spec, agent, options=None, episode_id="", skip_steps=False, timeout_s=600.0):
        """Creates an episode and yields its events until it ends; the last one is `finished` when it ran
        to its end. Call get_episode(event.episode_id) afterwards for the record with its result."""
        episode = self.create_episode(spec, agent, options, episode_id)
        yield from self.watch_episode(episode.episode_id, skip_steps=skip_steps, timeout_s=timeout_s)

    def run_inspection(self, building_id, start_code, target_code, agent_kind=types_pb2.AGENT_KIND_EXPERT,
                       robot_profile="quadruped", max_steps=None, **kwargs):
        """An inspection-route episode ("inspect <target> starting from <start>", seed 000); see run_episode."""
        spec = orchestrator_pb2.EpisodeSpec(
            task=types_pb2.TASK_KIND_INSPECTION_ROUTE, building_id=building_id, robot_profile=robot_profile,
            instruction="inspect %s starting from %s" % (target_code, start_code), start_code=start_code,
            target_code=target_code)
        if max_steps is not None:
            spec.max_steps = max_steps
        agent = orchestrator_pb2.AgentSpec(kind=agent_kind)
        return self.run_episode(spec, agent, **kwargs)

    @staticmethod
    def is_final(state):
        return state in _FINAL_STATES

    # --- benchmarks -----------------------------------------------------------------------------------

    def create_benchmark(self, spec, benchmark_id="", timeout_s=None):
        """OrchestratorService.CreateBenchmark; returns the Benchmark (give benchmark_id to make retries safe)."""
        request = orchestrator_pb2.CreateBenchmarkRequest(benchmark_id=benchmark_id, spec=spec)
        return self._call("orchestrator", self.stub("orchestrator").CreateBenchmark, request, timeout_s).benchmark

    def watch_benchmark(self, benchmark_id, min_interval_s=None, timeout_s=3600.0):
        """Yields BenchmarkEvents (progress, finished episodes) until the benchmark ends or timeout_s passes."""
        request = orchestrator_pb2.WatchBenchmarkRequest(benchmark_id=benchmark_id)
        if min_interval_s is not None:
            request.min_interval_s = min_interval_s
        stream = self.stub("orchestrator").WatchBenchmark(request, timeout=timeout_s)
        try:
            for response in stream:
                yield response.event
        except grpc.RpcError as error:
            raise StackError("orchestrator: WatchBenchmark %s: %s: %s" % (benchmark_id, error.code().name,
                                                                         error.details()), error.code()) from None
        finally:
            stream.cancel()

    def benchmark_report(self, benchmark_ids, include_csv=True, include_json=False, include_plots=False,
                         timeout_s=60.0):
        """OrchestratorService.GetBenchmarkReport for one benchmark id or a list of shard ids."""
        if isinstance(benchmark_ids, str):
            benchmark_ids = [benchmark_ids]
        request = orchestrator_pb2.GetBenchmarkReportRequest(benchmark_ids=benchmark_ids, include_csv=include_csv,
                                                             include_json=include_json,
                                                             include_plots=include_plots)
        return self._call("orchestrator", self.stub("orchestrator").GetBenchmarkReport, request, timeout_s)
