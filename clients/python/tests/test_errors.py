"""A server's error always reaches the caller as OpportuneError, whatever it carries:
a message that is not valid UTF-8, a huge message, details that do not decode. A
stand-in server (grpc in this process) sends each of them, to both clients."""

import asyncio
from concurrent import futures

import grpc
import pytest

from opportune_client import AsyncClient, Client, OpportuneError
from opportune_client._generated.opportune.v1 import rpc_status_pb2 as status_pb2
from opportune_client._generated.opportune.v1 import opportune_pb2 as pb
from opportune_client._generated.opportune.v1 import opportune_pb2_grpc as pb_grpc


def varint(n):
    out = b""
    while True:
        byte, n = n & 0x7F, n >> 7
        out += bytes([byte | (0x80 if n else 0)])
        if not n:
            return out


def field(number, payload):  # a length-delimited protobuf field
    return varint(number << 3 | 2) + varint(len(payload)) + payload


def status_bytes(code, message):  # google.rpc.Status with raw message bytes
    return varint(1 << 3) + varint(code) + field(2, message)


def error_info(reason):
    info = status_pb2.ErrorInfo(reason=reason)
    return field(3, field(1, b"type.googleapis.com/google.rpc.ErrorInfo") +
                 field(2, info.SerializeToString()))


CASES = {
    # name: (code, grpc-message, grpc-status-details-bin or None)
    "invalid_utf8_message": (grpc.StatusCode.FAILED_PRECONDITION, "bad bytes",
                             status_bytes(9, b"caf\xc3 \xff\xfe") + error_info("R")),
    "huge_message": (grpc.StatusCode.INVALID_ARGUMENT, "x" * (1 << 20), None),
    "huge_details": (grpc.StatusCode.INVALID_ARGUMENT, "big",
                     status_bytes(3, b"y" * (1 << 20)) + error_info("HUGE")),
    "undecodable_details": (grpc.StatusCode.INTERNAL, "garbage",
                            b"\xff\xff\xff\xff\x0f\x01garbage"),
    "undecodable_detail_entry": (
        grpc.StatusCode.NOT_FOUND, "one bad detail",
        status_bytes(5, b"kept") + field(3, field(1, b"type.googleapis.com/google.rpc.BadRequest") +
                                         field(2, b"\xff\xff\xff")) + error_info("STILL_HERE")),
}


class Hostile(pb_grpc.PlannerServicer):
    def __init__(self):
        self.case = None

    def GetServerStatus(self, request, context):
        code, message, details = CASES[self.case]
        if details is not None:
            context.set_trailing_metadata((("grpc-status-details-bin", details),))
        context.set_code(code)
        context.set_details(message)
        return pb.ServerStatus()


@pytest.fixture(scope="module")
def hostile():
    servicer = Hostile()
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=2),
                         options=[("grpc.max_metadata_size", 8 << 20)])
    pb_grpc.add_PlannerServicer_to_server(servicer, server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    yield servicer, f"127.0.0.1:{port}"
    server.stop(0)


def expected(case, error):
    code, message, _ = CASES[case]
    assert isinstance(error, OpportuneError)
    assert error.code == code
    assert len(error.message) <= 4096 + 64  # bounded, however much the server sent
    if case == "invalid_utf8_message":
        assert error.message == "bad bytes"  # the transport's text: the Status did not decode
    if case == "huge_details":
        assert error.reason == "HUGE" and error.message.startswith("yyyy")
        assert "more characters" in error.message
    if case == "undecodable_detail_entry":
        assert (error.message, error.reason) == ("kept", "STILL_HERE")


@pytest.mark.parametrize("case", sorted(CASES))
def test_blocking_client_raises_its_own_error(hostile, case):
    servicer, target = hostile
    servicer.case = case
    with Client(target) as client:
        with pytest.raises(OpportuneError) as raised:
            client.status()
    expected(case, raised.value)


@pytest.mark.parametrize("case", sorted(CASES))
def test_async_client_raises_its_own_error(hostile, case):
    servicer, target = hostile
    servicer.case = case

    async def main():
        async with AsyncClient(target) as client:
            try:
                await client.status()
            except Exception as e:  # noqa: BLE001 - the test checks its type
                return e
        return None
    expected(case, asyncio.run(main()))
