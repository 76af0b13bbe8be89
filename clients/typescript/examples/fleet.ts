// A simulated fleet on one session, as a fleet manager would start writing one:
//   node fleet.js 127.0.0.1:50051 [robots] [steps] [session-to-resume]
// Every tick each robot takes the server's action, moves by sampling the model (the
// running example's, shipped with the package as JSON), and all robots report where
// they landed on one action stream (RobotStream). If the server restarts meanwhile,
// the stream reconnects and resends what was not answered; the server replays what it
// had applied, so no robot skips or repeats a step. Given a session, the fleet
// resumes: every robot goes on from the step the server last acknowledged.
import { Client, Decision, Robot, runningExample } from "opportune-client";

interface JsonModel {
  variables: string[];
  states: Array<{ values: number[]; choices: Array<{ action: string; transitions: Array<[number, number]> }> }>;
}

class World {
  readonly names: string[];
  private readonly index = new Map<string, number>();
  constructor(private readonly model: JsonModel) {
    this.names = model.states.map((s) => s.values.map((v, i) => `${model.variables[i]}=${v}`).join(","));
    this.names.forEach((n, i) => this.index.set(n, i));
  }
  move(state: string, action: string, random: () => number): string {
    const s = this.model.states[this.index.get(state.replace(/[()]/g, ""))!];
    const choice = s.choices.find((c) => c.action === action);
    if (!choice) throw new Error(`no action ${action} at ${state}`);
    let u = random();
    for (const [successor, p] of choice.transitions) {
      if ((u -= p) <= 0) return this.names[successor];
    }
    return this.names[choice.transitions[choice.transitions.length - 1][0]];
  }
}

// A seeded generator (mulberry32): runs can be repeated.
const seeded = (seed: number) => () => {
  seed = (seed + 0x6d2b79f5) | 0;
  let t = Math.imul(seed ^ (seed >>> 15), 1 | seed);
  t = (t + Math.imul(t ^ (t >>> 7), 61 | t)) ^ t;
  return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
};

async function main(target: string, robots: number, steps: number, resume?: string): Promise<void> {
  const world = new World(JSON.parse(runningExample("cleaning-robot.json")) as JsonModel);
  const random = seeded(1);
  const client = new Client(target);
  try {
    let sessionId: string;
    let fleet: Robot[];
    if (resume) {
      sessionId = resume;
      fleet = await client.listRobots(sessionId);
      console.log(`session ${sessionId}: resuming ${fleet.length} robots`);
    } else {
      const session = await client.createSession(Client.gridworld(runningExample("cleaning-robot.grid")), runningExample("po2.pref"), {
        specName: "po2.pref",
        name: "fleet example (TypeScript)",
      });
      sessionId = session.id;
      fleet = [];
      for (let i = 0; i < robots; ++i) {
        const start = world.names[Math.floor(random() * world.names.length)];
        fleet.push(await client.createRobot(sessionId, start, `robot-${i}`));
      }
      console.log(`session ${sessionId}: ${robots} robots`);
    }
    const stream = client.robotStream(sessionId, 20, 50);
    const state = new Map<string, { seq: number; decision: Decision }>(fleet.map((r) => [r.robotId, { seq: r.seq, decision: r.decision }]));
    for (;;) {
      const moving = [...state].filter(([, r]) => r.seq < steps && r.decision.action);
      if (moving.length === 0) break;
      const updates = moving.map(([robotId, r]) => ({
        robotId,
        seq: r.seq + 1,
        state: world.move(r.decision.state, r.decision.action, random),
        action: r.decision.action,
      }));
      for (const result of await stream.send(updates)) {
        if (!result.result) throw result.error ?? new Error(`no answer for ${result.robotId}`);
        state.set(result.robotId, { seq: result.seq, decision: result.result.decision });
      }
    }
    for (const [robotId, r] of state) {
      console.log(`${robotId}: ${r.seq} steps, secured ${JSON.stringify(r.decision.secured)} (${r.decision.rule})`);
    }
    console.log(`fleet done: ${state.size} robots, ${stream.reconnects} reconnections`);
  } finally {
    client.close();
  }
}

const [target = "127.0.0.1:50051", robots = "8", steps = "30", resume] = process.argv.slice(2);
main(target, Number(robots), Number(steps), resume).catch((e: unknown) => {
  console.error(e instanceof Error ? e.message : e);
  process.exit(1);
});
