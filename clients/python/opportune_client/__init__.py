"""Python client for the opportune planning service (opportune.v1.Planner).

    from opportune_client import Client, Update, running_example

    with Client("127.0.0.1:50051") as client:
        grid, po1 = running_example("cleaning-robot.grid"), running_example("po1.pref")
        session = client.create_session(Client.gridworld(grid), po1)
        robot = client.create_robot(session.id, "x=2,y=1,battery=4", robot_id="r1")
        print(robot.decision.rule, robot.decision.action, robot.decision.explanation)

`AsyncClient` (opportune_client.aio) has the same methods for asyncio code, an async
iterator over the action stream and `FleetStream`, one stream many robots share.
Errors are raised as OpportuneError with the gRPC code, the server's reason
(e.g. "STALE_SEQUENCE"), the field at fault, the field violations and the metadata
(e.g. expected_seq). The wheel carries stubs generated from the service's proto.
"""

from importlib import resources

from opportune_client.aio import AsyncClient, FleetStream
from opportune_client.client import Client, RobotStream
from opportune_client.errors import OpportuneError
from opportune_client.results import (ActionResult, Decision, Probability, Robot, Session,
                                      StreamResult, Update, format_bounds)


def running_example(name: str) -> str:
    """A file of the paper's running example, shipped with the package:
    "cleaning-robot.grid", "po1.pref" or "po2.pref"."""
    return resources.files("opportune_client.data").joinpath(name).read_text()


__all__ = [
    "ActionResult",
    "AsyncClient",
    "Client",
    "Decision",
    "FleetStream",
    "OpportuneError",
    "Probability",
    "Robot",
    "RobotStream",
    "Session",
    "StreamResult",
    "Update",
    "format_bounds",
    "running_example",
]
