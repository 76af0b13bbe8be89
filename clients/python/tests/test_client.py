"""The Python client against the real server: create, on-demand actions, streams with
resume, error details, uploads, tenants."""

import threading
import uuid

import grpc
import pytest

from conftest import read_example
from opportune_client import Client, OpportuneError, Update


def running_example(client, spec="po1.pref", **options):
    return client.create_session(Client.gridworld(read_example("cleaning-robot.grid")),
                                 read_example(spec), spec_name=spec, **options)


def test_create_session_and_ask_for_actions(server):
    phases = []
    with Client(server.target) as client:
        session = running_example(client, mode="positive",
                                  progress=lambda phase, f: phases.append((phase, f)))
        assert session.id.startswith("s-")
        assert session.model_states == 125
        assert session.nodes[0] == "nothing satisfied"
        assert "{B, E}" in session.nodes
        assert phases and phases[-1][1] == pytest.approx(1.0)
        assert [f for _, f in phases] == sorted(f for _, f in phases)
        # The paper's claims at (2,1) (notes, section 7), as the C++ tests have them.
        full = client.act(session.id, "x=2,y=1,battery=4").decision
        assert (full.rule, full.action, full.secured) == ("SASI", "west", ["{A}"])
        low = client.act(session.id, "x=2,y=1,battery=2").decision
        assert low.rule == "SPI"
        assert "west" in low.actions
        assert low.secured == ["nothing satisfied"]
        assert client.compare(session.id, ["B"], ["A"]) == "better"
        assert client.compare(session.id, ["B"], ["E"]) == "incomparable"
        assert "digraph" in client.export(session.id, "graph")
        assert client.export(session.id, "hoa").count("HOA: v1") == 3


def test_robot_updates_with_sequence_numbers_and_replays(server):
    with Client(server.target) as client:
        session = running_example(client, "po2.pref")
        robot = client.create_robot(session.id, "x=2,y=3,battery=3", robot_id="py-robot")
        assert (robot.seq, robot.decision.rule, robot.decision.action) == (0, "SASI", "north")
        first = client.act(session.id, "x=2,y=4,battery=2", robot="py-robot", seq=1,
                           action="north")
        assert (first.seq, first.decision.action) == (1, "east")
        second = client.act(session.id, "x=3,y=4,battery=1", robot="py-robot", seq=2,
                            action="east")
        assert second.decision.improved and second.decision.secured == ["{D}"]
        again = client.act(session.id, "x=3,y=4,battery=1", robot="py-robot", seq=2,
                           action="east")
        assert again.replayed and again.decision == second.decision
        assert client.get_robot(session.id, "py-robot").seq == 2
        assert [r.robot_id for r in client.list_robots(session.id)] == ["py-robot"]


def test_errors_carry_code_reason_field_and_metadata(server):
    with Client(server.target) as client:
        session = running_example(client)
        client.create_robot(session.id, "2,1,4", robot_id="r")
        with pytest.raises(OpportuneError) as stale:
            client.act(session.id, "1,1,3", robot="r", seq=4)
        e = stale.value
        assert e.code == grpc.StatusCode.FAILED_PRECONDITION
        assert e.reason == "SKIPPED_SEQUENCE"
        assert e.field == "seq"
        assert e.metadata["expected_seq"] == "1"
        with pytest.raises(OpportuneError) as bad:
            client.create_session(Client.gridworld("size 3 3\n"), "outcome A = F (a &\n",
                                  spec_name="broken.pref")
        assert bad.value.code == grpc.StatusCode.INVALID_ARGUMENT
        assert bad.value.reason == "BAD_SPECIFICATION"
        assert bad.value.violations[0][0] == "specification.text"
        assert "broken.pref:1:" in bad.value.violations[0][1]
        with pytest.raises(OpportuneError) as missing:
            client.get_session("s-nope")
        assert missing.value.code == grpc.StatusCode.NOT_FOUND
        assert missing.value.reason == "SESSION_NOT_FOUND"
        v = client.validate_specification("outcome A = F a\nB > A\n", "v.pref")
        assert not v.valid and v.line == 2


def test_a_creation_retried_with_its_request_id_answers_the_robot_it_made(server):
    with Client(server.target) as client:
        session = running_example(client, "po2.pref")
        request_id = str(uuid.uuid4())
        first = client.create_robot(session.id, "x=2,y=3,battery=3", robot_id="once",
                                    request_id=request_id)
        again = client.create_robot(session.id, "x=2,y=3,battery=3", robot_id="once",
                                    request_id=request_id)  # the reply was lost, say
        assert again == first and again.seq == 0 and again.decision.action == "north"
        assert [r.robot_id for r in client.list_robots(session.id)] == ["once"]
        # Without a robot_id the server names the robot after the request_id.
        named = client.create_robot(session.id, "x=2,y=3,battery=3", request_id="named-1")
        assert named.robot_id.startswith("robot-")
        assert client.create_robot(session.id, "x=2,y=3,battery=3",
                                   request_id="named-1") == named
        assert client.create_robot(session.id, "x=2,y=3,battery=3").robot_id != \
            named.robot_id
        # Another creation under the same request_id is no retry: ROBOT_EXISTS.
        for robot_id in ("once", ""):
            with pytest.raises(OpportuneError) as other:
                client.create_robot(session.id, "x=2,y=1,battery=4", robot_id=robot_id,
                                    request_id=request_id if robot_id else "named-1")
            assert other.value.code == grpc.StatusCode.ALREADY_EXISTS
            assert (other.value.reason, other.value.field) == ("ROBOT_EXISTS", "robot_id")
        # Nor once the robot has moved: its creation is over.
        client.act(session.id, "x=2,y=4,battery=2", robot="once", seq=1, action="north")
        with pytest.raises(OpportuneError) as moved:
            client.create_robot(session.id, "x=2,y=3,battery=3", robot_id="once",
                                request_id=request_id)
        assert moved.value.reason == "ROBOT_EXISTS"
        with pytest.raises(OpportuneError) as bad:
            client.create_robot(session.id, "x=2,y=3,battery=3", request_id="not an id!")
        assert bad.value.code == grpc.StatusCode.INVALID_ARGUMENT
        assert (bad.value.reason, bad.value.field) == ("BAD_REQUEST_ID", "request_id")


def test_stream_yields_results_and_errors_in_order(server):
    with Client(server.target) as client:
        session = running_example(client)
        client.create_robot(session.id, "2,1,4", robot_id="s")
        results = list(client.stream(session.id, [
            Update("s", 1, "x=1,y=1,battery=3", "west"),
            Update("s", 5, "x=0,y=1,battery=2"),        # skips ahead: an error, not the end
            Update("s", 2, "x=0,y=1,battery=2", "west"),
        ]))
        assert [r.seq for r in results] == [1, 5, 2]
        assert results[0].result.decision.state == "(x=1,y=1,battery=3)"
        assert results[1].error.reason == "SKIPPED_SEQUENCE"
        assert results[2].result.seq == 2


def test_stream_batches_answer_per_update_and_refuse_oversized_batches(server):
    with Client(server.target) as client:
        session = running_example(client)
        for r in ("b1", "b2"):
            client.create_robot(session.id, "2,1,4", robot_id=r)
        too_many = [Update("b1", 2, "x=0,y=1,battery=2", "west")] * 1025
        answers = list(client.stream_batches(session.id, [
            [Update("b1", 1, "x=1,y=1,battery=3", "west"),
             Update("nobody", 1, "x=1,y=1,battery=3", "west"),  # an error in the middle
             Update("b2", 1, "x=1,y=1,battery=3", "west")],
            too_many,                                           # refused whole
            [Update("b1", 2, "x=0,y=1,battery=2", "west")],
        ]))
        assert [len(a) for a in answers] == [3, 1025, 1]
        first, refused, last = answers
        assert [r.robot_id for r in first] == ["b1", "nobody", "b2"]
        assert first[0].result.decision.state == "(x=1,y=1,battery=3)"
        assert first[1].error.reason == "ROBOT_NOT_FOUND"
        assert first[2].result.seq == 1
        assert all(r.error.reason == "BATCH_TOO_LARGE" for r in refused)
        assert last[0].result.seq == 2 and not last[0].result.replayed
        assert client.get_robot(session.id, "b1").seq == 2


def test_robot_stream_resumes_after_a_server_restart(persistent_server):
    server = persistent_server
    with Client(server.target) as client:
        session = running_example(client, "po2.pref")
        robots = [f"fleet-{i}" for i in range(4)]
        for r in robots:
            client.create_robot(session.id, "x=2,y=3,battery=3", robot_id=r)
        stream = client.robot_stream(session.id, backoff=0.05)
        path = [("x=2,y=4,battery=2", "north"), ("x=3,y=4,battery=1", "east"),
                ("x=3,y=4,battery=0", "north")]
        for seq, (state, action) in enumerate(path, start=1):
            restart = None
            if seq == 2:  # the server dies; it comes back (same port and store) while
                server.kill()  # the stream is already retrying
                restart = threading.Timer(0.3, server.start, kwargs={"port": server.port})
                restart.start()
            results = stream.send([Update(r, seq, state, action) for r in robots])
            if restart:
                restart.join()
            assert all(x.error is None for x in results), [x.error for x in results]
            assert [x.result.seq for x in results] == [seq] * len(robots)
        assert stream.reconnects >= 1
        for r in robots:
            robot = client.get_robot(session.id, r)
            assert robot.seq == 3
            assert robot.decision.secured == ["{D}"]


def test_uploads_are_chunked_and_deduplicated(server):
    with Client(server.target) as client:
        text = read_example("cleaning-robot.grid").encode() + b"\n# padding\n" * 100000
        first = client.upload(text, chunk=64 << 10)
        assert not first["deduplicated"] and first["size"] == len(text)
        assert client.upload(text)["deduplicated"]
        from opportune_client._generated.opportune.v1 import opportune_pb2 as pb
        model = pb.ModelSource(gridworld=pb.Content(blob_sha256=first["sha256"]))
        session = client.create_session(model, read_example("po1.pref"))
        assert session.model_states == 125


def test_lists_follow_the_pages_and_see_robots_come_and_go(server):
    with Client(server.target) as client:
        session = running_example(client)
        ids = [f"r{i:02d}" for i in range(0, 50, 2)]  # 25 robots
        for r in ids:
            client.create_robot(session.id, "x=2,y=1,battery=4", robot_id=r)
        assert [r.robot_id for r in client.list_robots(session.id, page_size=4)] == ids
        assert [r.robot_id for r in client.list_robots(session.id)] == ids
        # Lazily: each page is asked for when the last is used up, so robots added or
        # deleted ahead of the last page are seen as they are then.
        robots = client.iter_robots(session.id, page_size=4)
        first = [next(robots).robot_id for _ in range(4)]
        assert first == ids[:4]
        client.create_robot(session.id, "x=2,y=1,battery=4", robot_id="r01")  # behind
        client.create_robot(session.id, "x=2,y=1,battery=4", robot_id="r99")  # ahead
        client.delete_robot(session.id, "r20")
        rest = [r.robot_id for r in robots]
        assert first + rest == [r for r in ids if r != "r20"] + ["r99"]
        others = [running_example(client).id for _ in range(2)]
        assert ([s.id for s in client.list_sessions(page_size=1)] ==
                sorted([session.id, *others]))
        assert [s.id for s in client.iter_sessions(page_size=2)] == sorted([session.id, *others])
        with pytest.raises(OpportuneError) as e:
            client.list_robots(session.id, page_size=-1)
        assert (e.value.code, e.value.reason, e.value.field) == (
            grpc.StatusCode.INVALID_ARGUMENT, "BAD_PAGE_SIZE", "page_size")


def test_tokens_and_tenants(secured_server):
    with Client(secured_server.target) as anonymous:
        with pytest.raises(OpportuneError) as e:
            anonymous.list_sessions()
        assert e.value.code == grpc.StatusCode.UNAUTHENTICATED
    with Client(secured_server.target, token="py-token") as client:
        session = running_example(client)
        assert session.tenant == "python"
        assert [s.id for s in client.list_sessions()] == [session.id]


def test_max_probability_sessions_carry_certified_probabilities(server):
    with Client(server.target) as client:
        session = running_example(client, "po2.pref", mode="max-probability",
                                  node_probabilities=True)
        # PO2 at (0,0,2): the qualitative SPI action is east; north improves with
        # probability 1/2, the best there is (README's table).
        d = client.act(session.id, "x=0,y=0,battery=2", node_probabilities=True).decision
        assert (d.rule, d.action) == ("SPI", "north")
        p = d.improvement_probability
        assert p is not None and p.lower <= 0.5 <= p.upper and p.upper - p.lower <= 1e-6
        assert "probability in [0.500000, 0.500000]" in d.explanation
        assert list(d.node_probabilities) == d.improvement_targets
        assert all(w.lower <= w.upper and w.lower <= p.upper
                   for w in d.node_probabilities.values())
        plain = client.act(session.id, "x=0,y=0,battery=2").decision
        assert plain.node_probabilities == {} and plain.improvement_probability == p
        robot = client.create_robot(session.id, "x=0,y=0,battery=2", robot_id="bettor",
                                    node_probabilities=True)
        assert robot.decision.node_probabilities == d.node_probabilities
        [moved] = list(client.stream(session.id, [
            Update("bettor", 1, "x=0,y=1,battery=1", "north", node_probabilities=True)]))
        assert moved.error is None, moved.error
        decision = moved.result.decision
        assert decision.improvement_probability is not None
        assert list(decision.node_probabilities) == decision.improvement_targets

        qualitative = running_example(client, "po2.pref", mode="positive")
        q = client.act(qualitative.id, "x=0,y=0,battery=2").decision
        assert (q.action, q.improvement_probability) == ("east", None)
        with pytest.raises(OpportuneError) as no_mode:
            client.create_robot(qualitative.id, "x=0,y=0,battery=2", mode="max-probability")
        assert (no_mode.value.reason, no_mode.value.field) == ("PROBABILITIES_NOT_COMPUTED",
                                                               "mode")
        with pytest.raises(OpportuneError) as no_nodes:
            client.act(qualitative.id, "x=0,y=0,battery=2", node_probabilities=True)
        assert no_nodes.value.reason == "NODE_PROBABILITIES_NOT_COMPUTED"
        with pytest.raises(OpportuneError) as bad:
            running_example(client, "po2.pref", probabilities=True, probability_epsilon=0.5)
        assert bad.value.field == "options.probability_epsilon"
