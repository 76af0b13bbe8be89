// Certified bounds printed without losing the certificate: a lower bound rounded
// down, an upper bound up, exactly. A number is a dyadic rational (a 53-bit integer
// times a power of two), which BigInt holds without error; rounding to nearest
// (toFixed) can cross the value: 1/6 would print as [0.166667, 0.166667].
import type { Probability } from "./client";

// x as num / den exactly (den a power of two), for finite x.
function exactRational(x: number): { num: bigint; den: bigint } {
  const view = new DataView(new ArrayBuffer(8));
  view.setFloat64(0, x);
  const bits = view.getBigUint64(0);
  const biased = Number((bits >> 52n) & 0x7ffn);
  let mantissa = bits & ((1n << 52n) - 1n);
  let exponent = -1074; // subnormals
  if (biased !== 0) {
    mantissa |= 1n << 52n;
    exponent = biased - 1075;
  }
  const num = bits >> 63n === 1n ? -mantissa : mantissa;
  return exponent >= 0
    ? { num: num << BigInt(exponent), den: 1n }
    : { num, den: 1n << BigInt(-exponent) };
}

// x rounded down (or up, `up`) to `digits` places after the point, in fixed notation.
export function roundBound(x: number, up: boolean, digits = 6): string {
  if (!Number.isFinite(x)) return String(x);
  const { num, den } = exactRational(x);
  const scaled = num * 10n ** BigInt(digits);
  let units = scaled / den; // BigInt division truncates towards zero
  if (scaled % den !== 0n) {
    if (up && scaled > 0n) units += 1n;
    if (!up && scaled < 0n) units -= 1n;
  }
  const negative = units < 0n;
  const magnitude = negative ? -units : units;
  const unit = 10n ** BigInt(digits);
  const fraction = digits > 0 ? "." + (magnitude % unit).toString().padStart(digits, "0") : "";
  return `${negative ? "-" : ""}${magnitude / unit}${fraction}`;
}

// "[lower, upper]" rounded outward: the printed interval, read as exact decimals,
// contains the certified one, and so the value it certifies.
export function formatBounds(p: Probability, digits = 6): string {
  return `[${roundBound(p.lower, false, digits)}, ${roundBound(p.upper, true, digits)}]`;
}
