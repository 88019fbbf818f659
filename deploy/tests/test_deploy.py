"""Structural checks of deploy/ and docker-compose.yml against the one table of services (common/services.h).

Kubernetes (deploy/k8s): every Deployment has native gRPC probes on its gRPC port, resources, a non-root
read-only security context and a Service with the same ports; every kustomization lists files that
exist; `kubectl kustomize` renders base and overlay where kubectl is installed. Compose: one image target
per service, `sitenav health` checks on the right port, healthy-peer dependencies, `docker-compose config`
(and `docker compose config`) where installed. Prometheus: scrape targets, promtool check config / rules and
the rule unit tests. Grafana: the dashboard's panels, data source and metric names. The image builder's
CMake configure (deploy/docker/Dockerfile's options: no tests, no benchmarks) into a temporary folder.

Run: /usr/bin/python3 -m unittest discover -s deploy/tests -v   (needs python3-yaml)
"""

import glob
import json
import os
import re
import shutil
import subprocess
import tempfile
import unittest

import yaml

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
K8S = os.path.join(ROOT, "deploy", "k8s")


def read(*parts):
    with open(os.path.join(ROOT, *parts)) as f:
        return f.read()


def load_all(path):
    with open(path) as f:
        return [d for d in yaml.safe_load_all(f) if d]


# name -> (binary, grpc_service, grpc_port, metrics_port), parsed from common/services.h.
SERVICES = {m[0]: (m[1], m[2], int(m[3]), int(m[4])) for m in re.findall(
    r'\{"(\w+)", "([\w-]+)", "([\w.]+)", (\d+), (\d+)\}', read("common", "services.h"))}

# Metrics the dashboard shows before a service exports them (sitenav-sim's frame counter); the test
# prints them.
PENDING_METRICS = {"sitenav_sim_rendered_frames_total"}


class ServicesTableTest(unittest.TestCase):
    def test_seven_services(self):
        self.assertEqual(len(SERVICES), 7, SERVICES)


class KubernetesTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.docs = {}
        for name in SERVICES:
            path = os.path.join(K8S, "base", name + ".yaml")
            cls.docs[name] = {(d["kind"], d["metadata"]["name"]): d for d in load_all(path)}

    def test_every_service_has_a_deployment_with_probes_resources_and_security(self):
        for name, (_, _, grpc_port, metrics_port) in SERVICES.items():
            with self.subTest(service=name):
                deployment = self.docs[name].get(("Deployment", name))
                self.assertIsNotNone(deployment, "no Deployment %s in base/%s.yaml" % (name, name))
                pod = deployment["spec"]["template"]["spec"]
                self.assertEqual(deployment["spec"]["selector"]["matchLabels"],
                                 {"app.kubernetes.io/name": name})
                self.assertTrue(pod["securityContext"]["runAsNonRoot"])
                self.assertNotEqual(pod["securityContext"]["runAsUser"], 0)
                (container,) = pod["containers"]
                self.assertEqual(container["image"].split(":")[0], "sitenav/" + name)
                ports = {p["name"]: p["containerPort"] for p in container["ports"]}
                self.assertEqual(ports, {"grpc": grpc_port, "metrics": metrics_port})
                for probe in ("startupProbe", "readinessProbe", "livenessProbe"):
                    self.assertEqual(container[probe]["grpc"]["port"], grpc_port, probe)
                for kind in ("requests", "limits"):
                    self.assertEqual(set(container["resources"][kind]), {"cpu", "memory"}, kind)
                security = container["securityContext"]
                self.assertTrue(security["readOnlyRootFilesystem"])
                self.assertFalse(security["allowPrivilegeEscalation"])
                self.assertEqual(security["capabilities"]["drop"], ["ALL"])
                mounts = {m["mountPath"] for m in container["volumeMounts"]}
                self.assertLessEqual({"/var/lib/sitenav", "/tmp"}, mounts)
                self.assertIn({"configMapRef": {"name": "sitenav-config"}}, container["envFrom"])

    def test_every_service_has_a_service_with_the_same_ports(self):
        for name, (_, _, grpc_port, metrics_port) in SERVICES.items():
            with self.subTest(service=name):
                service = self.docs[name].get(("Service", name))
                self.assertIsNotNone(service, "no Service %s" % name)
                self.assertEqual(service["spec"]["selector"], {"app.kubernetes.io/name": name})
                ports = {p["name"]: (p["port"], p["targetPort"]) for p in service["spec"]["ports"]}
                self.assertEqual(ports, {"grpc": (grpc_port, "grpc"), "metrics": (metrics_port, "metrics")})

    def test_config_map_names_every_peer_by_its_service(self):
        (config,) = [d for d in load_all(os.path.join(K8S, "base", "config.yaml"))
                     if d["metadata"]["name"] == "sitenav-config"]
        for name, (_, _, grpc_port, _) in SERVICES.items():
            self.assertEqual(config["data"]["SITENAV_%s_ADDR" % name.upper()], "%s:%d" % (name, grpc_port))

    def test_kustomizations_list_existing_files(self):
        paths = glob.glob(os.path.join(K8S, "**", "kustomization.yaml"), recursive=True)
        self.assertGreaterEqual(len(paths), 4)
        for path in paths:
            folder = os.path.dirname(path)
            with self.subTest(kustomization=os.path.relpath(path, ROOT)):
                (k,) = load_all(path)
                listed = list(k.get("resources", [])) + list(k.get("components", []))
                listed += [p["path"] for p in k.get("patches", []) if "path" in p]
                for generator in k.get("configMapGenerator", []):
                    listed += [f.split("=")[-1] for f in generator.get("files", [])]
                self.assertTrue(listed)
                for entry in listed:
                    self.assertTrue(os.path.exists(os.path.join(folder, entry)), "%s lists missing %s" % (path, entry))
                if folder == os.path.join(K8S, "base"):
                    self.assertEqual(sorted(os.path.basename(p) for p in glob.glob(os.path.join(folder, "*.yaml"))
                                            if not p.endswith("kustomization.yaml")), sorted(listed),
                                     "every file of base/ is listed")

    def test_prometheus_component_rules_are_the_compose_rules(self):
        self.assertEqual(read("deploy", "k8s", "components", "prometheus", "sitenav.rules.yml"),
                         read("deploy", "prometheus", "rules", "sitenav.rules.yml"),
                         "copy deploy/prometheus/rules/sitenav.rules.yml to deploy/k8s/components/prometheus/")

    def test_benchmark_job_is_indexed_and_shards_match(self):
        docs = {d["kind"]: d for d in load_all(os.path.join(K8S, "components", "benchmark", "benchmark-job.yaml"))}
        job = docs["Job"]["spec"]
        self.assertEqual(job["completionMode"], "Indexed")
        self.assertEqual(str(job["completions"]), docs["ConfigMap"]["data"]["SITENAV_BENCH_SHARD_COUNT"])
        self.assertLessEqual(job["parallelism"], job["completions"])
        (container,) = job["template"]["spec"]["containers"]
        self.assertTrue(container["securityContext"]["readOnlyRootFilesystem"])
        self.assertTrue(os.path.exists(os.path.join(ROOT, "tools", "python", container["args"][0])))

    def test_kubectl_kustomize_renders(self):
        kubectl = shutil.which("kubectl")
        if not kubectl:
            self.skipTest("kubectl is not installed: kustomize rendering not checked (structure checked above)")
        for folder in ("base", "overlays/example"):
            result = subprocess.run([kubectl, "kustomize", os.path.join(K8S, folder)], capture_output=True,
                                    text=True, timeout=60)
            self.assertEqual(result.returncode, 0, result.stderr)
            docs = [d for d in yaml.safe_load_all(result.stdout) if d]
            deployments = [d for d in docs if d["kind"] == "Deployment" and d["metadata"]["name"] in SERVICES]
            self.assertEqual(len(deployments), 7, folder)
            if folder != "base":
                for d in deployments:
                    annotations = d["spec"]["template"]["metadata"].get("annotations", {})
                    self.assertEqual(annotations.get("prometheus.io/scrape"), "true", d["metadata"]["name"])
                self.assertTrue(all(d["metadata"].get("namespace") == "sitenav" for d in docs))


class ImageBuilderConfigureTest(unittest.TestCase):
    """The image builder's CMake configure (no tests, no benchmarks), here in seconds rather than in a
    docker build: a test registered outside `if(SITENAV_BUILD_TESTS)` fails it."""

    def test_builder_cmake_configure_succeeds(self):
        cmake = shutil.which("cmake")
        if not cmake:
            self.skipTest("cmake is not installed: the builder's configure not checked")
        # The builder stage's configure line: `RUN cmake -S . -B build OPTIONS \`.
        line = re.search(r"^RUN cmake -S \. -B build (.*?)\\?$", read("deploy", "docker", "Dockerfile"), re.M)
        self.assertIsNotNone(line, "no `RUN cmake -S . -B build` line in deploy/docker/Dockerfile")
        options = line.group(1).replace("&&", " ").split()
        for want in ("-DSITENAV_BUILD_TESTS=OFF", "-DSITENAV_BUILD_BENCHMARKS=OFF"):
            self.assertIn(want, options)
        with tempfile.TemporaryDirectory(prefix="sitenav-builder-configure-") as build:
            result = subprocess.run([cmake, "-S", ROOT, "-B", build] + options, capture_output=True, text=True,
                                    timeout=90)
        self.assertEqual(result.returncode, 0, result.stdout[-2000:] + result.stderr[-4000:])


class ComposeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        with open(os.path.join(ROOT, "docker-compose.yml")) as f:
            cls.compose = yaml.safe_load(f)
        cls.dockerfile_targets = set(re.findall(r"^FROM \S+ AS (\S+)", read("deploy", "docker", "Dockerfile"), re.M))

    def test_every_service_is_its_own_image_target_with_a_health_check(self):
        services = self.compose["services"]
        for name, (_, _, grpc_port, metrics_port) in SERVICES.items():
            with self.subTest(service=name):
                s = services[name]
                self.assertEqual(s["build"]["target"], name)
                self.assertIn(name, self.dockerfile_targets)
                self.assertEqual(s["build"]["dockerfile"], "deploy/docker/Dockerfile")
                self.assertIn("BASE_IMAGE", s["build"]["args"])
                self.assertTrue(s["image"].startswith("sitenav/%s:" % name))
                self.assertEqual(s["healthcheck"]["test"],
                                 ["CMD", "sitenav", "health", "--timeout_s=3", name, "127.0.0.1:%d" % grpc_port])
                self.assertIn("127.0.0.1:%d:%d" % (grpc_port, grpc_port), s["ports"])
                self.assertIn("127.0.0.1:%d:%d" % (metrics_port, metrics_port), s["ports"])
                self.assertTrue(s["read_only"])
                self.assertEqual(s["environment"]["SITENAV_LISTEN_HOST"], "0.0.0.0")
                for peer, (_, _, peer_port, _) in SERVICES.items():
                    self.assertEqual(s["environment"]["SITENAV_%s_ADDR" % peer.upper()], "%s:%d" % (peer, peer_port))
                for dependency in s.get("depends_on", {}).values():
                    self.assertEqual(dependency, {"condition": "service_healthy"})
        self.assertEqual(set(services["orchestrator"]["depends_on"]), set(SERVICES) - {"orchestrator"})
        self.assertIn("prometheus", self.dockerfile_targets)

    def test_vlm_settings_default_to_the_baseline(self):
        env = self.compose["services"]["vlm"]["environment"]
        self.assertEqual(env["SITENAV_VLM_BASE_URL"], "${SITENAV_VLM_BASE_URL:-}")
        self.assertEqual(env["SITENAV_VLM_MODEL"], "${SITENAV_VLM_MODEL:-}")
        key_file = self.compose["secrets"]["vlm_api_key"]["file"]
        default = re.match(r"\$\{SITENAV_VLM_API_KEY_FILE:-(.+)\}", key_file).group(1)
        self.assertEqual(os.path.getsize(os.path.join(ROOT, default)), 0)

    def _config(self, command):
        env = dict(os.environ)
        for key in ("SITENAV_VLM_API_KEY_FILE", "SITENAV_BASE_IMAGE"):
            env.pop(key, None)
        return subprocess.run(command + ["-f", os.path.join(ROOT, "docker-compose.yml"), "config", "-q"],
                              capture_output=True, text=True, timeout=60, cwd=ROOT, env=env)

    def test_docker_compose_v1_accepts_the_file(self):
        if not shutil.which("docker-compose"):
            self.skipTest("docker-compose (v1, Debian package docker-compose) is not installed")
        result = self._config(["docker-compose"])
        self.assertEqual(result.returncode, 0, result.stderr)

    def test_docker_compose_v2_accepts_the_file(self):
        docker = shutil.which("docker")
        if not docker or subprocess.run([docker, "compose", "version"], capture_output=True).returncode != 0:
            self.skipTest("`docker compose` (v2 plugin) is not installed (Debian 12 does not package it)")
        result = self._config([docker, "compose"])
        self.assertEqual(result.returncode, 0, result.stderr)


class PrometheusTest(unittest.TestCase):
    def test_scrapes_every_service_metrics_port(self):
        with open(os.path.join(ROOT, "deploy", "prometheus", "prometheus.yml")) as f:
            config = yaml.safe_load(f)
        (job,) = [j for j in config["scrape_configs"] if j["job_name"] == "sitenav"]
        targets = {c["labels"]["service"]: c["targets"] for c in job["static_configs"]}
        self.assertEqual(targets, {n: ["%s:%d" % (n, s[3])] for n, s in SERVICES.items()})

    def test_promtool_accepts_config_rules_and_rule_tests(self):
        promtool = shutil.which("promtool")
        if not promtool:
            self.skipTest("promtool (Debian package prometheus) is not installed")
        prometheus = os.path.join(ROOT, "deploy", "prometheus")
        with tempfile.TemporaryDirectory() as work:
            # The config names the rules where the container mounts them; check it against this tree.
            shutil.copytree(os.path.join(prometheus, "rules"), os.path.join(work, "rules"))
            with open(os.path.join(work, "prometheus.yml"), "w") as f:
                f.write(read("deploy", "prometheus", "prometheus.yml").replace("/etc/prometheus/rules/", "rules/"))
            for command, cwd in ((["check", "config", "prometheus.yml"], work),
                                 (["check", "rules", os.path.join("rules", "sitenav.rules.yml")], prometheus),
                                 (["test", "rules", os.path.join("tests", "sitenav.rules.test.yml")], prometheus)):
                result = subprocess.run([promtool] + command, capture_output=True, text=True, cwd=cwd, timeout=60)
                self.assertEqual(result.returncode, 0, "promtool %s:\n%s%s" % (" ".join(command), result.stdout,
                                                                               result.stderr))
            k8s = os.path.join(work, "k8s.yml")
            with open(k8s, "w") as f:
                f.write(read("deploy", "k8s", "components", "prometheus", "prometheus.yml").replace(
                    "/etc/prometheus/sitenav.rules.yml", os.path.join(prometheus, "rules", "sitenav.rules.yml")))
            result = subprocess.run([promtool, "check", "config", k8s], capture_output=True, text=True, timeout=60)
            self.assertEqual(result.returncode, 0, result.stdout + result.stderr)


class GrafanaTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        with open(os.path.join(ROOT, "deploy", "grafana", "dashboards", "sitenav.json")) as f:
            cls.dashboard = json.load(f)

    def test_panels_the_issue_lists(self):
        titles = " | ".join(p["title"].lower() for p in self.dashboard["panels"])
        for words in ("request rate", "error ratio", "latency quantiles", "episodes running", "episodes finished",
                      "success rate", "vlm call latency", "parse failures", "frames per second"):
            self.assertIn(words, titles)

    def test_data_source_is_the_provisioned_one(self):
        with open(os.path.join(ROOT, "deploy", "grafana", "provisioning", "datasources", "prometheus.yml")) as f:
            uid = yaml.safe_load(f)["datasources"][0]["uid"]
        for panel in self.dashboard["panels"]:
            self.assertEqual(panel["datasource"]["uid"], uid)
            self.assertTrue(panel["targets"], panel["title"])

    def test_metric_names_are_exported_or_known_pending(self):
        exported = set()
        for folder in ("services", "sim", "common"):
            for path in glob.glob(os.path.join(ROOT, folder, "**", "*.cc"), recursive=True):
                with open(path, errors="replace") as f:
                    exported |= set(re.findall(r'"(sitenav_[a-z_]+|grpc_server_[a-z_]+)"', f.read()))
        rules = read("deploy", "prometheus", "rules", "sitenav.rules.yml")
        used = set()
        for panel in self.dashboard["panels"]:
            for target in panel["targets"]:
                used |= set(re.findall(r"\b((?:sitenav|grpc_server)_[a-z_]+|sitenav:[a-z0-9_:]+)", target["expr"]))
        pending = set()
        for name in sorted(used):
            if name.startswith("sitenav:"):
                self.assertIn("record: " + name, rules)
                continue
            base = re.sub(r"_(bucket|count|sum)$", "", name)
            if name in exported or base in exported:
                continue
            self.assertIn(base, PENDING_METRICS, "the dashboard uses %s, which no service exports" % name)
            pending.add(base)
        if pending:
            print("\ndashboard panels waiting for metrics not exported yet: %s" % ", ".join(sorted(pending)))


if __name__ == "__main__":
    unittest.main(verbosity=2)
