"""The blocking client: connection, typed results, errors with details, streams that
resume."""

from __future__ import annotations

import hashlib
import time
from typing import Any, Callable, Dict, Iterable, Iterator, List, Optional, Sequence

import grpc

from opportune_client._generated.opportune.v1 import opportune_pb2 as pb
from opportune_client._generated.opportune.v1 import opportune_pb2_grpc as pb_grpc
from opportune_client.errors import OpportuneError
from opportune_client.results import (FORMATS, LIST_PAGE_SIZE, VERDICTS, ActionResult,
                                      Robot, Session, StreamResult, Update, action_request,
                                      call_metadata, next_page_token, robot_request,
                                      robot_update, session_request, stream_result)

# Errors carry their details in trailing metadata: allow large ones (gRPC's default of
# 8 KiB would turn a long server message into a transport failure instead).
CHANNEL_OPTIONS = [("grpc.max_receive_message_length", 64 << 20),
                   ("grpc.max_send_message_length", 64 << 20),
                   ("grpc.max_metadata_size", 4 << 20)]
# The codes after which a stream is reconnected and resumed.
RETRYABLE = (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.CANCELLED,
             grpc.StatusCode.DEADLINE_EXCEEDED, grpc.StatusCode.ABORTED,
             grpc.StatusCode.INTERNAL)


def _read(path: str) -> bytes:
    with open(path, "rb") as f:
        return f.read()


def channel_credentials(tls_ca: Optional[str], tls_cert: Optional[str],
                        tls_key: Optional[str]) -> Any:
    return grpc.ssl_channel_credentials(_read(tls_ca) if tls_ca else None,
                                        _read(tls_key) if tls_key else None,
                                        _read(tls_cert) if tls_cert else None)


def channel_options(server_name: Optional[str]) -> List[tuple[str, Any]]:
    options: List[tuple[str, Any]] = list(CHANNEL_OPTIONS)
    if server_name:
        options.append(("grpc.ssl_target_name_override", server_name))
    return options


def open_channel(channels: Any, target: str, tls_ca: Optional[str],
                 tls_cert: Optional[str], tls_key: Optional[str],
                 server_name: Optional[str]) -> Any:
    """A channel to `target` from `channels`: the grpc module, or grpc.aio for asyncio
    (both have the same two constructors). TLS when a CA file is given."""
    options = channel_options(server_name)
    if tls_ca:
        return channels.secure_channel(
            target, channel_credentials(tls_ca, tls_cert, tls_key), options)
    return channels.insecure_channel(target, options)


def model_source(kind: str, data: bytes) -> pb.ModelSource:
    content = pb.Content(inline=data)
    if kind == "json":
        return pb.ModelSource(json=content)
    return pb.ModelSource(gridworld=content)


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
        self._channel = open_channel(grpc, target, tls_ca, tls_cert, tls_key, server_name)
        # The generated stub is untyped (grpc_python_plugin writes no annotations).
        self._stub: Any = pb_grpc.PlannerStub(self._channel)  # type: ignore[no-untyped-call]

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._channel.close()

    # ---- helpers

    def _metadata(self, session_id: str = "") -> List[tuple[str, str]]:
        return call_metadata(self._token, session_id)

    def _call(self, method: Callable[..., Any], request: Any, session_id: str = "",
              timeout: Optional[float] = None) -> Any:
        try:
            return method(request, timeout=timeout or self._timeout,
                          metadata=self._metadata(session_id))
        except grpc.RpcError as e:
            raise OpportuneError.from_grpc(e) from None

    @staticmethod
    def gridworld(text: str) -> pb.ModelSource:
        return model_source("gridworld", text.encode())

    @staticmethod
    def json_model(text: str) -> pb.ModelSource:
        return model_source("json", text.encode())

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

    def upload(self, data: bytes, chunk: int = 1 << 20) -> Dict[str, Any]:
        sha = hashlib.sha256(data).hexdigest()

        def messages() -> Iterator[pb.UploadBlobRequest]:
            yield pb.UploadBlobRequest(header=pb.UploadHeader(sha256=sha, size=len(data)))
            for offset in range(0, len(data), chunk):
                yield pb.UploadBlobRequest(chunk=data[offset:offset + chunk])
        blob = self._call(self._stub.UploadBlob, messages(), timeout=self._session_timeout)
        return {"sha256": blob.sha256, "size": blob.size, "deduplicated": blob.deduplicated}

    def validate_specification(self, text: str,
                               name: str = "specification") -> pb.ValidateSpecificationResponse:
        result: pb.ValidateSpecificationResponse = self._call(self._stub.ValidateSpecification,
                          pb.ValidateSpecificationRequest(
                              specification=pb.Specification(text=text, name=name)))
        return result

    def create_session(self, model: pb.ModelSource, specification: str, *,
                       spec_name: str = "specification", name: str = "",
                       mode: Optional[str] = None, starts: Sequence[str] = (),
                       from_initial: bool = False, probabilities: bool = False,
                       node_probabilities: bool = False, probability_epsilon: float = 0.0,
                       progress: Optional[Callable[[str, float], None]] = None) -> Session:
        """A session; `probabilities` asks for p* in every decision (implied by mode
        "max-probability"), `node_probabilities` for p*_W when an update asks, both
        certified to `probability_epsilon` (0: 1e-6)."""
        request = session_request(model, specification, spec_name, name, mode, starts,
                                  from_initial, probabilities, node_probabilities,
                                  probability_epsilon)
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
        if session is None:
            raise OpportuneError(grpc.StatusCode.INTERNAL,
                                 "the server ended CreateSession without a session")
        return Session.of(session)

    def get_session(self, session_id: str) -> Session:
        return Session.of(self._call(self._stub.GetSession,
                                     pb.GetSessionRequest(session_id=session_id), session_id))

    def list_sessions(self, page_size: int = LIST_PAGE_SIZE) -> List[Session]:
        """Every session of the caller, by id: the pages followed, `page_size` a call
        (the server sends at most 1000 a page)."""
        return list(self.iter_sessions(page_size))

    def iter_sessions(self, page_size: int = LIST_PAGE_SIZE) -> Iterator[Session]:
        """The caller's sessions by id, each page asked for when the last is used up."""
        token = ""
        while True:
            page = self._call(self._stub.ListSessions,
                              pb.ListSessionsRequest(page_size=page_size, page_token=token))
            for s in page.sessions:
                yield Session.of(s)
            token = next_page_token(token, page.next_page_token)
            if not token:
                return

    def delete_session(self, session_id: str) -> None:
        self._call(self._stub.DeleteSession, pb.DeleteSessionRequest(session_id=session_id),
                   session_id)

    def create_robot(self, session_id: str, state: str, robot_id: str = "",
                     mode: Optional[str] = None, node_probabilities: bool = False,
                     request_id: str = "") -> Robot:
        """A robot at `state` (seq 0) with its first decision; `robot_id` empty: the
        server names it. `request_id` (1 to 128 letters, digits, '-', '_', '.'; a
        uuid4, say) makes a retry safe: the same call again (same session, robot_id,
        state and mode) answers the robot it created, while that robot is at seq 0,
        instead of ROBOT_EXISTS; without a robot_id the server names the robot after
        it, so that the retry finds it. The client never retries by itself: keep the
        request_id and send it again with the retry. Empty: no idempotency."""
        return Robot.of(self._call(
            self._stub.CreateRobot,
            robot_request(session_id, state, robot_id, mode, node_probabilities,
                          request_id),
            session_id, self._session_timeout))

    def get_robot(self, session_id: str, robot_id: str) -> Robot:
        return Robot.of(self._call(
            self._stub.GetRobot, pb.GetRobotRequest(session_id=session_id, robot_id=robot_id),
            session_id))

    def list_robots(self, session_id: str, page_size: int = LIST_PAGE_SIZE) -> List[Robot]:
        """Every robot of the session, by id, the pages followed as list_sessions."""
        return list(self.iter_robots(session_id, page_size))

    def iter_robots(self, session_id: str,
                    page_size: int = LIST_PAGE_SIZE) -> Iterator[Robot]:
        """The session's robots by id, each page asked for when the last is used up:
        robots that exist throughout come exactly once, whatever is added or deleted
        meanwhile."""
        token = ""
        while True:
            page = self._call(self._stub.ListRobots,
                              pb.ListRobotsRequest(session_id=session_id,
                                                   page_size=page_size, page_token=token),
                              session_id)
            for r in page.robots:
                yield Robot.of(r)
            token = next_page_token(token, page.next_page_token)
            if not token:
                return

    def delete_robot(self, session_id: str, robot_id: str) -> None:
        self._call(self._stub.DeleteRobot,
                   pb.DeleteRobotRequest(session_id=session_id, robot_id=robot_id), session_id)

    def act(self, session_id: str, state: str, *, robot: str = "", seq: int = 0,
            action: str = "", resync: bool = False, mode: Optional[str] = None,
            node_probabilities: bool = False) -> ActionResult:
        """A robot's update `seq` (observed `state` after `action`), or without a robot
        the decision for a fresh start at `state`; `node_probabilities` adds p*_W per
        target node (the session must compute them)."""
        return ActionResult.of(self._call(
            self._stub.GetAction,
            action_request(session_id, state, robot, seq, action, resync, mode,
                           node_probabilities),
            session_id, self._session_timeout))

    def stream(self, session_id: str, updates: Iterable[Update]) -> Iterator[StreamResult]:
        """Sends the updates on one action stream and yields one result per update, in
        order. An update that fails yields its error; the stream goes on."""
        requests = (robot_update(session_id, u) for u in updates)
        try:
            for r in self._stub.StreamActions(requests, timeout=self._session_timeout,
                                              metadata=self._metadata(session_id)):
                yield stream_result(r)
        except grpc.RpcError as e:
            raise OpportuneError.from_grpc(e) from None

    def stream_batches(self, session_id: str,
                       batches: Iterable[Sequence[Update]]) -> Iterator[List[StreamResult]]:
        """Sends each batch (a fleet's tick) as one message of StreamActionBatches and
        yields, per batch, one result per update in order, as `stream` would. A batch
        the server refuses whole (BATCH_TOO_LARGE) yields that error for each of its
        updates, none applied; the stream goes on."""
        sent: List[List[Update]] = []

        def requests() -> Iterator[pb.RobotUpdateBatch]:
            for batch in batches:
                b = list(batch)
                sent.append(b)
                yield pb.RobotUpdateBatch(updates=[robot_update(session_id, u) for u in b])
        try:
            for i, answer in enumerate(self._stub.StreamActionBatches(
                    requests(), timeout=self._session_timeout,
                    metadata=self._metadata(session_id))):
                if answer.HasField("error"):
                    error = OpportuneError.from_rpc_status(answer.error)
                    yield [StreamResult(u.robot_id, u.seq, None, error) for u in sent[i]]
                else:
                    yield [stream_result(r) for r in answer.results]
        except grpc.RpcError as e:
            raise OpportuneError.from_grpc(e) from None

    def robot_stream(self, session_id: str, retries: int = 20,
                     backoff: float = 0.1) -> RobotStream:
        return RobotStream(self, session_id, retries, backoff)

    def export(self, session_id: str, format: str = "graph") -> str:
        content: str = self._call(self._stub.ExportAutomaton,
                                  pb.ExportAutomatonRequest(session_id=session_id,
                                                            format=FORMATS[format]),
                                  session_id).content
        return content

    def compare(self, session_id: str, a: Sequence[str], b: Sequence[str]) -> str:
        """'better', 'worse', 'indifferent' or 'incomparable': a run satisfying the
        outcomes `a` against one satisfying `b`, under the session's preferences."""
        r = self._call(self._stub.CompareOutcomes,
                       pb.CompareOutcomesRequest(session_id=session_id, a=list(a), b=list(b)),
                       session_id)
        return VERDICTS[r.verdict]

    def status(self) -> pb.ServerStatus:
        status: pb.ServerStatus = self._call(self._stub.GetServerStatus,
                                             pb.GetServerStatusRequest())
        return status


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
                if e.code not in RETRYABLE:
                    raise
                self.errors_seen += 1
                self.reconnects += 1
                time.sleep(self._backoff * min(2 ** attempt, 20))
        raise OpportuneError(grpc.StatusCode.UNAVAILABLE,
                             f"gave up after {self._retries} reconnections")
