"""Python client for the opportune planning service (opportune.v1.Planner).

    from opportune_client import Client, Update

    with Client("127.0.0.1:50051", token="...") as client:
        session = client.create_session(Client.gridworld(open("robot.grid").read()),
                                        open("po1.pref").read())
        robot = client.create_robot(session.id, "x=2,y=1,battery=4", robot_id="r1")
        result = client.act(session.id, "x=1,y=1,battery=3", robot="r1", seq=1,
                            action=robot.decision.action)
        print(result.decision.rule, result.decision.action, result.decision.explanation)

Errors are raised as OpportuneError with the gRPC code, the server's reason
(e.g. "STALE_SEQUENCE"), the field at fault, the field violations and the metadata
(e.g. expected_seq). Stubs are generated at build time by Debian's protoc and
grpc_python_plugin (see clients/python/README.md).
"""

from opportune_client.client import (
    ActionResult,
    Client,
    Decision,
    OpportuneError,
    Robot,
    RobotStream,
    Session,
    StreamResult,
    Update,
)

__all__ = [
    "ActionResult",
    "Client",
    "Decision",
    "OpportuneError",
    "Robot",
    "RobotStream",
    "Session",
    "StreamResult",
    "Update",
]
