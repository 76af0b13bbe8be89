"""Fixtures: a real opportune-server on a loopback port, stopped after the test.

The tests run against the installed package (clients/python/tests/package_test.sh
installs the wheel into a fresh virtual environment and runs them from a scratch
directory); the server binary comes from OPPORTUNE_SERVER_BINARY.
"""

import os
import signal
import subprocess
import tempfile
import time

import pytest

from opportune_client import running_example


def read_example(name):
    return running_example(name)


class Server:
    def __init__(self, *args):
        self.dir = tempfile.mkdtemp(prefix="opportune-py-")
        self.port_file = os.path.join(self.dir, "ports")
        self.args = args
        self.log = open(os.path.join(self.dir, "server.log"), "w")
        self.start()

    def start(self, port=0):
        """Starts the server (again, on `port` to keep the address a client knows)."""
        if os.path.exists(self.port_file):
            os.remove(self.port_file)
        self.process = subprocess.Popen(
            [os.environ["OPPORTUNE_SERVER_BINARY"], f"--listen=127.0.0.1:{port}",
             f"--port-file={self.port_file}", "--metrics-listen=off",
             "--drain-linger-seconds=0", *self.args],
            stderr=self.log)
        for _ in range(600):  # bounded: 30 s
            if os.path.exists(self.port_file):
                with open(self.port_file) as f:
                    ports = dict(line.split() for line in f if line.strip())
                self.port = int(ports["grpc"])
                self.target = f"127.0.0.1:{self.port}"
                return
            if self.process.poll() is not None:
                raise RuntimeError(f"the server exited: {self.process.returncode}")
            time.sleep(0.05)
        raise RuntimeError("the server did not listen within 30 s")

    def kill(self):
        self.process.send_signal(signal.SIGKILL)
        self.process.wait(timeout=20)

    def stop(self):
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5)
        self.log.close()


@pytest.fixture
def server():
    s = Server("--store=memory")
    yield s
    s.stop()


@pytest.fixture
def persistent_server():
    s = Server("--store=sqlite:" + os.path.join(tempfile.mkdtemp(), "store.db"))
    yield s
    s.stop()


@pytest.fixture
def secured_server():
    d = tempfile.mkdtemp()
    tokens = os.path.join(d, "tokens")
    with open(tokens, "w") as f:
        f.write("py-token python\n")
    s = Server("--store=memory", f"--tokens={tokens}")
    yield s
    s.stop()
