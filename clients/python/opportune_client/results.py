"""The client's results and inputs: plain frozen dataclasses over the wire messages,
shared by the blocking Client and the asyncio AsyncClient, and the conversions."""

from __future__ import annotations

import dataclasses
import re
from typing import Dict, Iterable, List, Optional

from opportune_client._generated.opportune.v1 import opportune_pb2 as pb
from opportune_client.errors import OpportuneError

SESSION_HEADER = "x-opportune-session"
_ROUTABLE_SESSION_ID = re.compile(r"[A-Za-z0-9._-]{1,128}")

MODES: Dict[Optional[str], pb.Mode] = {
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
FORMATS: Dict[str, pb.ExportFormat] = {
    "dot": pb.EXPORT_FORMAT_DOT,
    "graph": pb.EXPORT_FORMAT_GRAPH,
    "json": pb.EXPORT_FORMAT_JSON,
    "hoa": pb.EXPORT_FORMAT_HOA,
}
VERDICTS = {
    pb.VERDICT_BETTER: "better",
    pb.VERDICT_WORSE: "worse",
    pb.VERDICT_INDIFFERENT: "indifferent",
    pb.VERDICT_INCOMPARABLE: "incomparable",
}


def call_metadata(token: Optional[str], session_id: str = "") -> List[tuple[str, str]]:
    """The call's metadata: the bearer token, and the session header proxies route by.
    Only ids a session can have are sent: a longer one, or bytes a header cannot carry,
    would make the transport refuse the call instead of the server answering."""
    metadata = []
    if token:
        metadata.append(("authorization", f"Bearer {token}"))
    if session_id and _ROUTABLE_SESSION_ID.fullmatch(session_id):
        metadata.append((SESSION_HEADER, session_id))
    return metadata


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
    def of(d: pb.Decision) -> Decision:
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
    def of(a: pb.ActionResponse) -> ActionResult:
        return ActionResult(a.session_id, a.robot_id, a.seq, Decision.of(a.decision),
                            a.replayed)


@dataclasses.dataclass(frozen=True)
class Robot:
    session_id: str
    robot_id: str
    seq: int
    decision: Decision

    @staticmethod
    def of(r: pb.Robot) -> Robot:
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
    def of(s: pb.Session) -> Session:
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


def stream_result(r: pb.StreamActionsResponse) -> StreamResult:
    if r.HasField("error"):
        return StreamResult(r.robot_id, r.seq, None, OpportuneError.from_rpc_status(r.error))
    return StreamResult(r.robot_id, r.seq, ActionResult.of(r.action), None)


def robot_updates(session_id: str, updates: Iterable[Update]) -> List[pb.RobotUpdate]:
    return [pb.RobotUpdate(session_id=session_id, robot_id=u.robot_id, seq=u.seq,
                           state=u.state, action=u.action, resync=u.resync)
            for u in updates]


def robot_update(session_id: str, u: Update) -> pb.RobotUpdate:
    return pb.RobotUpdate(session_id=session_id, robot_id=u.robot_id, seq=u.seq,
                          state=u.state, action=u.action, resync=u.resync)
