export * from "./client";
export { formatBounds, roundBound } from "./bounds";
export { runningExample } from "./running_example";
// The wire contract's messages and service, generated from the proto (ts-proto).
export * as wire from "./generated/opportune/v1/opportune";
