// A server's error always reaches the caller as OpportuneError, whatever it carries: a
// message that is not valid UTF-8, a huge message, details that do not decode. A
// stand-in server (grpc-js in this process) sends each of them.
import { test } from "node:test";
import assert from "node:assert/strict";
import * as grpc from "@grpc/grpc-js";
import { Client, OpportuneError, wire } from "../dist";

const varint = (n: number): Buffer => {
  const out: number[] = [];
  do {
    let byte = n & 0x7f;
    n = Math.floor(n / 128);
    if (n) byte |= 0x80;
    out.push(byte);
  } while (n);
  return Buffer.from(out);
};
const field = (num: number, payload: Buffer) => Buffer.concat([varint((num << 3) | 2), varint(payload.length), payload]);
const statusBytes = (code: number, message: Buffer) => Buffer.concat([varint(1 << 3), varint(code), field(2, message)]);
// A google.rpc.Status detail (field 3): an Any holding an ErrorInfo with `reason`.
const errorInfo = (reason: string) =>
  field(3, Buffer.concat([field(1, Buffer.from("type.googleapis.com/google.rpc.ErrorInfo")), field(2, field(1, Buffer.from(reason)))]));

const CASES: Record<string, { code: grpc.status; message: string; details?: Buffer }> = {
  invalidUtf8Message: {
    code: grpc.status.FAILED_PRECONDITION,
    message: "bad bytes",
    details: Buffer.concat([statusBytes(9, Buffer.from([0x63, 0x61, 0x66, 0xc3, 0x20, 0xff, 0xfe])), errorInfo("R")]),
  },
  // Beyond the 8 KiB of metadata gRPC's C core accepts by default, within the 64 KiB
  // of HTTP/2 headers Node takes (the real server bounds its messages far below).
  hugeMessage: { code: grpc.status.INVALID_ARGUMENT, message: "x".repeat(32 << 10) },
  hugeDetails: {
    code: grpc.status.INVALID_ARGUMENT,
    message: "big",
    details: Buffer.concat([statusBytes(3, Buffer.alloc(24 << 10, "y")), errorInfo("HUGE")]),
  },
  undecodableDetails: { code: grpc.status.INTERNAL, message: "garbage", details: Buffer.from([0xff, 0xff, 0xff, 0xff, 0x0f, 0x01]) },
  undecodableDetailEntry: {
    code: grpc.status.NOT_FOUND,
    message: "one bad detail",
    details: Buffer.concat([
      statusBytes(5, Buffer.from("kept")),
      field(3, Buffer.concat([field(1, Buffer.from("type.googleapis.com/google.rpc.BadRequest")), field(2, Buffer.from([0xff, 0xff, 0xff]))])),
      errorInfo("STILL_HERE"),
    ]),
  },
};

test("every hostile error reaches the caller as OpportuneError", async () => {
  let current = "";
  const server = new grpc.Server();
  server.addService(wire.PlannerService, {
    getServerStatus: (_call: unknown, callback: grpc.sendUnaryData<wire.ServerStatus>) => {
      const c = CASES[current];
      const metadata = new grpc.Metadata();
      if (c.details) metadata.set("grpc-status-details-bin", c.details);
      callback({ code: c.code, details: c.message, metadata });
    },
  } as unknown as grpc.UntypedServiceImplementation);
  const port = await new Promise<number>((resolve, reject) =>
    server.bindAsync("127.0.0.1:0", grpc.ServerCredentials.createInsecure(), (e, p) => (e ? reject(e) : resolve(p))),
  );
  const client = new Client(`127.0.0.1:${port}`, { timeoutMs: 10_000 });
  try {
    for (const name of Object.keys(CASES)) {
      current = name;
      const error = await client.status().then(
        () => assert.fail(`${name}: the call succeeded`),
        (e: unknown) => e,
      );
      assert.ok(error instanceof OpportuneError, `${name}: ${String(error)}`);
      const e = error as OpportuneError;
      assert.ok(e.details.length <= 4096 + 64, `${name}: the message is not bounded`);
      // Invalid bytes decode as replacement characters (or, where the Status does not
      // decode, the transport's text): never an exception.
      if (name === "invalidUtf8Message") assert.ok(e.details === "bad bytes" || (e.details.startsWith("caf") && e.reason === "R"), e.details);
      if (name === "hugeDetails") assert.equal(e.reason, "HUGE");
      if (name === "undecodableDetailEntry") assert.deepEqual([e.details, e.reason], ["kept", "STILL_HERE"]);
      assert.equal(e.code, CASES[name].code, `${name}: ${e.message.slice(0, 200)}`);
    }
  } finally {
    client.close();
    server.forceShutdown();
  }
});
