"""The client: connection, typed results, errors with details, streams with resume."""

from __future__ import annotations

import dataclasses
import hashlib
import re
import time
from typing import Callable, Dict, Iterable, Iterator, List, Optional, Sequence

import grpc

from google.rpc import status_pb2
from opportune.v1 import opportune_pb2 as pb
from opportune.v1 import opportune_pb2_grpc as pb_grpc

SESSION_HEADER = "x-opportune-session"
_ROUTABLE_SESSION_ID = re.compile(r"[A-Za-z0-9._-]{1,128}")

_MODES = {
    None: pb.MODE_UNSPECIFIED,
    "almost-sure": pb.MODE_ALMOST_SURE_ONLY,
    "positive": pb.MODE_ALLOW_POSITIVE,
}
_RULES = {
    pb.RULE_SASI: "SASI",
    pb.RULE_SPI: "SPI",
    pb.RULE_ALMOST_SURE: "almost-sure",
    pb.RULE_NO_WINNING_ACTION: "no winning action",
}
_FORMATS = {
    "dot": pb.EXPORT_FORMAT_DOT,
    "graph": pb.EXPORT_FORMAT_GRAPH,
    "json": pb.EXPORT_FORMAT_JSON,
    "hoa": pb.EXPORT_FORMAT_HOA,
}
_VERDICTS = {
    pb.VERDICT_BETTER: "better",
    pb.VERDICT_WORSE: "worse",
    pb.VERDICT_INDIFFERENT: "indifferent",
    pb.VERDICT_INCOMPARABLE: "incomparable",
}


class OpportuneError(Exception):
    """A failed call, with the server's details (google.rpc.Status)."""

    def __init__(self, code: grpc.StatusCode, message: str, reason: str = "",
                 violations: Optional[List[tuple]] = None,
                 metadata: Optional[Dict[str, str]] = None):
        self.code = code
        self.message = message
        self.reason = reason
        self.violations = violations or []  # [(field, description)]
        self.metadata = metadata or {}
        detail = f" [{reason}]" if reason else ""
        where = f" (field {self.field})" if self.field else ""
        super().__init__(f"{code.name}: {message}{detail}{where}")

    @property
    def field(self) -> str:
        return self.violations[0][0] if self.violations else ""

    @staticmethod
    def from_rpc_status(status: status_pb2.Status) -> "OpportuneError":
        code = _code_of(status.code)
        reason, violations, metadata = "", [], {}
        for detail in status.details:
            if detail.Is(status_pb2.BadRequest.DESCRIPTOR):
                bad = status_pb2.BadRequest()
                detail.Unpack(bad)
                violations += [(v.field, v.description) for v in bad.field_violations]
            elif detail.Is(status_pb2.ErrorInfo.DESCRIPTOR):
                info = status_pb2.ErrorInfo()
                detail.Unpack(info)
                reason = info.reason
                metadata = dict(info.metadata)
        return OpportuneError(code, status.message, reason, violations, metadata)

    @staticmethod
    def from_grpc(error: grpc.RpcError) -> "OpportuneError":
        for key, value in (error.trailing_metadata() or ()):
            if key == "grpc-status-details-bin":
                status = status_pb2.Status()
                status.ParseFromString(value)
                return OpportuneError.from_rpc_status(status)
        return OpportuneError(error.code(), error.details() or "")


def _code_of(number: int) -> grpc.StatusCode:
    for code in grpc.StatusCode:
        if code.value[0] == number:
            return code
    return grpc.StatusCode.UNKNOWN


@dataclasses.dataclass(frozen=True)
class Decision:
    """The executor's answer at one state (notes, section 6)."""
    state: str
    automaton_state: int
    rule: str  # "SASI", "SPI", "almost-sure", "no winning action"
    action: str
    actions: List[str]
    aim: str
    improvement_targets: List[str]
    secured: List[str]
    node: str
    improved: bool
    replanned: bool
    guaranteed: int
    possible: int
    explanation: str

    @staticmethod
    def of(d: pb.Decision) -> "Decision":
        return Decision(d.state, d.automaton_state, _RULES.get(d.rule, "?"), d.action,
                        list(d.actions), d.aim, list(d.improvement_targets),
                        list(d.secured), d.node, d.improved, d.replanned, d.guaranteed,
                        d.possible, d.explanation)


@dataclasses.dataclass(frozen=True)
class ActionResult:
    session_id: str
    robot_id: str
    seq: int
    decision: Decision
    replayed: bool

    @staticmethod
    def of(a: pb.ActionResponse) -> "ActionResult":
        return ActionResult(a.session_id, a.robot_id, a.seq, Decision.of(a.decision),
                            a.replayed)


@dataclasses.dataclass(frozen=True)
class Robot:
    session_id: str
    robot_id: str
    seq: int
    decision: Decision

    @staticmethod
    def of(r: pb.Robot) -> "Robot":
        return Robot(r.session_id, r.robot_id, r.seq, Decision.of(r.decision))


@dataclasses.dataclass(frozen=True)
class Session:
    id: str
    tenant: str
    display_name: str
    solved: bool
    model_states: int
    product_states: int
    nodes: List[str]
    automaton_cache_hit: bool
    plan_cache_hit: bool
    robots: int
    proto: pb.Session  # everything else

    @staticmethod
    def of(s: pb.Session) -> "Session":
        return Session(s.id, s.tenant, s.display_name, s.solved, s.sizes.model_states,
                       s.sizes.product_states, [n.name for n in s.nodes],
                       s.automaton_cache_hit, s.plan_cache_hit, s.robots, s)


@dataclasses.dataclass(frozen=True)
class Update:
    """One step of a robot: after `action` it is observed at `state`."""
    robot_id: str
    seq: int
    state: str
    action: str = ""
    resync: bool = False


@dataclasses.dataclass(frozen=True)
class StreamResult:
    robot_id: str
    seq: int
    result: Optional[ActionResult]
    error: Optional[OpportuneError]


def _stream_result(r: pb.StreamActionsResponse) -> StreamResult:
    if r.HasField("error"):
        return StreamResult(r.robot_id, r.seq, None, OpportuneError.from_rpc_status(r.error))
    return StreamResult(r.robot_id, r.seq, ActionResult.of(r.action), None)


class Client:
    """A connection to an opportune-server; use it as a context manager."""

    def __init__(self, target: str, token: Optional[str] = None,
                 tls_ca: Optional[str] = None, tls_cert: Optional[str] = None,
                 tls_key: Optional[str] = None, server_name: Optional[str] = None,
                 timeout: float = 60.0, session_timeout: float = 3600.0):
        self.target = target
        self._token = token
        self._timeout = timeout
        self._session_timeout = session_timeout
        options = [("grpc.max_receive_message_length", 64 << 20),
                   ("grpc.max_send_message_length", 64 << 20)]
        if server_name:
            options.append(("grpc.ssl_target_name_override", server_name))
        if tls_ca:
            def read(path):
                with open(path, "rb") as f:
                    return f.read()
            credentials = grpc.ssl_channel_credentials(
                read(tls_ca), read(tls_key) if tls_key else None,
                read(tls_cert) if tls_cert else None)
            self._channel = grpc.secure_channel(target, credentials, options)
        else:
            self._channel = grpc.insecure_channel(target, options)
        self._stub = pb_grpc.PlannerStub(self._channel)

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._channel.close()

    # ---- helpers

    def _metadata(self, session_id: str = "") -> list:
        metadata = []
        if self._token:
            metadata.append(("authorization", f"Bearer {self._token}"))
        # Only ids a session can have: a longer one, or bytes a header cannot carry,
        # would make the transport refuse the call instead of the server answering.
        if session_id and _ROUTABLE_SESSION_ID.fullmatch(session_id):
            metadata.append((SESSION_HEADER, session_id))
        return metadata

    def _call(self, method: Callable, request, session_id: str = "",
              timeout: Optional[float] = None):
        try:
            return method(request, timeout=timeout or self._timeout,
                          metadata=self._metadata(session_id))
        except grpc.RpcError as e:
            raise OpportuneError.from_grpc(e) from None

    @staticmethod
    def gridworld(text: str) -> pb.ModelSource:
        return pb.ModelSource(gridworld=pb.Content(inline=text.encode()))

    @staticmethod
    def json_model(text: str) -> pb.ModelSource:
        return pb.ModelSource(json=pb.Content(inline=text.encode()))

    def model_from_files(self, model: str, lab: Optional[str] = None,
                         sta: Optional[str] = None,
                         inline_limit: int = 1 << 20) -> pb.ModelSource:
        """A model from local files; files above inline_limit are uploaded in chunks."""
        def content(path: str) -> pb.Content:
            with open(path, "rb") as f:
                data = f.read()
            if len(data) <= inline_limit:
                return pb.Content(inline=data)
            return pb.Content(blob_sha256=self.upload(data)["sha256"])
        if model.endswith(".json"):
            return pb.ModelSource(json=content(model))
        if model.endswith(".grid"):
            return pb.ModelSource(gridworld=content(model))
        if not lab:
            raise ValueError(f"{model}: a PRISM model needs its label file")
        prism = pb.PrismModel(tra=content(model), lab=content(lab))
        if sta:
            prism.sta.CopyFrom(content(sta))
        return pb.ModelSource(prism=prism)

    # ---- RPCs

    def upload(self, data: bytes, chunk: int = 1 << 20) -> dict:
        sha = hashlib.sha256(data).hexdigest()

        def messages():
            yield pb.UploadBlobRequest(header=pb.UploadHeader(sha256=sha, size=len(data)))
            for offset in range(0, len(data), chunk):
                yield pb.UploadBlobRequest(chunk=data[offset:offset + chunk])
        blob = self._call(self._stub.UploadBlob, messages(), timeout=self._session_timeout)
        return {"sha256": blob.sha256, "size": blob.size, "deduplicated": blob.deduplicated}

    def validate_specification(self, text: str, name: str = "specification"):
        return self._call(self._stub.ValidateSpecification,
                          pb.ValidateSpecificationRequest(
                              specification=pb.Specification(text=text, name=name)))

    def create_session(self, model: pb.ModelSource, specification: str, *,
                       spec_name: str = "specification", name: str = "",
                       mode: Optional[str] = None, starts: Sequence[str] = (),
                       from_initial: bool = False,
                       progress: Optional[Callable[[str, float], None]] = None) -> Session:
        request = pb.CreateSessionRequest(
            model=model, specification=pb.Specification(text=specification, name=spec_name),
            options=pb.SessionOptions(mode=_MODES[mode], starts=list(starts),
                                      plan_from_initial_states=from_initial),
            display_name=name)
        try:
            session = None
            for message in self._stub.CreateSession(request, timeout=self._session_timeout,
                                                    metadata=self._metadata()):
                if message.HasField("progress") and progress:
                    progress(message.progress.phase, message.progress.fraction)
                if message.HasField("session"):
                    session = message.session
        except grpc.RpcError as e:
            raise OpportuneError.from_grpc(e) from None
        return Session.of(session)

    def get_session(self, session_id: str) -> Session:
        return Session.of(self._call(self._stub.GetSession,
                                     pb.GetSessionRequest(session_id=session_id), session_id))

    def list_sessions(self) -> List[Session]:
        return [Session.of(s) for s in
                self._call(self._stub.ListSessions, pb.ListSessionsRequest()).sessions]

    def delete_session(self, session_id: str) -> None:
        self._call(self._stub.DeleteSession, pb.DeleteSessionRequest(session_id=session_id),
                   session_id)

    def create_robot(self, session_id: str, state: str, robot_id: str = "",
                     mode: Optional[str] = None) -> Robot:
        return Robot.of(self._call(
            self._stub.CreateRobot,
            pb.CreateRobotRequest(session_id=session_id, robot_id=robot_id, state=state,
                                  mode=_MODES[mode]), session_id, self._session_timeout))

    def get_robot(self, session_id: str, robot_id: str) -> Robot:
        return Robot.of(self._call(
            self._stub.GetRobot, pb.GetRobotRequest(session_id=session_id, robot_id=robot_id),
            session_id))

    def list_robots(self, session_id: str) -> List[Robot]:
        return [Robot.of(r) for r in self._call(
            self._stub.ListRobots, pb.ListRobotsRequest(session_id=session_id),
            session_id).robots]

    def delete_robot(self, session_id: str, robot_id: str) -> None:
        self._call(self._stub.DeleteRobot,
                   pb.DeleteRobotRequest(session_id=session_id, robot_id=robot_id), session_id)

    def act(self, session_id: str, state: str, *, robot: str = "", seq: int = 0,
            action: str = "", resync: bool = False, mode: Optional[str] = None) -> ActionResult:
        """A robot's update `seq` (observed `state` after `action`), or without a robot
        the decision for a fresh start at `state`."""
        return ActionResult.of(self._call(
            self._stub.GetAction,
            pb.GetActionRequest(session_id=session_id, robot_id=robot, seq=seq, state=state,
                                action=action, resync=resync, mode=_MODES[mode]),
            session_id, self._session_timeout))

    def stream(self, session_id: str, updates: Iterable[Update]) -> Iterator[StreamResult]:
        """Sends the updates on one action stream and yields one result per update, in
        order. An update that fails yields its error; the stream goes on."""
        requests = (pb.RobotUpdate(session_id=session_id, robot_id=u.robot_id, seq=u.seq,
                                   state=u.state, action=u.action, resync=u.resync)
                    for u in updates)
        try:
            for r in self._stub.StreamActions(requests, timeout=self._session_timeout,
                                              metadata=self._metadata(session_id)):
                yield _stream_result(r)
        except grpc.RpcError as e:
            raise OpportuneError.from_grpc(e) from None

    def stream_batches(self, session_id: str,
                       batches: Iterable[Sequence[Update]]) -> Iterator[List[StreamResult]]:
        """Sends each batch (a fleet's tick) as one message of StreamActionBatches and
        yields, per batch, one result per update in order, as `stream` would. A batch
        the server refuses whole (BATCH_TOO_LARGE) yields that error for each of its
        updates, none applied; the stream goes on."""
        sent: List[List[Update]] = []

        def requests():
            for b in batches:
                b = list(b)
                sent.append(b)
                yield pb.RobotUpdateBatch(updates=[
                    pb.RobotUpdate(session_id=session_id, robot_id=u.robot_id, seq=u.seq,
                                   state=u.state, action=u.action, resync=u.resync)
                    for u in b])
        try:
            for i, answer in enumerate(self._stub.StreamActionBatches(
                    requests(), timeout=self._session_timeout,
                    metadata=self._metadata(session_id))):
                if answer.HasField("error"):
                    error = OpportuneError.from_rpc_status(answer.error)
                    yield [StreamResult(u.robot_id, u.seq, None, error) for u in sent[i]]
                else:
                    yield [_stream_result(r) for r in answer.results]
        except grpc.RpcError as e:
            raise OpportuneError.from_grpc(e) from None

    def robot_stream(self, session_id: str, retries: int = 20,
                     backoff: float = 0.1) -> "RobotStream":
        return RobotStream(self, session_id, retries, backoff)

    def export(self, session_id: str, format: str = "graph") -> str:
        return self._call(self._stub.ExportAutomaton,
                          pb.ExportAutomatonRequest(session_id=session_id,
                                                    format=_FORMATS[format]),
                          session_id).content

    def compare(self, session_id: str, a: Sequence[str], b: Sequence[str]) -> str:
        """'better', 'worse', 'indifferent' or 'incomparable': a run satisfying the
        outcomes `a` against one satisfying `b`, under the session's preferences."""
        r = self._call(self._stub.CompareOutcomes,
                       pb.CompareOutcomesRequest(session_id=session_id, a=list(a), b=list(b)),
                       session_id)
        return _VERDICTS[r.verdict]

    def status(self) -> pb.ServerStatus:
        return self._call(self._stub.GetServerStatus, pb.GetServerStatusRequest())


class RobotStream:
    """Robot updates over an action stream that survives reconnections. `send` takes
    one update per robot (robots are pipelined, a robot's own steps are not: each needs
    the answer to the one before) and returns their results in order. When the stream
    breaks (UNAVAILABLE, a restart, a failover) it reconnects and resends what was not
    acknowledged: an update the server applied but whose answer was lost carries the
    robot's current seq, so the server replays the stored answer; nothing is applied
    twice or skipped."""

    def __init__(self, client: Client, session_id: str, retries: int, backoff: float):
        self._client = client
        self._session = session_id
        self._retries = retries
        self._backoff = backoff
        self.reconnects = 0
        self.errors_seen = 0

    def send(self, updates: Sequence[Update]) -> List[StreamResult]:
        robots = [u.robot_id for u in updates]
        if len(set(robots)) != len(robots):
            raise ValueError("one update per robot per send: a robot's next step needs "
                             "the answer to its previous one")
        done: Dict[str, StreamResult] = {}
        for attempt in range(self._retries + 1):
            pending = [u for u in updates if u.robot_id not in done]
            try:
                for r in self._client.stream(self._session, pending):
                    done[r.robot_id] = r
                return [done[u.robot_id] for u in updates]
            except OpportuneError as e:
                if e.code not in (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.CANCELLED,
                                  grpc.StatusCode.DEADLINE_EXCEEDED,
                                  grpc.StatusCode.ABORTED, grpc.StatusCode.INTERNAL):
                    raise
                self.errors_seen += 1
                self.reconnects += 1
                time.sleep(self._backoff * min(2 ** attempt, 20))
        raise OpportuneError(grpc.StatusCode.UNAVAILABLE,
                             f"gave up after {self._retries} reconnections")
