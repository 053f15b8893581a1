"""Build hook: generates the gRPC/protobuf modules from the repository's proto/.

Nothing generated is kept in the source tree: `build_py` runs protoc (Debian's
protobuf-compiler) with grpc_python_plugin (protobuf-compiler-grpc) into the
build directory, under depth_client/_proto, so the generated imports name that
package and never shadow grpcio's own `grpc` package.
"""
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.sdist import sdist

HERE = Path(__file__).resolve().parent
PROTOS = ("depth/v1/depth_service.proto", "grpc/health/v1/health.proto")
GENERATED_PACKAGE = Path("depth_client") / "_proto"


def proto_root() -> Path:
    """The repository's proto/ (two levels up), or the copy an sdist carries."""
    override = os.environ.get("DEPTH_PROTO_DIR")
    candidates = [Path(override)] if override else [HERE.parent.parent / "proto", HERE / "proto"]
    for root in candidates:
        if all((root / p).is_file() for p in PROTOS):
            return root
    raise RuntimeError(
        "depth_client: cannot find " + ", ".join(PROTOS) + " under "
        + " or ".join(str(c) for c in candidates))


def tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise RuntimeError(
            f"depth_client: {name} not found (Debian: protobuf-compiler, protobuf-compiler-grpc)")
    return path


def generate(out_dir: Path) -> None:
    # protoc names imports after the proto paths: stage the files under the
    # package's own path so that the generated imports point inside it.
    with tempfile.TemporaryDirectory() as staging:
        staged = []
        for p in PROTOS:
            target = Path(staging) / GENERATED_PACKAGE / p
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(proto_root() / p, target)
            staged.append(str(GENERATED_PACKAGE / p))
        subprocess.run(
            [tool("protoc"), f"--proto_path={staging}", f"--python_out={out_dir}",
             f"--pyi_out={out_dir}", f"--grpc_python_out={out_dir}",
             f"--plugin=protoc-gen-grpc_python={tool('grpc_python_plugin')}", *staged],
            check=True)
    for p in PROTOS:
        package = out_dir / GENERATED_PACKAGE / Path(p).parent
        while package != out_dir / "depth_client":
            (package / "__init__.py").touch()
            package = package.parent


class BuildPyWithProtos(build_py):
    def run(self) -> None:
        super().run()
        generate(Path(self.build_lib))


class SdistWithProtos(sdist):
    """An sdist carries the protos so that it builds outside the repository."""

    def make_release_tree(self, base_dir, files) -> None:
        super().make_release_tree(base_dir, files)
        for p in PROTOS:
            target = Path(base_dir) / "proto" / p
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(proto_root() / p, target)


setup(cmdclass={"build_py": BuildPyWithProtos, "sdist": SdistWithProtos})
