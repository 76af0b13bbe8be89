"""Builds the wheel with the service's stubs generated from proto/ at build time.

The stubs come from Debian's protoc (messages, with .pyi type stubs) and
grpc_python_plugin (the service), into opportune_client/_generated, their imports
rewritten to live inside this package (a top-level `google` or `opportune` package
would collide with other distributions). The wire's google.rpc.Status, BadRequest and
ErrorInfo are generated from a copy renamed to opportune.v1.rpc (file
opportune/v1/rpc_status.proto): protobuf's default descriptor pool refuses a second
file named google/rpc/status.proto or a second google.rpc.Status, so under their own
names they would break the import of googleapis-common-protos (grpcio-status, every
Google Cloud library) in the same process, or it ours. Message names never travel on
the wire; the two type URLs inside Any details are matched by name (errors.py).
The running example's files (examples/) are
copied into opportune_client/data, so that tests, examples and users can start from
them without the source tree.
"""

import os
import re
import shutil
import subprocess
import tempfile

from setuptools import setup

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
PROTOS = ["opportune/v1/opportune.proto", "opportune/v1/rpc_status.proto"]
EXAMPLES = ["cleaning-robot.grid", "cleaning-robot.json", "po1.pref", "po2.pref"]
IMPORT = re.compile(r"^(from|import) (opportune\.v1)\b", re.M)
STATUS_TYPE = re.compile(r"\bgoogle\.rpc\.Status(?= \w+ = \d+;)")


def renamed_protos(root: str) -> None:
    """proto/'s two files under `root`, google.rpc renamed to opportune.v1.rpc."""
    os.makedirs(os.path.join(root, "opportune", "v1"))
    with open(os.path.join(ROOT, "proto", "google", "rpc", "status.proto")) as f:
        status = f.read()
    if "package google.rpc;" not in status:
        raise SystemExit("proto/google/rpc/status.proto: no `package google.rpc;`")
    with open(os.path.join(root, "opportune", "v1", "rpc_status.proto"), "w") as f:
        f.write(status.replace("package google.rpc;", "package opportune.v1.rpc;"))
    with open(os.path.join(ROOT, "proto", "opportune", "v1", "opportune.proto")) as f:
        service = f.read()
    service, imports = re.subn(r'^import "google/rpc/status\.proto";',
                               'import "opportune/v1/rpc_status.proto";', service,
                               flags=re.M)
    service, uses = STATUS_TYPE.subn("opportune.v1.rpc.Status", service)
    if imports != 1 or uses == 0 or re.search(r"\bgoogle\.rpc\.\w+ \w+ = ", service):
        raise SystemExit("opportune.proto: its uses of google.rpc are not the expected "
                         "ones; update renamed_protos in setup.py")
    with open(os.path.join(root, "opportune", "v1", "opportune.proto"), "w") as f:
        f.write(service)


def generate(package_dir: str) -> None:
    out = os.path.join(package_dir, "_generated")
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    plugin = shutil.which("grpc_python_plugin")
    if plugin is None or shutil.which("protoc") is None:
        raise SystemExit("protoc and grpc_python_plugin are needed "
                         "(Debian: protobuf-compiler, protobuf-compiler-grpc)")
    with tempfile.TemporaryDirectory() as protos:
        renamed_protos(protos)
        subprocess.run(["protoc", f"--proto_path={protos}", f"--python_out={out}",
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
