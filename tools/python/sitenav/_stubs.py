"""Generates the Python stubs of proto/ (and grpc.health.v1) into a build folder.

The stubs are not committed: they are made from the protos with Debian's protoc and grpc_python_plugin
(packages protobuf-compiler, protobuf-compiler-grpc, the same versions as python3-protobuf and
python3-grpcio), or with grpc_tools.protoc where that is what the machine has. They land in
GEN_DIR/sitenav/v1/*_pb2{,_grpc}.py and GEN_DIR/sitenav/grpc_health/v1/health_pb2{,_grpc}.py, and the
package `sitenav` adds GEN_DIR/sitenav to its search path, so `from sitenav.v1 import bim_pb2` works.

grpc.health.v1 is generated under sitenav/grpc_health (as grpcio-health-checking does under grpc_health)
because a top-level `grpc/` folder would shadow grpcio itself.

    python3 -m sitenav._stubs [GEN_DIR]      # generate now (otherwise `import sitenav` does it)
"""

import os
import shutil
import subprocess
import sys
import tempfile

REPO_ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
PROTO_DIR = os.path.join(REPO_ROOT, "proto")
HEALTH_PROTO_CANDIDATES = ("/usr/share/grpc-proto/grpc/health/v1/health.proto",)
STAMP = ".sitenav-stubs-stamp"


def default_gen_dir():
    """$SITENAV_PY_GEN_DIR, else build/python_gen of this checkout."""
    return os.environ.get("SITENAV_PY_GEN_DIR") or os.path.join(REPO_ROOT, "build", "python_gen")


def _protos():
    found = []
    for folder, _, files in os.walk(os.path.join(PROTO_DIR, "sitenav")):
        found.extend(os.path.join(folder, f) for f in files if f.endswith(".proto"))
    return sorted(found)


def _health_proto():
    for path in HEALTH_PROTO_CANDIDATES:
        if os.path.exists(path):
            return path
    raise RuntimeError("grpc/health/v1/health.proto not found: install Debian's grpc-proto package")


def _is_fresh(gen_dir, sources):
    stamp = os.path.join(gen_dir, STAMP)
    if not os.path.exists(stamp):
        return False
    newest = max(os.path.getmtime(p) for p in sources + [__file__])
    return os.path.getmtime(stamp) >= newest


def _protoc_command():
    protoc = shutil.which("protoc")
    plugin = shutil.which("grpc_python_plugin")
    if protoc and plugin:
        return [protoc, "--plugin=protoc-gen-grpc_python=" + plugin]
    try:
        import grpc_tools  # noqa: F401  (python3-grpc-tools)
    except ImportError:
        raise RuntimeError("no protoc + grpc_python_plugin (Debian: protobuf-compiler protobuf-compiler-grpc) "
                           "and no grpc_tools (python3-grpc-tools)") from None
    return [sys.executable, "-m", "grpc_tools.protoc"]


def generate(gen_dir=None, force=False):
    """Generates the stubs into gen_dir unless they are newer than every proto; returns gen_dir."""
    gen_dir = os.path.abspath(gen_dir or default_gen_dir())
    health = _health_proto()
    sources = _protos() + [health]
    if not force and _is_fresh(gen_dir, sources):
        return gen_dir
    os.makedirs(os.path.dirname(gen_dir), exist_ok=True)
    work = tempfile.mkdtemp(prefix=".stubs-", dir=os.path.dirname(gen_dir))
    try:
        include = os.path.join(work, "include")
        out = os.path.join(work, "out")
        os.makedirs(os.path.join(include, "sitenav", "grpc_health", "v1"))
        os.makedirs(out)
        shutil.copy(health, os.path.join(include, "sitenav", "grpc_health", "v1", "health.proto"))
        relative = [os.path.relpath(p, PROTO_DIR) for p in _protos()] + ["sitenav/grpc_health/v1/health.proto"]
        command = _protoc_command() + ["-I", PROTO_DIR, "-I", include, "--python_out=" + out,
                                       "--grpc_python_out=" + out] + relative
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError("stub generation failed: %s\n%s" % (" ".join(command), result.stderr))
        with open(os.path.join(out, STAMP), "w") as stamp:
            stamp.write("generated from %s\n" % PROTO_DIR)
        # Replace the folder as a whole, so a reader never sees half a set of stubs.
        old = None
        if os.path.exists(gen_dir):
            old = gen_dir + ".old-%d" % os.getpid()
            os.rename(gen_dir, old)
        os.rename(out, gen_dir)
        if old:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return gen_dir


if __name__ == "__main__":
    print(generate(sys.argv[1] if len(sys.argv) > 1 else None, force=True))
