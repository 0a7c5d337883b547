"""Build hook of the singulate client: generates `singulate_client/singulate_pb2.py` from
proto/singulate.proto with protoc (Debian's protobuf-compiler; `grpc_tools.protoc` if no
protoc is on PATH) into the build directory, and ships the .proto beside it. The generated
module is never committed (.gitignore).

The .proto is taken from $SINGULATE_PROTO, else ../../proto/singulate.proto (this directory
inside the repository), else singulate_client/singulate.proto (an sdist).

`python3 setup.py --source-digest` prints the digest of the sources (the .proto and this
package) that the build records in singulate_client/_build_info.py: scripts/setup-debian.sh
reinstalls the package when the installed one's differs."""
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
GENERATED = ("singulate_pb2.py", "_build_info.py")


def find_proto():
    for p in (os.environ.get("SINGULATE_PROTO"), HERE.parent.parent / "proto" / "singulate.proto",
              HERE / "singulate_client" / "singulate.proto"):
        if p and Path(p).is_file():
            return Path(p)
    sys.exit("singulate-client: proto/singulate.proto not found (build from the repository's "
             "clients/python, or set SINGULATE_PROTO)")


def source_digest(proto):
    """sha256 over the .proto and the package's own sources (name and bytes of each)."""
    files = [("singulate.proto", proto), ("pyproject.toml", HERE / "pyproject.toml"), ("setup.py", HERE / "setup.py")]
    files += [(f"singulate_client/{p.name}", p) for p in sorted((HERE / "singulate_client").glob("*.py"))
              if p.name not in GENERATED]
    h = hashlib.sha256()
    for name, path in files:
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


if __name__ == "__main__" and sys.argv[1:] == ["--source-digest"]:
    print(source_digest(find_proto()))
    sys.exit(0)

from setuptools import setup  # noqa: E402 (not needed for --source-digest)
from setuptools.command.build_py import build_py  # noqa: E402


def protoc(proto, out):
    """Runs protoc --python_out on `proto` into `out`; returns protoc's version line."""
    args = [f"-I{proto.parent}", f"--python_out={out}", str(proto)]
    exe = shutil.which("protoc")
    if exe:
        subprocess.run([exe, *args], check=True)
        return subprocess.run([exe, "--version"], check=True, capture_output=True, text=True).stdout.strip()
    try:
        from grpc_tools import protoc as gt
    except ImportError:
        sys.exit("singulate-client: no protoc on PATH (Debian: apt-get install protobuf-compiler; "
                 "scripts/setup-debian.sh installs it)")
    if gt.main(["protoc", *args]) != 0:
        sys.exit("singulate-client: grpc_tools.protoc failed")
    return "grpc_tools.protoc"


class BuildWithProto(build_py):
    def run(self):
        super().run()
        proto = find_proto()
        pkg = Path(self.build_lib) / "singulate_client"
        pkg.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            shutil.copyfile(proto, Path(tmp) / "singulate.proto")
            version = protoc(Path(tmp) / "singulate.proto", pkg)
        shutil.copyfile(proto, pkg / "singulate.proto")
        digest = hashlib.sha256(proto.read_bytes()).hexdigest()
        (pkg / "_build_info.py").write_text(
            '"""Written by setup.py at build time."""\n'
            f"PROTO_SHA256 = {digest!r}\nSOURCE_SHA256 = {source_digest(proto)!r}\nPROTOC = {version!r}\n")


setup(cmdclass={"build_py": BuildWithProto})
