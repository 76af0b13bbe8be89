"""The client's results and inputs: plain frozen dataclasses over the wire messages,
shared by the blocking Client and the asyncio AsyncClient, and the conversions."""

from __future__ import annotations

import dataclasses
import math
import re
from fractions import Fraction
from typing import Dict, List, Optional, Sequence

import grpc

from opportune_client._generated.opportune.v1 import opportune_pb2 as pb
from opportune_client.errors import OpportuneError

SESSION_HEADER = "x-opportune-session"
_ROUTABLE_SESSION_ID = re.compile(r"[A-Za-z0-9._-]{1,128}")

MODES: Dict[Optional[str], pb.Mode] = {
    None: pb.MODE_UNSPECIFIED,
    "almost-sure": pb.MODE_ALMOST_SURE_ONLY,
    "positive": pb.MODE_ALLOW_POSITIVE,
    # SASI, else the SPI action with the best probability of an improvement: the
    # session computes the probabilities it plays by.
    "max-probability": pb.MODE_MAX_PROBABILITY,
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


# The page size the list methods ask for by default: the server's maximum.
LIST_PAGE_SIZE = 1000


def next_page_token(sent: str, received: str) -> str:
    """The token of the next page ("" after the last), checked to move on: a server
    that answered a token with itself would make a list follow it forever."""
    if received and received == sent:
        raise OpportuneError(grpc.StatusCode.INTERNAL,
                             "the server answered a page token with itself")
    return received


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


def round_bound(x: float, up: bool, digits: int = 6) -> str:
    """`x` rounded down (or up) to `digits` places, exactly: a float is a dyadic
    rational, which Fraction holds without error, so a printed lower bound is never
    above the float it prints and an upper bound never below. Rounding to nearest
    ("%.6f") can cross the value: 1/6 would print as [0.166667, 0.166667]."""
    if math.isnan(x) or math.isinf(x):
        return str(x)
    scaled = Fraction(x) * 10**digits
    units = math.ceil(scaled) if up else math.floor(scaled)
    sign = "-" if units < 0 else ""
    whole, fraction = divmod(abs(units), 10**digits)
    return f"{sign}{whole}.{fraction:0{digits}d}" if digits > 0 else f"{sign}{whole}"


def format_bounds(lower: float, upper: float, digits: int = 6) -> str:
    """"[lower, upper]" rounded outward: the printed interval, read as exact decimals,
    contains the certified one, and so the value it certifies."""
    return f"[{round_bound(lower, False, digits)}, {round_bound(upper, True, digits)}]"


@dataclasses.dataclass(frozen=True)
class Probability:
    """A probability with certified bounds: the true value lies in [lower, upper].
    str() shows them rounded outward (format_bounds), so what is shown still holds."""
    lower: float
    upper: float

    @staticmethod
    def of(p: pb.ProbabilityBounds) -> Probability:
        return Probability(p.lower, p.upper)

    def __str__(self) -> str:
        return format_bounds(self.lower, self.upper)


@dataclasses.dataclass(frozen=True)
class Decision:
    """The executor's answer at one state (notes, section 6). `improvement_probability`
    is p*, the best probability of an improvement from here (None when the session
    computes no probabilities); `node_probabilities`, when asked for, p*_W per
    improvement target W, in the order of `improvement_targets`."""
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
    improvement_probability: Optional[Probability] = None
    node_probabilities: Dict[str, Probability] = dataclasses.field(default_factory=dict)

    @staticmethod
    def of(d: pb.Decision) -> Decision:
        best = (Probability.of(d.improvement_probability)
                if d.HasField("improvement_probability") else None)
        return Decision(d.state, d.automaton_state, _RULES.get(d.rule, "?"), d.action,
                        list(d.actions), d.aim, list(d.improvement_targets),
                        list(d.secured), d.node, d.improved, d.replanned, d.guaranteed,
                        d.possible, d.explanation, best,
                        {n.node: Probability.of(n.probability)
                         for n in d.node_probabilities})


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
    node_probabilities: bool = False  # the decision with p*_W per target node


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


def robot_update(session_id: str, u: Update) -> pb.RobotUpdate:
    return pb.RobotUpdate(session_id=session_id, robot_id=u.robot_id, seq=u.seq,
                          state=u.state, action=u.action, resync=u.resync,
                          with_node_probabilities=u.node_probabilities)


def session_request(model: pb.ModelSource, specification: str, spec_name: str, name: str,
                    mode: Optional[str], starts: Sequence[str], from_initial: bool,
                    probabilities: bool, node_probabilities: bool,
                    probability_epsilon: float) -> pb.CreateSessionRequest:
    """CreateSession's request; `probabilities` asks for p* in every decision (implied
    by mode "max-probability"), `node_probabilities` for p*_W on request, both
    certified to `probability_epsilon` (0: the server's 1e-6)."""
    return pb.CreateSessionRequest(
        model=model, specification=pb.Specification(text=specification, name=spec_name),
        options=pb.SessionOptions(mode=MODES[mode], starts=list(starts),
                                  plan_from_initial_states=from_initial,
                                  improvement_probabilities=probabilities,
                                  node_probabilities=node_probabilities,
                                  probability_epsilon=probability_epsilon),
        display_name=name)


def robot_request(session_id: str, state: str, robot_id: str, mode: Optional[str],
                  node_probabilities: bool, request_id: str = "") -> pb.CreateRobotRequest:
    return pb.CreateRobotRequest(session_id=session_id, robot_id=robot_id, state=state,
                                 mode=MODES[mode],
                                 with_node_probabilities=node_probabilities,
                                 request_id=request_id)


def action_request(session_id: str, state: str, robot: str, seq: int, action: str,
                   resync: bool, mode: Optional[str],
                   node_probabilities: bool) -> pb.GetActionRequest:
    return pb.GetActionRequest(session_id=session_id, robot_id=robot, seq=seq, state=state,
                               action=action, resync=resync, mode=MODES[mode],
                               with_node_probabilities=node_probabilities)
