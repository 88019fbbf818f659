"""SiteNav's Python client: generated stubs for every contract plus a small API over them.

Needs Debian's python3-grpcio and python3-protobuf (use /usr/bin/python3) and the protos' compiler
(protobuf-compiler + protobuf-compiler-grpc, or python3-grpc-tools). Importing the package generates the
stubs into $SITENAV_PY_GEN_DIR (default build/python_gen) when they are missing or older than proto/.

    import sys; sys.path.insert(0, "tools/python")
    import sitenav
    with sitenav.Stack() as stack:                       # SITENAV_<SERVICE>_ADDR, else 127.0.0.1:<port>
        print(stack.health())                            # {"orchestrator": "SERVING", ...}
        building = stack.upload_ifc("sim/scenes/sample_building.ifc").building
        for event in stack.run_inspection(building.building_id, "H105", "R230"):
            print(event.WhichOneof("event"))

Generated modules: `from sitenav.v1 import orchestrator_pb2, orchestrator_pb2_grpc` (and every other file
of proto/sitenav/v1), `from sitenav.grpc_health.v1 import health_pb2, health_pb2_grpc`.
"""

import os as _os

from sitenav import _stubs

GEN_DIR = _stubs.generate()
# The generated sitenav/v1 and sitenav/grpc_health folders become subpackages of this package.
__path__.append(_os.path.join(GEN_DIR, "sitenav"))  # noqa: F821 (package __path__)

from sitenav.client import SERVICES, ServiceSpec, Stack, StackError  # noqa: E402

__all__ = ["GEN_DIR", "SERVICES", "ServiceSpec", "Stack", "StackError"]
