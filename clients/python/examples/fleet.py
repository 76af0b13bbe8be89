#!/usr/bin/env python3
"""A simulated fleet on one session, as a fleet manager would start writing one:

    python3 fleet.py 127.0.0.1:50051 --robots 16 --steps 40
    python3 fleet.py 127.0.0.1:50051 --session s-... --steps 40   # resume a fleet

Each robot is a coroutine: it takes the server's action, moves by sampling the model
(the running example's, shipped with the package as JSON), and reports where it
landed on the fleet's one action stream (FleetStream). If the server restarts
meanwhile, the stream reconnects and resends what was not answered; the server
replays what it had applied, so no robot skips or repeats a step. With --session the
fleet resumes: every robot goes on from the step the server last acknowledged.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import sys
from typing import Dict, List, Optional, Tuple

from opportune_client import AsyncClient, FleetStream, Robot, Update, running_example

Transitions = List[Tuple[int, float]]


class World:
    """The labeled MDP the robots move in (the JSON model format, docs/formats.md)."""

    def __init__(self, text: str) -> None:
        model = json.loads(text)
        self.variables: List[str] = model["variables"]
        self.names: List[str] = [self.name(s["values"]) for s in model["states"]]
        self.index: Dict[str, int] = {n: i for i, n in enumerate(self.names)}
        self.choices: List[Dict[str, Transitions]] = [
            {c["action"]: [(t[0], t[1]) for t in c["transitions"]] for c in s["choices"]}
            for s in model["states"]]

    def name(self, values: List[int]) -> str:
        return ",".join(f"{v}={x}" for v, x in zip(self.variables, values))

    def move(self, state: str, action: str, rng: random.Random) -> str:
        transitions = self.choices[self.index[state.strip("()")]][action]
        successors = [t for t, _ in transitions]
        weights = [p for _, p in transitions]
        return self.names[rng.choices(successors, weights)[0]]


async def drive(fleet: FleetStream, world: World, robot: Robot, steps: int,
                rng: random.Random) -> str:
    decision, seq = robot.decision, robot.seq
    while seq < steps and decision.action:
        state = world.move(decision.state, decision.action, rng)
        seq += 1
        result = await fleet.send(Update(robot.robot_id, seq, state, decision.action))
        if result.error is not None:
            raise result.error
        assert result.result is not None
        decision = result.result.decision
    return f"{robot.robot_id}: {seq} steps, secured {decision.secured} ({decision.rule})"


async def main(target: str, robots: int, steps: int, session_id: Optional[str],
               seed: int) -> None:
    world = World(running_example("cleaning-robot.json"))
    rng = random.Random(seed)
    async with AsyncClient(target) as client:
        if session_id is None:
            session = await client.create_session(
                AsyncClient.gridworld(running_example("cleaning-robot.grid")),
                running_example("po2.pref"), spec_name="po2.pref", name="fleet example")
            session_id = session.id
            starts = [rng.choice(world.names) for _ in range(robots)]
            fleet_robots = await asyncio.gather(*(
                client.create_robot(session_id, s, robot_id=f"robot-{i}")
                for i, s in enumerate(starts)))
            print(f"session {session_id}: {robots} robots", flush=True)
        else:
            fleet_robots = await client.list_robots(session_id)
            print(f"session {session_id}: resuming {len(fleet_robots)} robots at "
                  f"{sorted({r.seq for r in fleet_robots})}", flush=True)
        async with client.fleet_stream(session_id, backoff=0.05) as fleet:
            reports = await asyncio.gather(*(
                drive(fleet, world, r, steps, random.Random(seed + i))
                for i, r in enumerate(fleet_robots)))
            reconnects = fleet.reconnects
        for line in reports:
            print(line)
        print(f"fleet done: {len(reports)} robots, {reconnects} reconnections", flush=True)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("target", help="HOST:PORT of an opportune-server")
    parser.add_argument("--robots", type=int, default=8)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--session", help="resume the robots of this session")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    try:
        asyncio.run(main(args.target, args.robots, args.steps, args.session, args.seed))
    except KeyboardInterrupt:
        sys.exit(130)
