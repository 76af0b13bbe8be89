// TypeScript client for the opportune planning service: the same shape as the Python
// client. The wire contract is read from proto/ at run time with @grpc/proto-loader
// (grpc-tools, which would generate code, does not install here); results are typed
// below, errors carry the server's google.rpc.Status details, and the action stream is
// an async iterator. RobotStream resumes after a dropped stream or a restart.
import * as fs from "fs";
import * as path from "path";
import * as crypto from "crypto";
import * as grpc from "@grpc/grpc-js";
import * as protoLoader from "@grpc/proto-loader";
import * as protobuf from "protobufjs";

const PROTO_ROOT = process.env.OPPORTUNE_PROTO_DIR ?? path.resolve(__dirname, "../../../../proto");
export const SESSION_HEADER = "x-opportune-session";

const definition = protoLoader.loadSync("opportune/v1/opportune.proto", {
  includeDirs: [PROTO_ROOT],
  keepCase: false,
  longs: Number,
  enums: String,
  defaults: true,
  oneofs: true,
});
// eslint-disable-next-line @typescript-eslint/no-explicit-any
const loaded = grpc.loadPackageDefinition(definition) as any;
const PlannerClient = loaded.opportune.v1.Planner as grpc.ServiceClientConstructor;

const statusRoot = new protobuf.Root();
statusRoot.resolvePath = (_origin, target) => path.join(PROTO_ROOT, target);
statusRoot.loadSync("google/rpc/status.proto");
const RpcStatus = statusRoot.lookupType("google.rpc.Status");
const BadRequest = statusRoot.lookupType("google.rpc.BadRequest");
const ErrorInfo = statusRoot.lookupType("google.rpc.ErrorInfo");

export type Mode = "almost-sure" | "positive" | undefined;
const MODES: Record<string, string> = {
  "almost-sure": "MODE_ALMOST_SURE_ONLY",
  positive: "MODE_ALLOW_POSITIVE",
};
const RULES: Record<string, string> = {
  RULE_SASI: "SASI",
  RULE_SPI: "SPI",
  RULE_ALMOST_SURE: "almost-sure",
  RULE_NO_WINNING_ACTION: "no winning action",
};

export interface Decision {
  state: string;
  automatonState: number;
  rule: string; // "SASI", "SPI", "almost-sure", "no winning action"
  action: string;
  actions: string[];
  aim: string;
  improvementTargets: string[];
  secured: string[];
  node: string;
  improved: boolean;
  replanned: boolean;
  guaranteed: number;
  possible: number;
  explanation: string;
}

export interface ActionResult {
  sessionId: string;
  robotId: string;
  seq: number;
  decision: Decision;
  replayed: boolean;
}

export interface Robot {
  sessionId: string;
  robotId: string;
  seq: number;
  decision: Decision;
}

export interface Session {
  id: string;
  tenant: string;
  displayName: string;
  solved: boolean;
  modelStates: number;
  productStates: number;
  nodes: string[];
  automatonCacheHit: boolean;
  planCacheHit: boolean;
  robots: number;
  // eslint-disable-next-line @typescript-eslint/no-explicit-any
  raw: any;
}

export interface Update {
  robotId: string;
  seq: number;
  state: string;
  action?: string;
  resync?: boolean;
}

export interface StreamResult {
  robotId: string;
  seq: number;
  result?: ActionResult;
  error?: OpportuneError;
}

export class OpportuneError extends Error {
  constructor(
    readonly code: grpc.status,
    readonly details: string,
    readonly reason = "",
    readonly violations: Array<{ field: string; description: string }> = [],
    readonly metadata: Record<string, string> = {},
  ) {
    super(
      `${grpc.status[code]}: ${details}${reason ? ` [${reason}]` : ""}` +
        (violations.length ? ` (field ${violations[0].field})` : ""),
    );
  }

  get field(): string {
    return this.violations.length ? this.violations[0].field : "";
  }

  // eslint-disable-next-line @typescript-eslint/no-explicit-any
  static fromRpcStatus(status: any): OpportuneError {
    let reason = "";
    let metadata: Record<string, string> = {};
    const violations: Array<{ field: string; description: string }> = [];
    for (const detail of status.details ?? []) {
      const value = detail.value instanceof Uint8Array ? detail.value : Buffer.from(detail.value ?? []);
      const url: string = detail.typeUrl ?? detail.type_url ?? "";
      if (url.endsWith("google.rpc.BadRequest")) {
        // eslint-disable-next-line @typescript-eslint/no-explicit-any
        const bad = BadRequest.toObject(BadRequest.decode(value)) as any;
        for (const v of bad.fieldViolations ?? []) violations.push({ field: v.field, description: v.description });
      } else if (url.endsWith("google.rpc.ErrorInfo")) {
        // eslint-disable-next-line @typescript-eslint/no-explicit-any
        const info = ErrorInfo.toObject(ErrorInfo.decode(value)) as any;
        reason = info.reason ?? "";
        metadata = info.metadata ?? {};
      }
    }
    return new OpportuneError(status.code as grpc.status, status.message ?? "", reason, violations, metadata);
  }

  static fromGrpc(error: grpc.ServiceError): OpportuneError {
    const bin = error.metadata?.get("grpc-status-details-bin");
    if (bin && bin.length > 0) {
      const status = RpcStatus.toObject(RpcStatus.decode(bin[0] as Buffer), { defaults: true });
      return OpportuneError.fromRpcStatus(status);
    }
    return new OpportuneError(error.code, error.details ?? error.message);
  }
}

// eslint-disable-next-line @typescript-eslint/no-explicit-any
function decision(d: any): Decision {
  return {
    state: d.state,
    automatonState: d.automatonState,
    rule: RULES[d.rule] ?? "?",
    action: d.action,
    actions: d.actions,
    aim: d.aim,
    improvementTargets: d.improvementTargets,
    secured: d.secured,
    node: d.node,
    improved: d.improved,
    replanned: d.replanned,
    guaranteed: d.guaranteed,
    possible: d.possible,
    explanation: d.explanation,
  };
}

// eslint-disable-next-line @typescript-eslint/no-explicit-any
const actionResult = (a: any): ActionResult => ({
  sessionId: a.sessionId,
  robotId: a.robotId,
  seq: a.seq,
  decision: decision(a.decision),
  replayed: a.replayed,
});
// eslint-disable-next-line @typescript-eslint/no-explicit-any
const robot = (r: any): Robot => ({ sessionId: r.sessionId, robotId: r.robotId, seq: r.seq, decision: decision(r.decision) });
// eslint-disable-next-line @typescript-eslint/no-explicit-any
const session = (s: any): Session => ({
  id: s.id,
  tenant: s.tenant,
  displayName: s.displayName,
  solved: s.solved,
  modelStates: s.sizes?.modelStates ?? 0,
  productStates: s.sizes?.productStates ?? 0,
  // eslint-disable-next-line @typescript-eslint/no-explicit-any
  nodes: (s.nodes ?? []).map((n: any) => n.name),
  automatonCacheHit: s.automatonCacheHit,
  planCacheHit: s.planCacheHit,
  robots: s.robots,
  raw: s,
});

export interface ClientOptions {
  token?: string;
  tlsCa?: string; // PEM file paths
  tlsCert?: string;
  tlsKey?: string;
  serverName?: string;
  timeoutMs?: number;
  sessionTimeoutMs?: number;
}

export class Client {
  // eslint-disable-next-line @typescript-eslint/no-explicit-any
  private readonly stub: any;
  private readonly timeoutMs: number;
  private readonly sessionTimeoutMs: number;

  constructor(
    readonly target: string,
    private readonly options: ClientOptions = {},
  ) {
    const channelOptions: grpc.ChannelOptions = {
      "grpc.max_receive_message_length": 64 << 20,
      "grpc.max_send_message_length": 64 << 20,
    };
    if (options.serverName) channelOptions["grpc.ssl_target_name_override"] = options.serverName;
    const credentials = options.tlsCa
      ? grpc.credentials.createSsl(
          fs.readFileSync(options.tlsCa),
          options.tlsKey ? fs.readFileSync(options.tlsKey) : null,
          options.tlsCert ? fs.readFileSync(options.tlsCert) : null,
        )
      : grpc.credentials.createInsecure();
    this.stub = new PlannerClient(target, credentials, channelOptions);
    this.timeoutMs = options.timeoutMs ?? 60_000;
    this.sessionTimeoutMs = options.sessionTimeoutMs ?? 3_600_000;
  }

  close(): void {
    this.stub.close();
  }

  private metadata(sessionId = ""): grpc.Metadata {
    const m = new grpc.Metadata();
    if (this.options.token) m.set("authorization", `Bearer ${this.options.token}`);
    // Only ids a session can have: a longer one, or bytes a header cannot carry,
    // would make the transport refuse the call instead of the server answering.
    if (sessionId && /^[A-Za-z0-9._-]{1,128}$/.test(sessionId)) m.set(SESSION_HEADER, sessionId);
    return m;
  }

  private deadline(ms: number): Date {
    return new Date(Date.now() + ms);
  }

  // eslint-disable-next-line @typescript-eslint/no-explicit-any
  private unary<T>(method: string, request: any, sessionId = "", timeoutMs = this.timeoutMs): Promise<T> {
    return new Promise((resolve, reject) => {
      this.stub[method](
        request,
        this.metadata(sessionId),
        { deadline: this.deadline(timeoutMs) },
        (error: grpc.ServiceError | null, response: T) => {
          if (error) reject(OpportuneError.fromGrpc(error));
          else resolve(response);
        },
      );
    });
  }

  static gridworld(text: string) {
    return { gridworld: { inline: Buffer.from(text) } };
  }

  static jsonModel(text: string) {
    return { json: { inline: Buffer.from(text) } };
  }

  // Uploads a file in chunks; the server deduplicates by SHA-256.
  upload(data: Buffer, chunk = 1 << 20): Promise<{ sha256: string; size: number; deduplicated: boolean }> {
    const sha256 = crypto.createHash("sha256").update(data).digest("hex");
    return new Promise((resolve, reject) => {
      const call = this.stub.UploadBlob(
        this.metadata(),
        { deadline: this.deadline(this.sessionTimeoutMs) },
        // eslint-disable-next-line @typescript-eslint/no-explicit-any
        (error: grpc.ServiceError | null, blob: any) => {
          if (error) reject(OpportuneError.fromGrpc(error));
          else resolve({ sha256: blob.sha256, size: blob.size, deduplicated: blob.deduplicated });
        },
      );
      call.write({ header: { sha256, size: data.length } });
      for (let offset = 0; offset < data.length; offset += chunk) {
        call.write({ chunk: data.subarray(offset, offset + chunk) });
      }
      call.end();
    });
  }

  // eslint-disable-next-line @typescript-eslint/no-explicit-any
  validateSpecification(text: string, name = "specification"): Promise<any> {
    return this.unary("ValidateSpecification", { specification: { text, name } });
  }

  createSession(
    // eslint-disable-next-line @typescript-eslint/no-explicit-any
    model: any,
    specification: string,
    opts: {
      specName?: string;
      name?: string;
      mode?: Mode;
      starts?: string[];
      fromInitial?: boolean;
      progress?: (phase: string, fraction: number) => void;
    } = {},
  ): Promise<Session> {
    const request = {
      model,
      specification: { text: specification, name: opts.specName ?? "specification" },
      options: {
        mode: opts.mode ? MODES[opts.mode] : "MODE_UNSPECIFIED",
        starts: opts.starts ?? [],
        planFromInitialStates: opts.fromInitial ?? false,
      },
      displayName: opts.name ?? "",
    };
    return new Promise((resolve, reject) => {
      const call = this.stub.CreateSession(request, this.metadata(), {
        deadline: this.deadline(this.sessionTimeoutMs),
      });
      // eslint-disable-next-line @typescript-eslint/no-explicit-any
      let result: any = null;
      // eslint-disable-next-line @typescript-eslint/no-explicit-any
      call.on("data", (m: any) => {
        if (m.progress && opts.progress) opts.progress(m.progress.phase, m.progress.fraction);
        if (m.session) result = m.session;
      });
      call.on("error", (e: grpc.ServiceError) => reject(OpportuneError.fromGrpc(e)));
      call.on("end", () => (result ? resolve(session(result)) : reject(new Error("no session summary"))));
    });
  }

  async getSession(sessionId: string): Promise<Session> {
    return session(await this.unary("GetSession", { sessionId }, sessionId));
  }

  async listSessions(): Promise<Session[]> {
    // eslint-disable-next-line @typescript-eslint/no-explicit-any
    const r: any = await this.unary("ListSessions", {});
    return r.sessions.map(session);
  }

  async deleteSession(sessionId: string): Promise<void> {
    await this.unary("DeleteSession", { sessionId }, sessionId);
  }

  async createRobot(sessionId: string, state: string, robotId = "", mode?: Mode): Promise<Robot> {
    return robot(
      await this.unary(
        "CreateRobot",
        { sessionId, robotId, state, mode: mode ? MODES[mode] : "MODE_UNSPECIFIED" },
        sessionId,
        this.sessionTimeoutMs,
      ),
    );
  }

  async getRobot(sessionId: string, robotId: string): Promise<Robot> {
    return robot(await this.unary("GetRobot", { sessionId, robotId }, sessionId));
  }

  async listRobots(sessionId: string): Promise<Robot[]> {
    // eslint-disable-next-line @typescript-eslint/no-explicit-any
    const r: any = await this.unary("ListRobots", { sessionId }, sessionId);
    return r.robots.map(robot);
  }

  async deleteRobot(sessionId: string, robotId: string): Promise<void> {
    await this.unary("DeleteRobot", { sessionId, robotId }, sessionId);
  }

  // A robot's update `seq` (observed `state` after `action`), or without a robot the
  // decision for a fresh start at `state`.
  async act(
    sessionId: string,
    state: string,
    opts: { robot?: string; seq?: number; action?: string; resync?: boolean; mode?: Mode } = {},
  ): Promise<ActionResult> {
    return actionResult(
      await this.unary(
        "GetAction",
        {
          sessionId,
          state,
          robotId: opts.robot ?? "",
          seq: opts.seq ?? 0,
          action: opts.action ?? "",
          resync: opts.resync ?? false,
          mode: opts.mode ? MODES[opts.mode] : "MODE_UNSPECIFIED",
        },
        sessionId,
        this.sessionTimeoutMs,
      ),
    );
  }

  // Sends the updates on one stream; yields one result per update, in order. A failed
  // update yields its error and the stream goes on.
  async *stream(sessionId: string, updates: Iterable<Update>): AsyncGenerator<StreamResult> {
    const call = this.stub.StreamActions(this.metadata(sessionId), {
      deadline: this.deadline(this.sessionTimeoutMs),
    });
    let failure: OpportuneError | null = null;
    call.on("error", (e: grpc.ServiceError) => {
      failure = OpportuneError.fromGrpc(e);
    });
    for (const u of updates) call.write(robotUpdate(sessionId, u));
    call.end();
    try {
      for await (const r of call) yield streamResult(r);
    } catch (e) {
      throw failure ?? OpportuneError.fromGrpc(e as grpc.ServiceError);
    }
    if (failure) throw failure;
  }

  // Sends each batch (a fleet's tick) as one message of StreamActionBatches; yields,
  // per batch, one result per update in order, as `stream` would. A batch the server
  // refuses whole (BATCH_TOO_LARGE) yields that error for each of its updates, none
  // applied; the stream goes on.
  async *streamBatches(sessionId: string, batches: Iterable<Update[]>): AsyncGenerator<StreamResult[]> {
    const call = this.stub.StreamActionBatches(this.metadata(sessionId), {
      deadline: this.deadline(this.sessionTimeoutMs),
    });
    let failure: OpportuneError | null = null;
    call.on("error", (e: grpc.ServiceError) => {
      failure = OpportuneError.fromGrpc(e);
    });
    const sent: Update[][] = [];
    for (const b of batches) {
      sent.push(b);
      call.write({ updates: b.map((u) => robotUpdate(sessionId, u)) });
    }
    call.end();
    try {
      let i = 0;
      for await (const answer of call) {
        const batch = sent[i++];
        if (answer.error) {
          const error = OpportuneError.fromRpcStatus(answer.error);
          yield batch.map((u) => ({ robotId: u.robotId, seq: u.seq, error }));
        } else {
          yield (answer.results ?? []).map(streamResult);
        }
      }
    } catch (e) {
      throw failure ?? OpportuneError.fromGrpc(e as grpc.ServiceError);
    }
    if (failure) throw failure;
  }

  robotStream(sessionId: string, retries = 20, backoffMs = 100): RobotStream {
    return new RobotStream(this, sessionId, retries, backoffMs);
  }

  async export(sessionId: string, format: "dot" | "graph" | "json" | "hoa" = "graph"): Promise<string> {
    const formats = { dot: "EXPORT_FORMAT_DOT", graph: "EXPORT_FORMAT_GRAPH", json: "EXPORT_FORMAT_JSON", hoa: "EXPORT_FORMAT_HOA" };
    // eslint-disable-next-line @typescript-eslint/no-explicit-any
    const r: any = await this.unary("ExportAutomaton", { sessionId, format: formats[format] }, sessionId);
    return r.content;
  }

  // "better", "worse", "indifferent" or "incomparable".
  async compare(sessionId: string, a: string[], b: string[]): Promise<string> {
    // eslint-disable-next-line @typescript-eslint/no-explicit-any
    const r: any = await this.unary("CompareOutcomes", { sessionId, a, b }, sessionId);
    return String(r.verdict).replace("VERDICT_", "").toLowerCase();
  }

  // eslint-disable-next-line @typescript-eslint/no-explicit-any
  status(): Promise<any> {
    return this.unary("GetServerStatus", {});
  }
}

const RETRYABLE = new Set([grpc.status.UNAVAILABLE, grpc.status.CANCELLED, grpc.status.DEADLINE_EXCEEDED, grpc.status.ABORTED, grpc.status.INTERNAL]);

// eslint-disable-next-line @typescript-eslint/no-explicit-any
function robotUpdate(sessionId: string, u: Update): any {
  return {
    sessionId,
    robotId: u.robotId,
    seq: u.seq,
    state: u.state,
    action: u.action ?? "",
    resync: u.resync ?? false,
  };
}

// eslint-disable-next-line @typescript-eslint/no-explicit-any
function streamResult(r: any): StreamResult {
  if (r.error) return { robotId: r.robotId, seq: Number(r.seq), error: OpportuneError.fromRpcStatus(r.error) };
  return { robotId: r.robotId, seq: Number(r.seq), result: actionResult(r.action) };
}

// Updates over a stream that survives reconnections: one update per robot per send
// (robots are pipelined; a robot's next step needs the answer to its previous one).
// After a break it resends what was not acknowledged; an update applied but not
// acknowledged carries the robot's current seq, so the server replays its answer.
export class RobotStream {
  reconnects = 0;
  errorsSeen = 0;

  constructor(
    private readonly client: Client,
    private readonly sessionId: string,
    private readonly retries: number,
    private readonly backoffMs: number,
  ) {}

  async send(updates: Update[]): Promise<StreamResult[]> {
    if (new Set(updates.map((u) => u.robotId)).size !== updates.length) {
      throw new Error("one update per robot per send");
    }
    const done = new Map<string, StreamResult>();
    for (let attempt = 0; attempt <= this.retries; ++attempt) {
      const pending = updates.filter((u) => !done.has(u.robotId));
      try {
        for await (const r of this.client.stream(this.sessionId, pending)) done.set(r.robotId, r);
        return updates.map((u) => done.get(u.robotId)!);
      } catch (e) {
        if (!(e instanceof OpportuneError) || !RETRYABLE.has(e.code)) throw e;
        this.errorsSeen++;
        this.reconnects++;
        await new Promise((r) => setTimeout(r, this.backoffMs * Math.min(2 ** attempt, 20)));
      }
    }
    throw new OpportuneError(grpc.status.UNAVAILABLE, `gave up after ${this.retries} reconnections`);
  }
}
