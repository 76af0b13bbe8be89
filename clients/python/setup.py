"""Builds the wheel with the service's stubs generated from proto/ at build time.

The stubs come from Debian's protoc (messages, with .pyi type stubs) and
grpc_python_plugin (the service), into opportune_client/_generated, their imports
rewritten to live inside this package (a top-level `google` or `opportune` package
would collide with other distributions). The running example's files (examples/) are
copied into opportune_client/data, so that tests, examples and users can start from
them without the source tree.
"""

import os
import re
import shutil
import subprocess

from setuptools import setup

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
PROTOS = ["opportune/v1/opportune.proto", "google/rpc/status.proto"]
EXAMPLES = ["cleaning-robot.grid", "cleaning-robot.json", "po1.pref", "po2.pref"]
IMPORT = re.compile(r"^(from|import) (opportune\.v1|google\.rpc)\b", re.M)


def generate(package_dir: str) -> None:
    out = os.path.join(package_dir, "_generated")
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    plugin = shutil.which("grpc_python_plugin")
    if plugin is None or shutil.which("protoc") is None:
        raise SystemExit("protoc and grpc_python_plugin are needed "
                         "(Debian: protobuf-compiler, protobuf-compiler-grpc)")
    subprocess.run(["protoc", f"--proto_path={ROOT}/proto", f"--python_out={out}",
                    f"--pyi_out={out}", f"--grpc_python_out={out}",
                    f"--plugin=protoc-gen-grpc_python={plugin}", *PROTOS], check=True)
    for directory, _, files in os.walk(out):
        init = os.path.join(directory, "__init__.py")
        if not os.path.exists(init):
            open(init, "w").close()
        for name in files:
            if name.endswith((".py", ".pyi")):
                path = os.path.join(directory, name)
                with open(path) as f:
                    text = f.read()
                with open(path, "w") as f:
                    f.write(IMPORT.sub(r"\1 opportune_client._generated.\2", text))
    data = os.path.join(package_dir, "data")
    os.makedirs(data, exist_ok=True)
    open(os.path.join(data, "__init__.py"), "w").close()
    for name in EXAMPLES:
        shutil.copy(os.path.join(ROOT, "examples", name), os.path.join(data, name))


# Generated before setup() reads the package list (which names the generated
# packages); every build step of a wheel regenerates them from proto/.
generate(os.path.join(HERE, "opportune_client"))
setup()
