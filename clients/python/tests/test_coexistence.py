"""The client imports and decodes errors next to googleapis-common-protos (what
grpcio-status and every Google Cloud library bring), in either import order.

protobuf's default descriptor pool refuses a second google/rpc/status.proto or a second
google.rpc.Status; googleapis' files are stood in for by descriptors built here (the
same names and fields as theirs; the package is not on Debian), each order in a fresh
interpreter."""

import subprocess
import sys
import textwrap

import pytest

GOOGLEAPIS = textwrap.dedent("""
    from google.protobuf import any_pb2, descriptor_pb2, descriptor_pool
    from google.protobuf import message_factory

    def googleapis():
        def field(message, name, number, kind, label=1, type_name=""):
            f = message.field.add(name=name, number=number, type=kind, label=label)
            if type_name:
                f.type_name = type_name
        F = descriptor_pb2.FieldDescriptorProto
        status = descriptor_pb2.FileDescriptorProto(
            name="google/rpc/status.proto", package="google.rpc", syntax="proto3",
            dependency=["google/protobuf/any.proto"])
        status.options.go_package = "google.golang.org/genproto/googleapis/rpc/status"
        m = status.message_type.add(name="Status")
        field(m, "code", 1, F.TYPE_INT32)
        field(m, "message", 2, F.TYPE_STRING)
        field(m, "details", 3, F.TYPE_MESSAGE, F.LABEL_REPEATED, ".google.protobuf.Any")
        details = descriptor_pb2.FileDescriptorProto(
            name="google/rpc/error_details.proto", package="google.rpc", syntax="proto3")
        m = details.message_type.add(name="ErrorInfo")
        field(m, "reason", 1, F.TYPE_STRING)
        field(m, "domain", 2, F.TYPE_STRING)
        m = details.message_type.add(name="BadRequest")
        v = m.nested_type.add(name="FieldViolation")
        field(v, "field", 1, F.TYPE_STRING)
        field(v, "description", 2, F.TYPE_STRING)
        field(m, "field_violations", 1, F.TYPE_MESSAGE, F.LABEL_REPEATED,
              ".google.rpc.BadRequest.FieldViolation")
        pool = descriptor_pool.Default()
        pool.AddSerializedFile(status.SerializeToString())
        pool.AddSerializedFile(details.SerializeToString())
        get = message_factory.MessageFactory(pool).GetPrototype
        return (get(pool.FindMessageTypeByName("google.rpc.Status")),
                get(pool.FindMessageTypeByName("google.rpc.BadRequest")),
                get(pool.FindMessageTypeByName("google.rpc.ErrorInfo")))

    def status_bytes(Status, BadRequest, ErrorInfo):
        # What the server sends, built with googleapis' own classes.
        status = Status(code=3, message="no such state")
        bad = BadRequest()
        bad.field_violations.add(field="state", description="unknown")
        status.details.add().Pack(bad)
        status.details.add().Pack(ErrorInfo(reason="BAD_STATE", domain="opportune.v1"))
        return status.SerializeToString()

    def check(error):
        assert error.code.name == "INVALID_ARGUMENT", error
        assert (error.message, error.reason, error.field) == (
            "no such state", "BAD_STATE", "state"), error
    """)

ORDERS = {
    "googleapis_first": """
        classes = googleapis()
        import opportune_client
        from opportune_client import OpportuneError
    """,
    "opportune_client_first": """
        import opportune_client
        from opportune_client import OpportuneError
        classes = googleapis()
    """,
}


@pytest.mark.parametrize("order", sorted(ORDERS))
def test_imports_and_decodes_next_to_googleapis(order):
    script = GOOGLEAPIS + textwrap.dedent(ORDERS[order]) + textwrap.dedent("""
        fallback = OpportuneError(None, "fallback")
        check(OpportuneError.from_status_bytes(status_bytes(*classes), fallback))
        # The client's own wire types still read and write (a stream's error field).
        from opportune_client._generated.opportune.v1 import opportune_pb2 as pb
        response = pb.StreamActionsResponse()
        response.error.ParseFromString(status_bytes(*classes))
        check(OpportuneError.from_rpc_status(response.error))
        print("ok")
        """)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "ok"
