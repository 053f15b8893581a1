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


def test_the_version_is_cmakes_project_version():
    import os
    import re
    cmake = Path(os.environ.get("DEPTH_SOURCE_DIR", Path(__file__).resolve().parents[2]))
    text = (cmake / "CMakeLists.txt").read_text()
    assert depth_client.__version__ == re.search(r"project\([^)]*VERSION\s+([0-9.]+)", text).group(1)


def test_aio_is_reachable_after_importing_the_package():
    import subprocess
    code = "import depth_client; print(depth_client.aio.DepthClient.__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "DepthClient"
