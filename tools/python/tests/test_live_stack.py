"""The Python client against a live native stack (tools/stack up on ports offset by 12000, own run folder).

Run: /usr/bin/python3 -m unittest discover -s tools/python/tests -v
Environment: SITENAV_BIN_DIR (default build/bin), SITENAV_PY_GEN_DIR (where the stubs are generated).
The offset puts the gRPC ports (62050-62056) above Linux's ephemeral range and the metrics ports
(21100-21106) below it, apart from stack_test's (11000) and run_cli_test's (13000) and the contract suite test's (15000).
"""

import os
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import sitenav  # noqa: E402
from sitenav.v1 import orchestrator_pb2, types_pb2  # noqa: E402

import grpc  # noqa: E402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
BIN = os.environ.get("SITENAV_BIN_DIR") or os.path.join(ROOT, "build", "bin")
SAMPLE = os.path.join(ROOT, "sim", "scenes", "sample_building.ifc")
OFFSET = 12000
EPISODE_TIMEOUT_S = 45


class LiveStackTest(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        cls.run_dir = tempfile.mkdtemp(prefix="sitenav-python-test-")
        cls.env = dict(os.environ, SITENAV_BIN_DIR=BIN, SITENAV_RUN_DIR=cls.run_dir,
                       SITENAV_STACK_PORT_OFFSET=str(OFFSET), SITENAV_STACK_WAIT_S="30")
        up = subprocess.run([os.path.join(ROOT, "tools", "stack"), "up"], env=cls.env, capture_output=True,
                            text=True, timeout=90)
        if up.returncode != 0:
            cls.tearDownClass()
            raise RuntimeError("tools/stack up failed:\n%s%s" % (up.stdout, up.stderr))
        addresses = {name: "127.0.0.1:%d" % (spec.grpc_port + OFFSET) for name, spec in sitenav.SERVICES.items()}
        cls.stack = sitenav.Stack(addresses, timeout_s=20)

    @classmethod
    def tearDownClass(cls):
        if getattr(cls, "stack", None):
            cls.stack.close()
        subprocess.run([os.path.join(ROOT, "tools", "stack"), "down"], env=cls.env, capture_output=True,
                       timeout=60)
        shutil.rmtree(cls.run_dir, ignore_errors=True)

    def test_services_table_matches_common_services_h(self):
        listed = subprocess.run([os.path.join(BIN, "sitenav"), "services"], capture_output=True, text=True,
                                check=True).stdout.split("\n")
        rows = [line.split() for line in listed if line.strip()]
        self.assertEqual([(s.name, s.binary, str(s.grpc_port), str(s.metrics_port), s.grpc_service)
                          for s in sitenav.SERVICES.values()], [tuple(r) for r in rows])

    def test_all_seven_serving(self):
        states = self.stack.wait_until_serving(timeout_s=15)
        self.assertEqual(sorted(states), sorted(sitenav.SERVICES))
        self.assertEqual(set(states.values()), {"SERVING"})

    def test_diagnostics_of_every_service(self):
        for name, spec in sitenav.SERVICES.items():
            info = self.stack.server_info(name)
            self.assertEqual(info.service, name)
            self.assertIn(spec.grpc_service, info.grpc_services)
            self.assertTrue(info.ready)
            self.assertEqual(info.config["grpc_port"], str(spec.grpc_port + OFFSET))
            self.assertLess(self.stack.ping(name, b"python"), 5.0)

    def test_errors_carry_the_status_code(self):
        with self.assertRaises(sitenav.StackError) as raised:
            self.stack.get_episode("no-such-episode")
        self.assertIn(raised.exception.code, (grpc.StatusCode.NOT_FOUND, grpc.StatusCode.UNIMPLEMENTED,
                                              grpc.StatusCode.INVALID_ARGUMENT))

    def test_upload_sample_building(self):
        result = self.stack.upload_ifc(SAMPLE)
        building = result.building
        self.assertEqual(len(building.building_id), 64)
        self.assertGreaterEqual(building.stats.storey_count, 2)
        self.assertGreater(building.stats.room_count, 0)
        self.assertGreater(building.stats.door_count, 0)
        again = self.stack.upload_ifc(SAMPLE)
        self.assertTrue(again.already_existed)
        self.assertEqual(again.building.building_id, building.building_id)

    def test_inspection_episode_with_the_expert(self):
        building_id = self.stack.upload_ifc(SAMPLE).building.building_id
        events = self.stack.run_inspection(building_id, "H105", "H205", agent_kind=types_pb2.AGENT_KIND_EXPERT,
                                           skip_steps=True, timeout_s=EPISODE_TIMEOUT_S)
        kinds = []
        try:
            for event in events:
                kinds.append(event.WhichOneof("event"))
                episode_id = event.episode_id
        except sitenav.StackError as error:
            if error.code == grpc.StatusCode.UNIMPLEMENTED:
                self.skipTest("the orchestrator does not implement CreateEpisode/WatchEpisode yet "
                              "(UNIMPLEMENTED): %s" % error)
            raise
        self.assertIn("finished", kinds, "the episode's events ended without a result: %s" % kinds)
        episode = self.stack.get_episode(episode_id)
        self.assertEqual(episode.state, orchestrator_pb2.EPISODE_STATE_COMPLETED,
                         "episode %s: %s" % (episode_id, episode.result.error))
        metrics = episode.result.metrics
        self.assertTrue(metrics.success, "expert did not reach H205: %s" % metrics)
        self.assertGreater(metrics.path_length_m, 0)
        self.assertGreater(metrics.spl, 0)

    def test_benchmark_report_of_an_unknown_benchmark_is_not_found(self):
        try:
            self.stack.benchmark_report("no-such-benchmark")
        except sitenav.StackError as error:
            if error.code == grpc.StatusCode.UNIMPLEMENTED:
                self.skipTest("the orchestrator does not implement GetBenchmarkReport yet (UNIMPLEMENTED)")
            self.assertEqual(error.code, grpc.StatusCode.NOT_FOUND, str(error))
        else:
            self.fail("a report of an unknown benchmark was returned")


if __name__ == "__main__":
    unittest.main(verbosity=2)
