#!/usr/bin/env python3
"""Plans the paper's running example through an opportune-server.

    clients/python/examples/plan_running_example.py 127.0.0.1:50051

Creates a PO2 session for the cleaning robot, asks what to do from (2,1) and (2,3),
then walks one robot along the server's advice, printing each decision and why.
"""

from __future__ import annotations

import os
import sys

from opportune_client import Client, Update, running_example


def main(target: str) -> None:
    with Client(target, token=os.environ.get("OPPORTUNE_TOKEN")) as client:
        session = client.create_session(
            Client.gridworld(running_example("cleaning-robot.grid")), running_example("po2.pref"),
            spec_name="po2.pref", name="running example (Python)",
            progress=lambda phase, f: print(f"  {f:4.0%} {phase}", file=sys.stderr))
        print(f"session {session.id}: {session.model_states} model states, "
              f"{session.product_states} product states, nodes {session.nodes}")
        for state in ("x=2,y=1,battery=4", "x=2,y=3,battery=3"):
            d = client.act(session.id, state).decision
            print(f"at {d.state}: {d.rule}, do {d.action} (allowed {d.actions}); "
                  f"secured {d.secured}; {d.explanation}")
        robot = client.create_robot(session.id, "x=2,y=3,battery=3", robot_id="py-demo")
        decision = robot.decision
        # The robot moves where the server's action takes it; the moves of this short
        # walk are deterministic in the example's world.
        moves = {("(x=2,y=3,battery=3)", "north"): "x=2,y=4,battery=2",
                 ("(x=2,y=4,battery=2)", "east"): "x=3,y=4,battery=1"}
        stream = client.robot_stream(session.id)
        for seq in (1, 2):
            state = moves[(decision.state, decision.action)]
            result = stream.send([Update("py-demo", seq, state, decision.action)])[0]
            if result.result is None:
                raise SystemExit(f"step {seq} failed: {result.error}")
            decision = result.result.decision
            print(f"step {seq}: at {decision.state}, {decision.rule}, do {decision.action}"
                  f"{' (improved!)' if decision.improved else ''}; secured {decision.secured}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "127.0.0.1:50051")
