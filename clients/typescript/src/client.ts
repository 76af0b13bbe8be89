// TypeScript client for the opportune planning service, the same shape as the Python
// client. Messages and the service come from src/generated (ts-proto, generated from
// the proto at package build time: no proto is read at run time); results are plain
// objects, errors carry the server's google.rpc.Status details, the action stream is
// an async iterator, and RobotStream resumes after a dropped stream or a restart.
import * as fs from "fs";
import * as crypto from "crypto";
import * as grpc from "@grpc/grpc-js";
import {
  ActionResponse,
  CreateSessionRequest,
  DeepPartial,
  Decision as WireDecision,
  ExportFormat,
  GetActionRequest,
  Mode as WireMode,
  ModelSource,
  PlannerClient,
  Robot as WireRobot,
  RobotUpdate,
  Rule,
  ServerStatus,
  Session as WireSession,
  StreamActionsResponse,
  ValidateSpecificationResponse,
  Verdict,
} from "./generated/opportune/v1/opportune";
import { BadRequest, ErrorInfo, Status as RpcStatus } from "./generated/google/rpc/status";

export const SESSION_HEADER = "x-opportune-session";
// A message is shown up to this many characters (a broken server may send megabytes).
export const MAX_MESSAGE_CHARS = 4096;

// The page size the list methods ask for by default: the server's maximum.
export const LIST_PAGE_SIZE = 1000;

// The token of the next page ("" after the last), checked to move on: a server that
// answered a token with itself would make a list follow it forever.
function nextPageToken(sent: string, received: string): string {
  if (received && received === sent) {
    throw new OpportuneError(grpc.status.INTERNAL, "the server answered a page token with itself");
  }
  return received;
}

// "max-probability": SASI, else the SPI action with the best probability of an
// improvement (the session computes the probabilities it plays by).
export type Mode = "almost-sure" | "positive" | "max-probability" | undefined;
const MODES: Record<string, WireMode> = {
  "almost-sure": WireMode.MODE_ALMOST_SURE_ONLY,
  positive: WireMode.MODE_ALLOW_POSITIVE,
  "max-probability": WireMode.MODE_MAX_PROBABILITY,
};
const mode = (m: Mode): WireMode => (m ? MODES[m] : WireMode.MODE_UNSPECIFIED);
const RULES: Partial<Record<Rule, string>> = {
  [Rule.RULE_SASI]: "SASI",
  [Rule.RULE_SPI]: "SPI",
  [Rule.RULE_ALMOST_SURE]: "almost-sure",
  [Rule.RULE_NO_WINNING_ACTION]: "no winning action",
};
const FORMATS = {
  dot: ExportFormat.EXPORT_FORMAT_DOT,
  graph: ExportFormat.EXPORT_FORMAT_GRAPH,
  json: ExportFormat.EXPORT_FORMAT_JSON,
  hoa: ExportFormat.EXPORT_FORMAT_HOA,
};
const VERDICTS: Partial<Record<Verdict, string>> = {
  [Verdict.VERDICT_BETTER]: "better",
  [Verdict.VERDICT_WORSE]: "worse",
  [Verdict.VERDICT_INDIFFERENT]: "indifferent",
  [Verdict.VERDICT_INCOMPARABLE]: "incomparable",
};

// A probability with certified bounds: the true value lies in [lower, upper].
export interface Probability {
  lower: number;
  upper: number;
}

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
  // p*: the best probability of an improvement from here; undefined when the session
  // computes no probabilities.
  improvementProbability?: Probability;
  // When asked for: p*_W per improvement target W, in the order of improvementTargets.
  nodeProbabilities: { node: string; probability: Probability }[];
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
  raw: WireSession; // everything else
}

export interface Update {
  robotId: string;
  seq: number;
  state: string;
  action?: string;
  resync?: boolean;
  nodeProbabilities?: boolean; // the decision with p*_W per target node
}

export interface StreamResult {
  robotId: string;
  seq: number;
  result?: ActionResult;
  error?: OpportuneError;
}

const bounded = (text: string): string =>
  text.length <= MAX_MESSAGE_CHARS
    ? text
    : `${text.slice(0, MAX_MESSAGE_CHARS)}... (${text.length - MAX_MESSAGE_CHARS} more characters)`;

// Every failed call, with the server's details when they decode: a message that is not
// valid UTF-8, a huge message or details that do not decode fall back to what the
// transport reports; decoding never throws out of here.
export class OpportuneError extends Error {
  readonly details: string;

  constructor(
    readonly code: grpc.status,
    details: string,
    readonly reason = "",
    readonly violations: Array<{ field: string; description: string }> = [],
    readonly metadata: Record<string, string> = {},
  ) {
    const text = bounded(details);
    super(
      `${grpc.status[code] ?? code}: ${text}${reason ? ` [${reason}]` : ""}` +
        (violations.length ? ` (field ${violations[0].field})` : ""),
    );
    this.details = text;
  }

  get field(): string {
    return this.violations.length ? this.violations[0].field : "";
  }

  static fromRpcStatus(status: RpcStatus): OpportuneError {
    let reason = "";
    let metadata: Record<string, string> = {};
    const violations: Array<{ field: string; description: string }> = [];
    for (const detail of status.details) {
      try {
        if (detail.typeUrl.endsWith("/google.rpc.BadRequest")) {
          for (const v of BadRequest.decode(detail.value).fieldViolations) {
            violations.push({ field: v.field, description: v.description });
          }
        } else if (detail.typeUrl.endsWith("/google.rpc.ErrorInfo")) {
          const info = ErrorInfo.decode(detail.value);
          reason = info.reason;
          metadata = info.metadata;
        }
      } catch {
        continue; // one undecodable detail does not hide the others
      }
    }
    return new OpportuneError(status.code as grpc.status, status.message, reason, violations, metadata);
  }

  static fromGrpc(error: Partial<grpc.ServiceError>): OpportuneError {
    const fallback = new OpportuneError(
      error.code ?? grpc.status.UNKNOWN,
      String(error.details ?? error.message ?? ""),
    );
    const bin = error.metadata?.get("grpc-status-details-bin") ?? [];
    if (bin.length === 0 || !(bin[0] instanceof Buffer)) return fallback;
    try {
      return OpportuneError.fromRpcStatus(RpcStatus.decode(bin[0]));
    } catch {
      return fallback;
    }
  }
}

const decision = (d: WireDecision | undefined): Decision => {
  const w = d ?? WireDecision.fromPartial({});
  return {
    state: w.state,
    automatonState: w.automatonState,
    rule: RULES[w.rule] ?? "?",
    action: w.action,
    actions: w.actions,
    aim: w.aim,
    improvementTargets: w.improvementTargets,
    secured: w.secured,
    node: w.node,
    improved: w.improved,
    replanned: w.replanned,
    guaranteed: w.guaranteed,
    possible: w.possible,
    explanation: w.explanation,
    improvementProbability: w.improvementProbability
      ? { lower: w.improvementProbability.lower, upper: w.improvementProbability.upper }
      : undefined,
    nodeProbabilities: w.nodeProbabilities.map((n) => ({
      node: n.node,
      probability: { lower: n.probability?.lower ?? 0, upper: n.probability?.upper ?? 0 },
    })),
  };
};
const actionResult = (a: ActionResponse): ActionResult => ({
  sessionId: a.sessionId,
  robotId: a.robotId,
  seq: a.seq,
  decision: decision(a.decision),
  replayed: a.replayed,
});
const robot = (r: WireRobot): Robot => ({
  sessionId: r.sessionId,
  robotId: r.robotId,
  seq: r.seq,
  decision: decision(r.decision),
});
const session = (s: WireSession): Session => ({
  id: s.id,
  tenant: s.tenant,
  displayName: s.displayName,
  solved: s.solved,
  modelStates: s.sizes?.modelStates ?? 0,
  productStates: s.sizes?.productStates ?? 0,
  nodes: s.nodes.map((n) => n.name),
  automatonCacheHit: s.automatonCacheHit,
  planCacheHit: s.planCacheHit,
  robots: s.robots,
  raw: s,
});
const robotUpdate = (sessionId: string, u: Update): RobotUpdate =>
  RobotUpdate.fromPartial({
    sessionId,
    robotId: u.robotId,
    seq: u.seq,
    state: u.state,
    action: u.action ?? "",
    resync: u.resync ?? false,
    withNodeProbabilities: u.nodeProbabilities ?? false,
  });
const streamResult = (r: StreamActionsResponse): StreamResult =>
  r.error
    ? { robotId: r.robotId, seq: r.seq, error: OpportuneError.fromRpcStatus(r.error) }
    : { robotId: r.robotId, seq: r.seq, result: actionResult(r.action ?? ActionResponse.fromPartial({})) };

export interface ClientOptions {
  token?: string;
  tlsCa?: string; // PEM file paths
  tlsCert?: string;
  tlsKey?: string;
  serverName?: string;
  timeoutMs?: number;
  sessionTimeoutMs?: number;
}

type Unary<Req, Res> = (
  request: Req,
  metadata: grpc.Metadata,
  options: Partial<grpc.CallOptions>,
  callback: (error: grpc.ServiceError | null, response: Res) => void,
) => grpc.ClientUnaryCall;

export class Client {
  private readonly stub: PlannerClient;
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

  private unary<Req, Res>(
    method: Unary<Req, Res>,
    request: Req,
    sessionId = "",
    timeoutMs = this.timeoutMs,
  ): Promise<Res> {
    return new Promise((resolve, reject) => {
      method.call(this.stub, request, this.metadata(sessionId), { deadline: this.deadline(timeoutMs) }, (error, response) => {
        if (error) reject(OpportuneError.fromGrpc(error));
        else resolve(response);
      });
    });
  }

  static gridworld(text: string): ModelSource {
    return ModelSource.fromPartial({ gridworld: { inline: Buffer.from(text) } });
  }

  static jsonModel(text: string): ModelSource {
    return ModelSource.fromPartial({ json: { inline: Buffer.from(text) } });
  }

  // Uploads a file in chunks; the server deduplicates by SHA-256.
  upload(data: Buffer, chunk = 1 << 20): Promise<{ sha256: string; size: number; deduplicated: boolean }> {
    const sha256 = crypto.createHash("sha256").update(data).digest("hex");
    return new Promise((resolve, reject) => {
      const call = this.stub.uploadBlob(this.metadata(), { deadline: this.deadline(this.sessionTimeoutMs) }, (error, blob) => {
        if (error) reject(OpportuneError.fromGrpc(error));
        else resolve({ sha256: blob.sha256, size: blob.size, deduplicated: blob.deduplicated });
      });
      call.write({ header: { sha256, size: data.length } });
      for (let offset = 0; offset < data.length; offset += chunk) {
        call.write({ chunk: data.subarray(offset, offset + chunk) });
      }
      call.end();
    });
  }

  validateSpecification(text: string, name = "specification"): Promise<ValidateSpecificationResponse> {
    return this.unary(this.stub.validateSpecification, { specification: { text, name } });
  }

  createSession(
    model: DeepPartial<ModelSource>,
    specification: string,
    opts: {
      specName?: string;
      name?: string;
      mode?: Mode;
      starts?: string[];
      fromInitial?: boolean;
      // p* in every decision (implied by mode "max-probability"); p*_W on request; both
      // certified to probabilityEpsilon (0 or unset: 1e-6).
      probabilities?: boolean;
      nodeProbabilities?: boolean;
      probabilityEpsilon?: number;
      progress?: (phase: string, fraction: number) => void;
    } = {},
  ): Promise<Session> {
    const request = CreateSessionRequest.fromPartial({
      model,
      specification: { text: specification, name: opts.specName ?? "specification" },
      options: {
        mode: mode(opts.mode),
        starts: opts.starts ?? [],
        planFromInitialStates: opts.fromInitial ?? false,
        improvementProbabilities: opts.probabilities ?? false,
        nodeProbabilities: opts.nodeProbabilities ?? false,
        probabilityEpsilon: opts.probabilityEpsilon ?? 0,
      },
      displayName: opts.name ?? "",
    });
    return new Promise((resolve, reject) => {
      const call = this.stub.createSession(request, this.metadata(), { deadline: this.deadline(this.sessionTimeoutMs) });
      let result: WireSession | undefined;
      call.on("data", (m: { progress?: { phase: string; fraction: number }; session?: WireSession }) => {
        if (m.progress && opts.progress) opts.progress(m.progress.phase, m.progress.fraction);
        if (m.session) result = m.session;
      });
      call.on("error", (e: grpc.ServiceError) => reject(OpportuneError.fromGrpc(e)));
      call.on("end", () =>
        result
          ? resolve(session(result))
          : reject(new OpportuneError(grpc.status.INTERNAL, "the server ended CreateSession without a session")),
      );
    });
  }

  async getSession(sessionId: string): Promise<Session> {
    return session(await this.unary(this.stub.getSession, { sessionId }, sessionId));
  }

  // Every session of the caller, by id: the pages followed, `pageSize` a call (the
  // server sends at most 1000 a page).
  async listSessions(opts: { pageSize?: number } = {}): Promise<Session[]> {
    const all: Session[] = [];
    for await (const s of this.iterSessions(opts)) all.push(s);
    return all;
  }

  // The caller's sessions by id, each page asked for when the last is used up.
  async *iterSessions(opts: { pageSize?: number } = {}): AsyncGenerator<Session> {
    let pageToken = "";
    do {
      const page = await this.unary(this.stub.listSessions, { pageSize: opts.pageSize ?? LIST_PAGE_SIZE, pageToken });
      for (const s of page.sessions) yield session(s);
      pageToken = nextPageToken(pageToken, page.nextPageToken);
    } while (pageToken);
  }

  async deleteSession(sessionId: string): Promise<void> {
    await this.unary(this.stub.deleteSession, { sessionId }, sessionId);
  }

  // A robot at `state` (seq 0) with its first decision; `robotId` "": the server names
  // it. `opts.requestId` (1 to 128 letters, digits, '-', '_', '.'; a UUID, say) makes a
  // retry safe: the same call again (same session, robotId, state and mode) answers the
  // robot it created while that robot is at seq 0, instead of ROBOT_EXISTS; without a
  // robotId the server names the robot after it, so that the retry finds it. The client
  // never retries by itself: keep the id and send it again with the retry.
  async createRobot(
    sessionId: string,
    state: string,
    robotId = "",
    m?: Mode,
    opts: { nodeProbabilities?: boolean; requestId?: string } = {},
  ): Promise<Robot> {
    const request = {
      sessionId,
      robotId,
      state,
      mode: mode(m),
      withNodeProbabilities: opts.nodeProbabilities ?? false,
      requestId: opts.requestId ?? "",
    };
    return robot(await this.unary(this.stub.createRobot, request, sessionId, this.sessionTimeoutMs));
  }

  async getRobot(sessionId: string, robotId: string): Promise<Robot> {
    return robot(await this.unary(this.stub.getRobot, { sessionId, robotId }, sessionId));
  }

  // Every robot of the session, by id, the pages followed as listSessions.
  async listRobots(sessionId: string, opts: { pageSize?: number } = {}): Promise<Robot[]> {
    const all: Robot[] = [];
    for await (const r of this.iterRobots(sessionId, opts)) all.push(r);
    return all;
  }

  // The session's robots by id, each page asked for when the last is used up: robots
  // that exist throughout come exactly once, whatever is added or deleted meanwhile.
  async *iterRobots(sessionId: string, opts: { pageSize?: number } = {}): AsyncGenerator<Robot> {
    let pageToken = "";
    do {
      const request = { sessionId, pageSize: opts.pageSize ?? LIST_PAGE_SIZE, pageToken };
      const page = await this.unary(this.stub.listRobots, request, sessionId);
      for (const r of page.robots) yield robot(r);
      pageToken = nextPageToken(pageToken, page.nextPageToken);
    } while (pageToken);
  }

  async deleteRobot(sessionId: string, robotId: string): Promise<void> {
    await this.unary(this.stub.deleteRobot, { sessionId, robotId }, sessionId);
  }

  // A robot's update `seq` (observed `state` after `action`), or without a robot the
  // decision for a fresh start at `state`.
  async act(
    sessionId: string,
    state: string,
    opts: {
      robot?: string;
      seq?: number;
      action?: string;
      resync?: boolean;
      mode?: Mode;
      nodeProbabilities?: boolean; // p*_W per target node (the session must compute them)
    } = {},
  ): Promise<ActionResult> {
    const request = GetActionRequest.fromPartial({
      sessionId,
      state,
      robotId: opts.robot ?? "",
      seq: opts.seq ?? 0,
      action: opts.action ?? "",
      resync: opts.resync ?? false,
      mode: mode(opts.mode),
      withNodeProbabilities: opts.nodeProbabilities ?? false,
    });
    return actionResult(await this.unary(this.stub.getAction, request, sessionId, this.sessionTimeoutMs));
  }

  // Sends the updates on one stream; yields one result per update, in order. A failed
  // update yields its error and the stream goes on.
  async *stream(sessionId: string, updates: Iterable<Update>): AsyncGenerator<StreamResult> {
    const call = this.stub.streamActions(this.metadata(sessionId), { deadline: this.deadline(this.sessionTimeoutMs) });
    let failure: OpportuneError | null = null;
    call.on("error", (e: grpc.ServiceError) => {
      failure = OpportuneError.fromGrpc(e);
    });
    for (const u of updates) call.write(robotUpdate(sessionId, u));
    call.end();
    try {
      for await (const r of call) yield streamResult(r as StreamActionsResponse);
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
    const call = this.stub.streamActionBatches(this.metadata(sessionId), { deadline: this.deadline(this.sessionTimeoutMs) });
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
          yield (answer.results as StreamActionsResponse[]).map(streamResult);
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

  async export(sessionId: string, format: keyof typeof FORMATS = "graph"): Promise<string> {
    return (await this.unary(this.stub.exportAutomaton, { sessionId, format: FORMATS[format] }, sessionId)).content;
  }

  // "better", "worse", "indifferent" or "incomparable".
  async compare(sessionId: string, a: string[], b: string[]): Promise<string> {
    const r = await this.unary(this.stub.compareOutcomes, { sessionId, a, b }, sessionId);
    return VERDICTS[r.verdict] ?? "?";
  }

  status(): Promise<ServerStatus> {
    return this.unary(this.stub.getServerStatus, {});
  }
}

const RETRYABLE = new Set([
  grpc.status.UNAVAILABLE,
  grpc.status.CANCELLED,
  grpc.status.DEADLINE_EXCEEDED,
  grpc.status.ABORTED,
  grpc.status.INTERNAL,
]);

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
