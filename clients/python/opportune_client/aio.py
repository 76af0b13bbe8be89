"""The asyncio client (grpc.aio): the blocking Client's methods as coroutines, an async
iterator over the action stream, and a fleet stream that many robots share.

    async with AsyncClient("127.0.0.1:50051") as client:
        session = await client.create_session(model, spec)
        async with client.fleet_stream(session.id) as fleet:
            result = await fleet.send(Update("r1", 1, "x=1,y=1,battery=3", "west"))

A fleet manager runs one coroutine per robot: each awaits `FleetStream.send` for its
own next update; all of them travel on one action stream, which reconnects and
resends what was not answered when the server goes away (a restart, a failover),
so nothing is applied twice or skipped (the server replays an update it already
applied).
"""

from __future__ import annotations

import asyncio
import hashlib
from typing import (Any, AsyncIterable, AsyncIterator, Callable, Dict, Iterable, List,
                    Optional, Sequence, Tuple, Union)

import grpc
import grpc.aio

from opportune_client._generated.opportune.v1 import opportune_pb2 as pb
from opportune_client._generated.opportune.v1 import opportune_pb2_grpc as pb_grpc
from opportune_client.client import RETRYABLE, model_source, open_channel
from opportune_client.errors import OpportuneError
from opportune_client.results import (FORMATS, LIST_PAGE_SIZE, VERDICTS, ActionResult,
                                      Robot, Session, StreamResult, Update, action_request,
                                      call_metadata, next_page_token, robot_request,
                                      robot_update, session_request, stream_result)


class AsyncClient:
    """A connection to an opportune-server for asyncio code; `async with` it."""

    def __init__(self, target: str, token: Optional[str] = None,
                 tls_ca: Optional[str] = None, tls_cert: Optional[str] = None,
                 tls_key: Optional[str] = None, server_name: Optional[str] = None,
                 timeout: float = 60.0, session_timeout: float = 3600.0):
        self.target = target
        self._token = token
        self._timeout = timeout
        self._session_timeout = session_timeout
        self._channel = open_channel(grpc.aio, target, tls_ca, tls_cert, tls_key,
                                     server_name)
        # The generated stub is untyped (grpc_python_plugin writes no annotations).
        self._stub: Any = pb_grpc.PlannerStub(self._channel)  # type: ignore[no-untyped-call]

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def close(self) -> None:
        await self._channel.close()

    def _metadata(self, session_id: str = "") -> List[Tuple[str, str]]:
        return call_metadata(self._token, session_id)

    async def _call(self, method: Callable[..., Any], request: Any, session_id: str = "",
                    timeout: Optional[float] = None) -> Any:
        try:
            return await method(request, timeout=timeout or self._timeout,
                                metadata=self._metadata(session_id))
        except grpc.RpcError as e:
            raise OpportuneError.from_grpc(e) from None

    @staticmethod
    def gridworld(text: str) -> pb.ModelSource:
        return model_source("gridworld", text.encode())

    @staticmethod
    def json_model(text: str) -> pb.ModelSource:
        return model_source("json", text.encode())

    async def upload(self, data: bytes, chunk: int = 1 << 20) -> Dict[str, Any]:
        sha = hashlib.sha256(data).hexdigest()
        messages = [pb.UploadBlobRequest(header=pb.UploadHeader(sha256=sha, size=len(data)))]
        messages += [pb.UploadBlobRequest(chunk=data[o:o + chunk])
                     for o in range(0, len(data), chunk)]
        blob = await self._call(self._stub.UploadBlob, iter(messages),
                                timeout=self._session_timeout)
        return {"sha256": blob.sha256, "size": blob.size, "deduplicated": blob.deduplicated}

    async def validate_specification(
            self, text: str, name: str = "specification") -> pb.ValidateSpecificationResponse:
        result: pb.ValidateSpecificationResponse = await self._call(
            self._stub.ValidateSpecification,
            pb.ValidateSpecificationRequest(specification=pb.Specification(text=text,
                                                                           name=name)))
        return result

    async def create_session(self, model: pb.ModelSource, specification: str, *,
                             spec_name: str = "specification", name: str = "",
                             mode: Optional[str] = None, starts: Sequence[str] = (),
                             from_initial: bool = False, probabilities: bool = False,
                             node_probabilities: bool = False,
                             probability_epsilon: float = 0.0,
                             progress: Optional[Callable[[str, float], None]] = None
                             ) -> Session:
        request = session_request(model, specification, spec_name, name, mode, starts,
                                  from_initial, probabilities, node_probabilities,
                                  probability_epsilon)
        session = None
        try:
            async for message in self._stub.CreateSession(
                    request, timeout=self._session_timeout, metadata=self._metadata()):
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

    async def get_session(self, session_id: str) -> Session:
        return Session.of(await self._call(
            self._stub.GetSession, pb.GetSessionRequest(session_id=session_id), session_id))

    async def list_sessions(self, page_size: int = LIST_PAGE_SIZE) -> List[Session]:
        """Every session of the caller, by id: the pages followed, `page_size` a call."""
        return [s async for s in self.iter_sessions(page_size)]

    async def iter_sessions(self, page_size: int = LIST_PAGE_SIZE) -> AsyncIterator[Session]:
        """The caller's sessions by id, each page asked for when the last is used up."""
        token = ""
        while True:
            page = await self._call(
                self._stub.ListSessions,
                pb.ListSessionsRequest(page_size=page_size, page_token=token))
            for s in page.sessions:
                yield Session.of(s)
            token = next_page_token(token, page.next_page_token)
            if not token:
                return

    async def delete_session(self, session_id: str) -> None:
        await self._call(self._stub.DeleteSession,
                         pb.DeleteSessionRequest(session_id=session_id), session_id)

    async def create_robot(self, session_id: str, state: str, robot_id: str = "",
                           mode: Optional[str] = None, node_probabilities: bool = False,
                           request_id: str = "") -> Robot:
        """As Client.create_robot: `request_id` makes a retry of the creation safe."""
        return Robot.of(await self._call(
            self._stub.CreateRobot,
            robot_request(session_id, state, robot_id, mode, node_probabilities,
                          request_id),
            session_id, self._session_timeout))

    async def get_robot(self, session_id: str, robot_id: str) -> Robot:
        return Robot.of(await self._call(
            self._stub.GetRobot, pb.GetRobotRequest(session_id=session_id, robot_id=robot_id),
            session_id))

    async def list_robots(self, session_id: str,
                          page_size: int = LIST_PAGE_SIZE) -> List[Robot]:
        """Every robot of the session, by id, the pages followed as list_sessions."""
        return [r async for r in self.iter_robots(session_id, page_size)]

    async def iter_robots(self, session_id: str,
                          page_size: int = LIST_PAGE_SIZE) -> AsyncIterator[Robot]:
        """The session's robots by id, each page asked for when the last is used up."""
        token = ""
        while True:
            page = await self._call(
                self._stub.ListRobots,
                pb.ListRobotsRequest(session_id=session_id, page_size=page_size,
                                     page_token=token),
                session_id)
            for r in page.robots:
                yield Robot.of(r)
            token = next_page_token(token, page.next_page_token)
            if not token:
                return

    async def delete_robot(self, session_id: str, robot_id: str) -> None:
        await self._call(self._stub.DeleteRobot,
                         pb.DeleteRobotRequest(session_id=session_id, robot_id=robot_id),
                         session_id)

    async def act(self, session_id: str, state: str, *, robot: str = "", seq: int = 0,
                  action: str = "", resync: bool = False, mode: Optional[str] = None,
                  node_probabilities: bool = False) -> ActionResult:
        """A robot's update `seq` (observed `state` after `action`), or without a robot
        the decision for a fresh start at `state`."""
        return ActionResult.of(await self._call(
            self._stub.GetAction,
            action_request(session_id, state, robot, seq, action, resync, mode,
                           node_probabilities),
            session_id, self._session_timeout))

    async def stream(self, session_id: str,
                     updates: Union[Iterable[Update], AsyncIterable[Update]]
                     ) -> AsyncIterator[StreamResult]:
        """Sends the updates on one action stream and yields one result per update, in
        order. An update that fails yields its error; the stream goes on."""
        async def requests() -> AsyncIterator[pb.RobotUpdate]:
            if isinstance(updates, AsyncIterable):
                async for u in updates:
                    yield robot_update(session_id, u)
            else:
                for u in updates:
                    yield robot_update(session_id, u)
        try:
            async for r in self._stub.StreamActions(requests(), timeout=self._session_timeout,
                                                    metadata=self._metadata(session_id)):
                yield stream_result(r)
        except grpc.RpcError as e:
            raise OpportuneError.from_grpc(e) from None

    def fleet_stream(self, session_id: str, retries: int = 20,
                     backoff: float = 0.1) -> FleetStream:
        return FleetStream(self, session_id, retries, backoff)

    async def export(self, session_id: str, format: str = "graph") -> str:
        response = await self._call(
            self._stub.ExportAutomaton,
            pb.ExportAutomatonRequest(session_id=session_id, format=FORMATS[format]),
            session_id)
        content: str = response.content
        return content

    async def compare(self, session_id: str, a: Sequence[str], b: Sequence[str]) -> str:
        """'better', 'worse', 'indifferent' or 'incomparable' (see Client.compare)."""
        r = await self._call(self._stub.CompareOutcomes,
                             pb.CompareOutcomesRequest(session_id=session_id, a=list(a),
                                                       b=list(b)), session_id)
        return VERDICTS[r.verdict]

    async def status(self) -> pb.ServerStatus:
        status: pb.ServerStatus = await self._call(self._stub.GetServerStatus,
                                                   pb.GetServerStatusRequest())
        return status


class FleetStream:
    """One action stream shared by many robots' coroutines, which survives
    reconnections. `send` takes a robot's next update and returns its result; one
    robot's updates must be sent one after the other (each needs the answer to the one
    before), different robots' concurrently. When the stream breaks with a retryable
    code it reconnects after a backoff and resends every unanswered update: one the
    server applied but whose answer was lost carries the robot's current seq, so the
    server replays the stored answer. After `retries` failed reconnections in a row,
    every waiting `send` raises."""

    def __init__(self, client: AsyncClient, session_id: str, retries: int, backoff: float):
        self._client = client
        self._session = session_id
        self._retries = retries
        self._backoff = backoff
        self._pending: Dict[str, Tuple[Update, asyncio.Future[StreamResult]]] = {}
        self._queue: Optional[asyncio.Queue[Optional[pb.RobotUpdate]]] = None
        self._wake = asyncio.Event()
        self._task: Optional[asyncio.Task[None]] = None
        self._closed = False
        self.reconnects = 0

    async def __aenter__(self) -> FleetStream:
        self._task = asyncio.get_running_loop().create_task(self._run())
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def close(self) -> None:
        self._closed = True
        self._wake.set()
        if self._queue is not None:
            self._queue.put_nowait(None)
        if self._task is not None:
            await self._task
            self._task = None

    async def send(self, update: Update) -> StreamResult:
        if self._task is None:
            raise RuntimeError("use the FleetStream with `async with`")
        if update.robot_id in self._pending:
            raise ValueError(f"robot {update.robot_id!r} already has an update on the way: "
                             "its next step needs the answer to the previous one")
        future: asyncio.Future[StreamResult] = asyncio.get_running_loop().create_future()
        self._pending[update.robot_id] = (update, future)
        if self._queue is not None:
            self._queue.put_nowait(robot_update(self._session, update))
        self._wake.set()
        return await future

    async def _run(self) -> None:
        failures = 0
        while not self._closed:
            if not self._pending:
                self._wake.clear()
                await self._wake.wait()
                continue
            try:
                await self._one_stream()
                failures = 0
            except OpportuneError as e:
                if e.code not in RETRYABLE or failures >= self._retries:
                    self._fail_all(e)
                    failures = 0
                    continue
                failures += 1
                self.reconnects += 1
                await asyncio.sleep(self._backoff * min(2 ** failures, 20))

    async def _one_stream(self) -> None:
        """One stream until it breaks or the fleet closes: what is pending is sent
        first, then each update as `send` queues it."""
        queue: asyncio.Queue[Optional[pb.RobotUpdate]] = asyncio.Queue()
        for update, _ in self._pending.values():
            queue.put_nowait(robot_update(self._session, update))
        self._queue = queue

        async def requests() -> AsyncIterator[pb.RobotUpdate]:
            while True:
                item = await queue.get()
                if item is None:
                    return
                yield item
        try:
            call = self._client._stub.StreamActions(
                requests(), timeout=self._client._session_timeout,
                metadata=self._client._metadata(self._session))
            async for response in call:
                result = stream_result(response)
                waiting = self._pending.get(result.robot_id)
                if waiting is None or waiting[0].seq != result.seq:
                    continue  # the answer to a resent update already answered
                del self._pending[result.robot_id]
                if not waiting[1].done():
                    waiting[1].set_result(result)
                if self._closed and not self._pending:
                    queue.put_nowait(None)
        except grpc.RpcError as e:
            raise OpportuneError.from_grpc(e) from None
        finally:
            self._queue = None

    def _fail_all(self, error: OpportuneError) -> None:
        for _, future in self._pending.values():
            if not future.done():
                future.set_exception(error)
        self._pending.clear()
