// Printed bounds are rounded outward: formatBounds's interval, read back as exact
// decimals (BigInt rationals), contains the number it prints, for the numbers nearest
// 1/6, 1/3 and 2/3, one ulp away from them, and random ones of every size.
import { test } from "node:test";
import assert from "node:assert/strict";
import { formatBounds, roundBound } from "../dist";

// A printed decimal as num / 10^places.
function decimal(text: string): { num: bigint; places: number } {
  const [whole, fraction = ""] = text.replace("-", "").split(".");
  const num = BigInt(whole + fraction) * (text.startsWith("-") ? -1n : 1n);
  return { num, places: fraction.length };
}

// a/b <= c/d for positive denominators.
const le = (a: bigint, b: bigint, c: bigint, d: bigint) => a * d <= c * b;

// Is p/q inside what formatBounds shows for [x, x]?
function brackets(x: number, p: bigint, q: bigint, digits = 6): boolean {
  const [lo, hi] = formatBounds({ lower: x, upper: x }, digits).slice(1, -1).split(", ").map(decimal);
  return le(lo.num, 10n ** BigInt(lo.places), p, q) && le(p, q, hi.num, 10n ** BigInt(hi.places));
}

// x as an exact rational (den a power of two), independently of the module: through
// its binary expansion by repeated doubling.
function exact(x: number): { p: bigint; q: bigint } {
  let q = 1n;
  let y = x;
  while (!Number.isInteger(y)) {
    y *= 2;
    q *= 2n;
  }
  return { p: BigInt(y), q };
}

test("sixths and thirds are bracketed, not rounded to nearest", () => {
  assert.equal(formatBounds({ lower: 1 / 6, upper: 1 / 6 }), "[0.166666, 0.166667]");
  assert.equal(formatBounds({ lower: 1 / 3, upper: 1 / 3 }), "[0.333333, 0.333334]");
  assert.equal(formatBounds({ lower: 2 / 3, upper: 2 / 3 }), "[0.666666, 0.666667]");
  assert.equal(formatBounds({ lower: 0.5, upper: 0.5 }), "[0.500000, 0.500000]");
  assert.equal(formatBounds({ lower: 0, upper: 1 }), "[0.000000, 1.000000]");
  assert.equal(formatBounds({ lower: -1 / 6, upper: 0.9999999 }), "[-0.166667, 1.000000]");
  assert.equal(roundBound(2.5, false, 0), "2");
  assert.equal(roundBound(2.5, true, 0), "3");
  assert.equal(roundBound(Number.MIN_VALUE, true), "0.000001");
  for (const [p, q] of [[1n, 6n], [1n, 3n], [2n, 3n], [5n, 6n], [1n, 7n]]) {
    const x = Number(p) / Number(q);
    for (const y of [x * (1 - Number.EPSILON), x, x * (1 + Number.EPSILON)]) {
      assert.ok(brackets(y, p, q), `${p}/${q} near ${y}: ${formatBounds({ lower: y, upper: y })}`);
    }
  }
});

test("every number is bracketed exactly", () => {
  let seed = 29;
  const random = () => ((seed = (seed * 1103515245 + 12345) % 2147483648) / 2147483648);
  for (let i = 0; i < 3000; ++i) {
    const x = random() * 10 ** -Math.floor(random() * 12);
    const { p, q } = exact(x);
    for (const digits of [0, 2, 6, 9]) {
      assert.ok(brackets(x, p, q, digits), `${x} to ${digits}: ${formatBounds({ lower: x, upper: x }, digits)}`);
    }
  }
});
