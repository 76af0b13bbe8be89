"""Every bound `opportune plan --probabilities` prints (p*, p*_W, and the
max-probability rationale) contains the exact value, read as exact decimals.

The exact values are the rationals the running example means (its 1/3 and 1/2 moves);
the model's doubles are within 1e-15 of them, far closer than the six printed digits
resolve. Usage: printed_bounds_test.py OPPORTUNE SOURCE_DIR
"""

import re
import subprocess
import sys
from fractions import Fraction as F

OPPORTUNE, SOURCE = sys.argv[1], sys.argv[2]
GRID = f"{SOURCE}/examples/cleaning-robot.grid"

# (specification, state) -> p*, then p*_W per node.
CASES = {
    ("po1.pref", "x=4,y=0,battery=3"): (F(1, 6), {"{B}": F(1, 6)}),
    ("po1.pref", "x=2,y=1,battery=1"): (F(1, 3), {"{B}": F(1, 3)}),
    ("po1.pref", "x=2,y=1,battery=3"): (F(1), {"{E}": F(2, 3), "{B}": F(1, 3), "{B, E}": F(1, 9)}),
    ("po2.pref", "x=2,y=1,battery=4"):
        (F(1), {"{B~C}": F(2, 3), "{D}": F(1, 6), "{F}": F(1, 2)}),
    ("po2.pref", "x=0,y=0,battery=2"): (F(1, 2), None),
}
NUMBER = r"([0-9]+(?:\.[0-9]+)?)"
INTERVAL = re.compile(rf"\[{NUMBER}, {NUMBER}\]")


def bounds(text):
    """(lo, hi) of a printed interval, or of a point (which claims lo = hi)."""
    m = INTERVAL.search(text)
    if m:
        return F(m.group(1)), F(m.group(2))
    m = re.search(NUMBER, text)
    return F(m.group(1)), F(m.group(1))


failures = []


def check(what, shown, exact):
    lo, hi = shown
    if not lo <= exact <= hi:
        failures.append(f"{what}: [{lo}, {hi}] excludes {exact}")
    elif hi - lo > F(3, 10**6):
        failures.append(f"{what}: [{float(lo)}, {float(hi)}] is wider than the solve")


for (spec, state), (best, per_node) in CASES.items():
    out = subprocess.run(
        [OPPORTUNE, "plan", GRID, "--spec", f"{SOURCE}/examples/{spec}", "--state", state,
         "--probabilities", "--opportunism", "max-probability"],
        check=True, capture_output=True, text=True).stdout
    where = f"{spec} at {state}"
    p = re.search(r"p\*:\s+(.*)", out).group(1)
    check(f"{where} p*", bounds(p.split("(in")[1] if "(in" in p else p), best)
    lead = F(re.match(NUMBER, p).group(1))  # the leading number: the lower bound
    if lead > best:
        failures.append(f"{where}: p* printed as {lead}, above {best}")
    why = re.search(r"why:\s+(.*)", out).group(1)
    if "max-probability" in why:
        check(f"{where} rationale", bounds(why.split("with probability")[1]), best)
    if per_node is not None:
        w = re.search(r"p\*_W:\s+(.*)", out).group(1)
        shown = {}
        for m in re.finditer(r"(\{[^}]*\})\s+(in \[[^\]]*\]|[0-9.]+)", w):
            shown[m.group(1)] = bounds(m.group(2))
        if set(shown) != set(per_node):
            failures.append(f"{where} p*_W nodes {sorted(shown)}, expected {sorted(per_node)}")
        for name, exact in per_node.items():
            if name in shown:
                check(f"{where} p*_W {name}", shown[name], exact)

for f in failures:
    print("FAIL", f)
print(f"{len(CASES)} states, {len(failures)} failures")
sys.exit(1 if failures else 0)
