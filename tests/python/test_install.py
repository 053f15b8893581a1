"""The suite runs against the package pip installed into the test venv."""
import sys
from pathlib import Path

import depth_client


def test_the_package_comes_from_the_venv_with_generated_modules():
    location = Path(depth_client.__file__).resolve()
    assert Path(sys.prefix).resolve() in location.parents, location
    assert sys.prefix != sys.base_prefix  # A venv...
    import numpy  # ...that sees Debian's packages.
    assert numpy.__file__.startswith("/usr/lib/python3")
    generated = location.parent / "_proto" / "depth" / "v1"
    assert (generated / "depth_service_pb2.py").is_file()
    assert (generated / "depth_service_pb2_grpc.py").is_file()
    assert depth_client.proto.DESCRIPTOR.services_by_name["DepthService"].methods_by_name[
        "StreamStereo"].client_streaming
