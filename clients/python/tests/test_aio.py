"""The asyncio client against the real server: the same answers as the blocking one,
an async iterator over the action stream, and 64 robots' coroutines sharing one
FleetStream through a server kill and restart."""

import asyncio
import threading

import pytest

from opportune_client import AsyncClient, Client, OpportuneError, Update, running_example

PATH = [("x=2,y=4,battery=2", "north"), ("x=3,y=4,battery=1", "east"),
        ("x=3,y=4,battery=0", "north")]


async def create(client, spec="po2.pref"):
    return await client.create_session(
        AsyncClient.gridworld(running_example("cleaning-robot.grid")),
        running_example(spec), spec_name=spec)


def test_async_methods_answer_as_the_blocking_client(server):
    async def main():
        async with AsyncClient(server.target) as client:
            session = await create(client, "po1.pref")
            decision = (await client.act(session.id, "x=2,y=1,battery=4")).decision
            robot = await client.create_robot(session.id, "x=2,y=1,battery=4", robot_id="a1")
            assert [r.robot_id for r in await client.list_robots(session.id)] == ["a1"]
            verdict = await client.compare(session.id, ["B"], ["A"])
            with pytest.raises(OpportuneError) as stale:
                await client.act(session.id, "x=1,y=1,battery=3", robot="a1", seq=5)
            return session, decision, robot, verdict, stale.value
    session, decision, robot, verdict, stale = asyncio.run(main())
    with Client(server.target) as client:
        assert client.act(session.id, "x=2,y=1,battery=4").decision == decision
        assert client.get_robot(session.id, "a1") == robot
    assert (decision.rule, decision.action) == ("SASI", "west")
    assert verdict == "better"
    assert stale.reason == "SKIPPED_SEQUENCE" and stale.metadata["expected_seq"] == "1"


def test_async_creation_retried_with_its_request_id(server):
    async def main():
        async with AsyncClient(server.target) as client:
            session = await create(client)
            first = await client.create_robot(session.id, "x=2,y=3,battery=3",
                                              request_id="aio-retry")
            again = await client.create_robot(session.id, "x=2,y=3,battery=3",
                                              request_id="aio-retry")
            with pytest.raises(OpportuneError) as other:
                await client.create_robot(session.id, "x=2,y=1,battery=4",
                                          request_id="aio-retry")
            with pytest.raises(OpportuneError) as bad:
                await client.create_robot(session.id, "x=2,y=3,battery=3",
                                          request_id="x" * 129)
            return first, again, other.value, bad.value
    first, again, other, bad = asyncio.run(main())
    assert again == first and first.seq == 0 and first.robot_id.startswith("robot-")
    assert other.reason == "ROBOT_EXISTS"
    assert (bad.reason, bad.field) == ("BAD_REQUEST_ID", "request_id")


def test_async_lists_follow_the_pages(server):
    async def main():
        async with AsyncClient(server.target) as client:
            session = await create(client)
            ids = [f"a{i}" for i in range(9)]
            for r in ids:
                await client.create_robot(session.id, "x=2,y=1,battery=4", robot_id=r)
            listed = [r.robot_id for r in await client.list_robots(session.id, page_size=2)]
            robots = client.iter_robots(session.id, page_size=2)
            first = [(await anext(robots)).robot_id for _ in range(2)]
            await client.delete_robot(session.id, "a5")  # ahead of the cursor
            rest = [r.robot_id async for r in robots]
            other = await create(client)
            sessions = [s.id async for s in client.iter_sessions(page_size=1)]
            return ids, listed, first + rest, sorted([session.id, other.id]), sessions
    ids, listed, iterated, made, sessions = asyncio.run(main())
    assert listed == ids
    assert iterated == [r for r in ids if r != "a5"]
    assert sessions == made


def test_async_sessions_compute_probabilities_and_robots_choose_the_mode(server):
    async def main():
        async with AsyncClient(server.target) as client:
            session = await client.create_session(
                AsyncClient.gridworld(running_example("cleaning-robot.grid")),
                running_example("po2.pref"), mode="positive", probabilities=True,
                probability_epsilon=1e-3)
            fresh = (await client.act(session.id, "x=0,y=0,battery=2")).decision
            bettor = await client.create_robot(session.id, "x=0,y=0,battery=2",
                                               robot_id="b", mode="max-probability")
            return fresh, bettor
    fresh, bettor = asyncio.run(main())
    assert (fresh.rule, fresh.action) == ("SPI", "east")
    p = fresh.improvement_probability
    assert p is not None and p.lower <= 0.5 <= p.upper and p.upper - p.lower <= 1e-3
    assert bettor.decision.action == "north"
    assert bettor.decision.improvement_probability == p


def test_the_action_stream_is_an_async_iterator(server):
    async def main():
        async with AsyncClient(server.target) as client:
            session = await create(client)
            await client.create_robot(session.id, "x=2,y=3,battery=3", robot_id="it")

            async def updates():
                for seq, (state, action) in enumerate(PATH, start=1):
                    yield Update("it", seq, state, action)
                yield Update("it", 9, "x=3,y=4,battery=0", "north")  # skipped: an error
            return [r async for r in client.stream(session.id, updates())]
    results = asyncio.run(main())
    assert [r.seq for r in results] == [1, 2, 3, 9]
    assert all(r.error is None for r in results[:3])
    assert results[1].result.decision.secured == ["{D}"]
    assert results[3].error.reason == "SKIPPED_SEQUENCE"


def test_64_robots_share_one_stream_through_a_server_restart(persistent_server):
    server = persistent_server
    robots = [f"swarm-{i}" for i in range(64)]

    async def main():
        async with AsyncClient(server.target) as client:
            session = await create(client)
            await asyncio.gather(*(client.create_robot(session.id, "x=2,y=3,battery=3",
                                                       robot_id=r) for r in robots))
            answered_second = 0
            restart = None

            async with client.fleet_stream(session.id, backoff=0.05) as fleet:
                async def robot(robot_id):
                    nonlocal answered_second, restart
                    results = []
                    for seq, (state, action) in enumerate(PATH, start=1):
                        results.append(await fleet.send(Update(robot_id, seq, state, action)))
                        if seq == 2:
                            answered_second += 1
                            if answered_second == 32:  # half the fleet is past step 2
                                server.kill()
                                restart = threading.Timer(0.3, server.start,
                                                          kwargs={"port": server.port})
                                restart.start()
                    return results
                runs = await asyncio.gather(*(robot(r) for r in robots))
                reconnects = fleet.reconnects
            if restart:
                restart.join()
            final = await asyncio.gather(*(client.get_robot(session.id, r) for r in robots))
            return runs, reconnects, final
    runs, reconnects, final = asyncio.run(main())
    assert reconnects >= 1
    for results in runs:
        assert [r.error for r in results] == [None] * 3
        assert [r.seq for r in results] == [1, 2, 3]
        assert results[1].result.decision.secured == ["{D}"]
    # Every robot at its last update, each applied once (a resent update is replayed).
    assert [r.seq for r in final] == [3] * 64
    assert all(r.decision == runs[0][2].result.decision for r in final)
