"""OpportuneError: every failed call, with the server's details when they decode.

A server's error reaches the caller as this type whatever it carries: a message that
is not valid UTF-8, a huge message, details that do not decode. Decoding problems
fall back to what the transport itself reports; they never escape as protobuf's
DecodeError or a UnicodeDecodeError.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Tuple

import grpc
from google.protobuf.message import DecodeError

# google.rpc's messages under a name of this package's own (setup.py says why).
from opportune_client._generated.opportune.v1 import rpc_status_pb2 as status_pb2

_DETAILS_KEY = "grpc-status-details-bin"
_BAD_REQUEST = "google.rpc.BadRequest"
_ERROR_INFO = "google.rpc.ErrorInfo"
# A message is shown up to this many characters (a hostile or broken server may send
# megabytes).
MAX_MESSAGE_CHARS = 4096


def _bounded(text: str) -> str:
    if len(text) <= MAX_MESSAGE_CHARS:
        return text
    return text[:MAX_MESSAGE_CHARS] + f"... ({len(text) - MAX_MESSAGE_CHARS} more characters)"


def _text(value: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    return value if isinstance(value, str) else ""


def code_of(number: int) -> grpc.StatusCode:
    for code in grpc.StatusCode:
        if code.value[0] == number:
            return code
    return grpc.StatusCode.UNKNOWN


class OpportuneError(Exception):
    """A failed call, with the server's details (google.rpc.Status)."""

    def __init__(self, code: grpc.StatusCode, message: str, reason: str = "",
                 violations: Optional[List[Tuple[str, str]]] = None,
                 metadata: Optional[Dict[str, str]] = None):
        self.code = code
        self.message = _bounded(message)
        self.reason = reason
        self.violations: List[Tuple[str, str]] = violations or []  # [(field, description)]
        self.metadata: Dict[str, str] = metadata or {}
        detail = f" [{reason}]" if reason else ""
        where = f" (field {self.field})" if self.field else ""
        name = getattr(code, "name", str(code))
        super().__init__(f"{name}: {self.message}{detail}{where}")

    @property
    def field(self) -> str:
        return self.violations[0][0] if self.violations else ""

    @staticmethod
    def from_rpc_status(status: status_pb2.Status) -> OpportuneError:
        reason, violations, metadata = "", [], {}
        for detail in status.details:
            # The type's full name ends its URL, as Any.Is reads it.
            type_name = detail.type_url.rpartition("/")[2]
            try:
                if type_name == _BAD_REQUEST:
                    bad = status_pb2.BadRequest()
                    bad.ParseFromString(detail.value)
                    violations += [(v.field, v.description) for v in bad.field_violations]
                elif type_name == _ERROR_INFO:
                    info = status_pb2.ErrorInfo()
                    info.ParseFromString(detail.value)
                    reason = info.reason
                    metadata = dict(info.metadata)
            except (DecodeError, UnicodeDecodeError, ValueError):
                continue  # one undecodable detail does not hide the others
        return OpportuneError(code_of(status.code), status.message, reason, violations,
                              metadata)

    @staticmethod
    def from_status_bytes(data: bytes, fallback: OpportuneError) -> OpportuneError:
        """The error a serialized google.rpc.Status describes, or `fallback`."""
        status = status_pb2.Status()
        try:
            status.ParseFromString(data)
        except (DecodeError, UnicodeDecodeError, ValueError):
            return fallback
        return OpportuneError.from_rpc_status(status)

    @staticmethod
    def from_grpc(error: grpc.RpcError) -> OpportuneError:
        try:
            code = error.code()
        except Exception:  # noqa: BLE001 - a broken error object still becomes ours
            code = grpc.StatusCode.UNKNOWN
        try:
            message = _text(error.details())
        except Exception:  # noqa: BLE001
            message = ""
        fallback = OpportuneError(code or grpc.StatusCode.UNKNOWN, message)
        try:
            trailers = error.trailing_metadata() or ()
        except Exception:  # noqa: BLE001
            trailers = ()
        for key, value in trailers:
            if key == _DETAILS_KEY and isinstance(value, bytes):
                return OpportuneError.from_status_bytes(value, fallback)
        return fallback
