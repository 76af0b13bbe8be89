// The TypeScript client against the real server (Node's test runner): create,
// on-demand actions, streams with resume after a restart, error details, tenants.
import { test } from "node:test";
import assert from "node:assert/strict";
import * as crypto from "crypto";
import * as fs from "fs";
import * as os from "os";
import * as path from "path";
import { spawn, ChildProcess } from "child_process";
import * as grpc from "@grpc/grpc-js";
import { Client, OpportuneError, StreamResult, formatBounds, runningExample } from "../dist";

const example = (name: "cleaning-robot.grid" | "po1.pref" | "po2.pref") => runningExample(name);

class Server {
  readonly dir = fs.mkdtempSync(path.join(os.tmpdir(), "opportune-ts-"));
  process!: ChildProcess;
  port = 0;
  constructor(private readonly args: string[]) {}

  get target() {
    return `127.0.0.1:${this.port}`;
  }

  async start(port = 0): Promise<void> {
    const portFile = path.join(this.dir, "ports");
    fs.rmSync(portFile, { force: true });
    const log = fs.openSync(path.join(this.dir, "server.log"), "a");
    this.process = spawn(
      process.env.OPPORTUNE_SERVER_BINARY!,
      [`--listen=127.0.0.1:${port}`, `--port-file=${portFile}`, "--metrics-listen=off",
        "--drain-linger-seconds=0", ...this.args],
      { stdio: ["ignore", "ignore", log] },
    );
    for (let i = 0; i < 600; ++i) {  // bounded: 30 s
      if (fs.existsSync(portFile)) {
        const line = fs.readFileSync(portFile, "utf8").split("\n").find((l) => l.startsWith("grpc "));
        this.port = Number(line!.split(" ")[1]);
        return;
      }
      if (this.process.exitCode !== null) throw new Error(`the server exited: ${this.process.exitCode}`);
      await new Promise((r) => setTimeout(r, 50));
    }
    throw new Error("the server did not listen within 30 s");
  }

  async stop(signal: NodeJS.Signals = "SIGTERM"): Promise<void> {
    if (this.process.exitCode !== null || this.process.signalCode !== null) return;
    const exited = new Promise((r) => this.process.once("exit", r));
    this.process.kill(signal);
    await Promise.race([exited, new Promise((r) => setTimeout(r, 20000).unref())]);
  }
}

async function withServer(args: string[], body: (s: Server) => Promise<void>) {
  const server = new Server(args);
  await server.start();
  try {
    await body(server);
  } finally {
    await server.stop();
  }
}

const createRunningExample = (client: Client, spec: "po1.pref" | "po2.pref" = "po1.pref", mode?: "positive") =>
  client.createSession(Client.gridworld(example("cleaning-robot.grid")), example(spec), { specName: spec, mode });

test("create a session and ask for actions", () =>
  withServer(["--store=memory"], async (server) => {
    const client = new Client(server.target);
    const fractions: number[] = [];
    const session = await client.createSession(Client.gridworld(example("cleaning-robot.grid")), example("po1.pref"), {
      mode: "positive",
      progress: (_phase, f) => fractions.push(f),
    });
    assert.match(session.id, /^s-/);
    assert.equal(session.modelStates, 125);
    assert.ok(session.nodes.includes("{B, E}"));
    assert.deepEqual(fractions, [...fractions].sort((a, b) => a - b));
    const full = (await client.act(session.id, "x=2,y=1,battery=4")).decision;
    assert.deepEqual([full.rule, full.action, full.secured], ["SASI", "west", ["{A}"]]);
    const low = (await client.act(session.id, "x=2,y=1,battery=2")).decision;
    assert.equal(low.rule, "SPI");
    assert.ok(low.actions.includes("west"));
    assert.equal(await client.compare(session.id, ["B"], ["A"]), "better");
    assert.equal(await client.compare(session.id, ["B"], ["E"]), "incomparable");
    assert.equal((await client.export(session.id, "hoa")).split("HOA: v1").length - 1, 3);
    client.close();
  }));

test("robot updates, replays and error details", () =>
  withServer(["--store=memory"], async (server) => {
    const client = new Client(server.target);
    const session = await createRunningExample(client, "po2.pref");
    const robot = await client.createRobot(session.id, "x=2,y=3,battery=3", "ts-robot");
    assert.deepEqual([robot.seq, robot.decision.rule, robot.decision.action], [0, "SASI", "north"]);
    const first = await client.act(session.id, "x=2,y=4,battery=2", { robot: "ts-robot", seq: 1, action: "north" });
    assert.equal(first.decision.action, "east");
    const second = await client.act(session.id, "x=3,y=4,battery=1", { robot: "ts-robot", seq: 2, action: "east" });
    assert.ok(second.decision.improved);
    assert.deepEqual(second.decision.secured, ["{D}"]);
    const again = await client.act(session.id, "x=3,y=4,battery=1", { robot: "ts-robot", seq: 2, action: "east" });
    assert.ok(again.replayed);
    assert.deepEqual(again.decision, second.decision);
    await assert.rejects(client.act(session.id, "x=3,y=4,battery=0", { robot: "ts-robot", seq: 9 }), (e: OpportuneError) => {
      assert.equal(e.code, grpc.status.FAILED_PRECONDITION);
      assert.equal(e.reason, "SKIPPED_SEQUENCE");
      assert.equal(e.field, "seq");
      assert.equal(e.metadata.expected_seq, "3");
      return true;
    });
    await assert.rejects(
      client.createSession(Client.gridworld("size 3 3\n"), "outcome A = F (a &\n", { specName: "broken.pref" }),
      (e: OpportuneError) => {
        assert.equal(e.code, grpc.status.INVALID_ARGUMENT);
        assert.equal(e.reason, "BAD_SPECIFICATION");
        assert.equal(e.field, "specification.text");
        assert.match(e.violations[0].description, /broken\.pref:1:/);
        return true;
      },
    );
    await assert.rejects(client.getSession("s-nope"), (e: OpportuneError) => e.reason === "SESSION_NOT_FOUND");
    client.close();
  }));

test("a creation retried with its request id answers the robot it made", () =>
  withServer(["--store=memory"], async (server) => {
    const client = new Client(server.target);
    const session = await createRunningExample(client, "po2.pref");
    const requestId = crypto.randomUUID();
    const first = await client.createRobot(session.id, "x=2,y=3,battery=3", "once", undefined, { requestId });
    // The reply was lost, say: the same creation again is the same robot.
    const again = await client.createRobot(session.id, "x=2,y=3,battery=3", "once", undefined, { requestId });
    assert.deepEqual(again, first);
    assert.deepEqual([again.robotId, again.seq, again.decision.action], ["once", 0, "north"]);
    // Without a robot id the server names the robot after the request id.
    const named = await client.createRobot(session.id, "x=2,y=3,battery=3", "", undefined, { requestId: "named-1" });
    assert.match(named.robotId, /^robot-/);
    assert.deepEqual(await client.createRobot(session.id, "x=2,y=3,battery=3", "", undefined, { requestId: "named-1" }), named);
    assert.notEqual((await client.createRobot(session.id, "x=2,y=3,battery=3")).robotId, named.robotId);
    assert.deepEqual((await client.listRobots(session.id)).length, 3);
    // Another creation under the same request id is no retry: ROBOT_EXISTS.
    for (const [robotId, id] of [["once", requestId], ["", "named-1"]]) {
      await assert.rejects(
        client.createRobot(session.id, "x=2,y=1,battery=4", robotId, undefined, { requestId: id }),
        (e: OpportuneError) => {
          assert.equal(e.code, grpc.status.ALREADY_EXISTS);
          assert.deepEqual([e.reason, e.field], ["ROBOT_EXISTS", "robot_id"]);
          return true;
        },
      );
    }
    // Nor once the robot has moved: its creation is over.
    await client.act(session.id, "x=2,y=4,battery=2", { robot: "once", seq: 1, action: "north" });
    await assert.rejects(
      client.createRobot(session.id, "x=2,y=3,battery=3", "once", undefined, { requestId }),
      (e: OpportuneError) => e.reason === "ROBOT_EXISTS",
    );
    await assert.rejects(
      client.createRobot(session.id, "x=2,y=3,battery=3", "", undefined, { requestId: "not an id!" }),
      (e: OpportuneError) => {
        assert.equal(e.code, grpc.status.INVALID_ARGUMENT);
        assert.deepEqual([e.reason, e.field], ["BAD_REQUEST_ID", "request_id"]);
        return true;
      },
    );
    client.close();
  }));

test("lists follow the pages and see robots come and go", () =>
  withServer(["--store=memory"], async (server) => {
    const client = new Client(server.target);
    const session = await createRunningExample(client);
    const ids = Array.from({ length: 13 }, (_, i) => `t${String(2 * i).padStart(2, "0")}`);
    for (const id of ids) await client.createRobot(session.id, "x=2,y=1,battery=4", id);
    assert.deepEqual((await client.listRobots(session.id, { pageSize: 3 })).map((r) => r.robotId), ids);
    assert.deepEqual((await client.listRobots(session.id)).map((r) => r.robotId), ids);
    // Lazily: each page is asked for when the last is used up.
    const robots = client.iterRobots(session.id, { pageSize: 3 });
    const seen: string[] = [];
    for await (const r of robots) {
      seen.push(r.robotId);
      if (seen.length === 3) {
        await client.createRobot(session.id, "x=2,y=1,battery=4", "t01"); // behind
        await client.createRobot(session.id, "x=2,y=1,battery=4", "t99"); // ahead
        await client.deleteRobot(session.id, "t10");
      }
    }
    assert.deepEqual(seen, [...ids.filter((id) => id !== "t10"), "t99"]);
    const other = await createRunningExample(client);
    const sessions = (await client.listSessions({ pageSize: 1 })).map((s) => s.id);
    assert.deepEqual(sessions, [session.id, other.id].sort());
    const iterated: string[] = [];
    for await (const s of client.iterSessions({ pageSize: 1 })) iterated.push(s.id);
    assert.deepEqual(iterated, sessions);
    await assert.rejects(client.listRobots(session.id, { pageSize: -1 }), (e: OpportuneError) => {
      assert.equal(e.code, grpc.status.INVALID_ARGUMENT);
      assert.equal(e.reason, "BAD_PAGE_SIZE");
      assert.equal(e.field, "page_size");
      return true;
    });
    client.close();
  }));

// p* and p*_W of the running example (1/6, 1/3, 2/3, 1/2) as formatBounds shows them,
// and the max-probability rationale, read back as exact decimals, contain the values.
test("the server's bounds as shown contain the exact values", () =>
  withServer(["--store=memory"], async (server) => {
    const client = new Client(server.target);
    const grid = Client.gridworld(example("cleaning-robot.grid"));
    const contains = (text: string, [p, q]: [bigint, bigint], what: string) => {
      const m = /\[([0-9.]+), ([0-9.]+)\]/.exec(text);
      assert.ok(m, `${what}: no interval in ${text}`);
      const [lo, hi] = [m[1], m[2]].map((t) => {
        const [whole, fraction = ""] = t.split(".");
        return { num: BigInt(whole + fraction), den: 10n ** BigInt(fraction.length) };
      });
      assert.ok(lo.num * q <= p * lo.den && p * hi.den <= hi.num * q, `${what}: ${text} excludes ${p}/${q}`);
    };
    const cases: [string, string, [bigint, bigint], Record<string, [bigint, bigint]>][] = [
      ["po1.pref", "x=4,y=0,battery=3", [1n, 6n], { "{B}": [1n, 6n] }],
      ["po1.pref", "x=2,y=1,battery=1", [1n, 3n], { "{B}": [1n, 3n] }],
      ["po2.pref", "x=2,y=1,battery=4", [1n, 1n], { "{B~C}": [2n, 3n], "{D}": [1n, 6n], "{F}": [1n, 2n] }],
    ];
    for (const [spec, state, best, perNode] of cases) {
      const session = await client.createSession(grid, example(spec as "po1.pref" | "po2.pref"), {
        mode: "max-probability",
        nodeProbabilities: true,
      });
      const d = (await client.act(session.id, state, { nodeProbabilities: true })).decision;
      contains(formatBounds(d.improvementProbability!), best, `${spec} ${state} p*`);
      if (d.explanation.includes("max-probability")) contains(d.explanation, best, `${spec} ${state} rationale`);
      assert.deepEqual(d.nodeProbabilities.map((n) => n.node).sort(), Object.keys(perNode).sort());
      for (const n of d.nodeProbabilities) contains(formatBounds(n.probability), perNode[n.node], `${spec} ${state} ${n.node}`);
    }
    client.close();
  }));

test("max-probability sessions carry certified probabilities", () =>
  withServer(["--store=memory"], async (server) => {
    const client = new Client(server.target);
    const grid = Client.gridworld(example("cleaning-robot.grid"));
    const session = await client.createSession(grid, example("po2.pref"), {
      mode: "max-probability",
      nodeProbabilities: true,
    });
    // PO2 at (0,0,2): qualitative SPI goes east; north improves with probability 1/2,
    // the best there is (the README's table).
    const d = (await client.act(session.id, "x=0,y=0,battery=2", { nodeProbabilities: true })).decision;
    assert.deepEqual([d.rule, d.action], ["SPI", "north"]);
    const p = d.improvementProbability!;
    assert.ok(p.lower <= 0.5 && 0.5 <= p.upper && p.upper - p.lower <= 1e-6, JSON.stringify(p));
    assert.match(d.explanation, /probability in \[0\.500000, 0\.500000\]/);
    assert.deepEqual(d.nodeProbabilities.map((n) => n.node), d.improvementTargets);
    assert.ok(d.nodeProbabilities.every((n) => n.probability.lower <= n.probability.upper && n.probability.lower <= p.upper));
    const plain = (await client.act(session.id, "x=0,y=0,battery=2")).decision;
    assert.deepEqual([plain.nodeProbabilities, plain.improvementProbability], [[], p]);
    const robot = await client.createRobot(session.id, "x=0,y=0,battery=2", "bettor", undefined, { nodeProbabilities: true });
    assert.deepEqual(robot.decision.nodeProbabilities, d.nodeProbabilities);
    const moved: StreamResult[] = [];
    for await (const r of client.stream(session.id, [
      { robotId: "bettor", seq: 1, state: "x=0,y=1,battery=1", action: "north", nodeProbabilities: true },
    ])) {
      moved.push(r);
    }
    assert.equal(moved[0].error, undefined);
    const next = moved[0].result!.decision;
    assert.ok(next.improvementProbability);
    assert.deepEqual(next.nodeProbabilities.map((n) => n.node), next.improvementTargets);

    const qualitative = await client.createSession(grid, example("po2.pref"), { mode: "positive" });
    const q = (await client.act(qualitative.id, "x=0,y=0,battery=2")).decision;
    assert.deepEqual([q.action, q.improvementProbability], ["east", undefined]);
    await assert.rejects(
      client.createRobot(qualitative.id, "x=0,y=0,battery=2", "", "max-probability"),
      (e: OpportuneError) => e.reason === "PROBABILITIES_NOT_COMPUTED" && e.field === "mode",
    );
    await assert.rejects(
      client.act(qualitative.id, "x=0,y=0,battery=2", { nodeProbabilities: true }),
      (e: OpportuneError) => e.reason === "NODE_PROBABILITIES_NOT_COMPUTED",
    );
    await assert.rejects(
      client.createSession(grid, example("po2.pref"), { probabilities: true, probabilityEpsilon: 0.5 }),
      (e: OpportuneError) => e.field === "options.probability_epsilon",
    );
    client.close();
  }));

test("the stream yields results and errors in order", () =>
  withServer(["--store=memory"], async (server) => {
    const client = new Client(server.target);
    const session = await createRunningExample(client);
    await client.createRobot(session.id, "2,1,4", "s");
    const results = [];
    for await (const r of client.stream(session.id, [
      { robotId: "s", seq: 1, state: "x=1,y=1,battery=3", action: "west" },
      { robotId: "s", seq: 5, state: "x=0,y=1,battery=2" },
      { robotId: "s", seq: 2, state: "x=0,y=1,battery=2", action: "west" },
    ])) {
      results.push(r);
    }
    assert.deepEqual(results.map((r) => r.seq), [1, 5, 2]);
    assert.equal(results[0].result!.decision.state, "(x=1,y=1,battery=3)");
    assert.equal(results[1].error!.reason, "SKIPPED_SEQUENCE");
    assert.equal(results[2].result!.seq, 2);
    client.close();
  }));

test("batched streams answer per update and refuse oversized batches", () =>
  withServer(["--store=memory", "--max-batch-updates=4"], async (server) => {
    const client = new Client(server.target);
    const session = await createRunningExample(client);
    await client.createRobot(session.id, "2,1,4", "b1");
    await client.createRobot(session.id, "2,1,4", "b2");
    const tooMany = Array(5).fill({ robotId: "b1", seq: 2, state: "x=0,y=1,battery=2", action: "west" });
    const answers: StreamResult[][] = [];
    for await (const a of client.streamBatches(session.id, [
      [
        { robotId: "b1", seq: 1, state: "x=1,y=1,battery=3", action: "west" },
        { robotId: "nobody", seq: 1, state: "x=1,y=1,battery=3", action: "west" },
        { robotId: "b2", seq: 1, state: "x=1,y=1,battery=3", action: "west" },
      ],
      tooMany,
      [{ robotId: "b1", seq: 2, state: "x=0,y=1,battery=2", action: "west" }],
    ])) {
      answers.push(a);
    }
    assert.deepEqual(answers.map((a) => a.length), [3, 5, 1]);
    assert.deepEqual(answers[0].map((r) => r.robotId), ["b1", "nobody", "b2"]);
    assert.equal(answers[0][0].result!.decision.state, "(x=1,y=1,battery=3)");
    assert.equal(answers[0][1].error!.reason, "ROBOT_NOT_FOUND");
    assert.ok(answers[1].every((r) => r.error!.reason === "BATCH_TOO_LARGE"));
    assert.equal(answers[2][0].result!.seq, 2);
    assert.equal((await client.getRobot(session.id, "b1")).seq, 2);
    client.close();
  }));

test("a robot stream resumes after the server is killed and restarted", async () => {
  const server = new Server([`--store=sqlite:${path.join(fs.mkdtempSync(path.join(os.tmpdir(), "ts-db-")), "s.db")}`]);
  await server.start();
  try {
    const client = new Client(server.target);
    const session = await createRunningExample(client, "po2.pref");
    const robots = ["f0", "f1", "f2"];
    for (const r of robots) await client.createRobot(session.id, "x=2,y=3,battery=3", r);
    const stream = client.robotStream(session.id, 20, 50);
    const path_: Array<[string, string]> = [
      ["x=2,y=4,battery=2", "north"],
      ["x=3,y=4,battery=1", "east"],
    ];
    for (let seq = 1; seq <= path_.length; ++seq) {
      // Before the second step the server dies; it comes back (same port, same store)
      // while the stream is already retrying.
      let restarted: Promise<void> = Promise.resolve();
      if (seq === 2) {
        const port = server.port;
        await server.stop("SIGKILL");
        restarted = new Promise((r) => setTimeout(r, 300)).then(() => server.start(port));
      }
      const [state, action] = path_[seq - 1];
      const results = await stream.send(robots.map((robotId) => ({ robotId, seq, state, action })));
      await restarted;
      assert.ok(results.every((r) => !r.error), JSON.stringify(results.map((r) => r.error?.message)));
      assert.deepEqual(results.map((r) => r.result!.seq), robots.map(() => seq));
    }
    assert.ok(stream.reconnects >= 1);
    for (const r of robots) {
      const robot = await client.getRobot(session.id, r);
      assert.equal(robot.seq, 2);
      assert.deepEqual(robot.decision.secured, ["{D}"]);
    }
    client.close();
  } finally {
    await server.stop();
  }
});

test("uploads are deduplicated and tokens map to tenants", async () => {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), "ts-tokens-"));
  fs.writeFileSync(path.join(dir, "tokens"), "ts-token typescript\n");
  await withServer(["--store=memory", `--tokens=${path.join(dir, "tokens")}`], async (server) => {
    const anonymous = new Client(server.target);
    await assert.rejects(anonymous.listSessions(), (e: OpportuneError) => e.code === grpc.status.UNAUTHENTICATED);
    anonymous.close();
    const client = new Client(server.target, { token: "ts-token" });
    const data = Buffer.from(example("cleaning-robot.grid") + "\n# padding\n".repeat(100000));
    const first = await client.upload(data, 64 << 10);
    assert.equal(first.deduplicated, false);
    assert.equal(first.size, data.length);
    assert.equal((await client.upload(data)).deduplicated, true);
    const session = await client.createSession({ gridworld: { blobSha256: first.sha256 } }, example("po1.pref"));
    assert.equal(session.tenant, "typescript");
    assert.equal(session.modelStates, 125);
    client.close();
  });
});
