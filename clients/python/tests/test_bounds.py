"""Printed bounds are rounded outward: what format_bounds and str(Probability) show,
read back as exact decimals, contains the exact value, for the doubles nearest 1/6,
1/3 and 2/3 and those one ulp away, and for the real server's p* and p*_W (1/6, 1/3,
2/3 on the running example) and its rationale."""

import math
import random
import re
from fractions import Fraction

from conftest import read_example
from opportune_client import Client, Probability, format_bounds

INTERVAL = re.compile(r"\[(-?[0-9.]+), (-?[0-9.]+)\]")


def shown(text):
    lo, hi = INTERVAL.search(text).groups()
    return Fraction(lo), Fraction(hi)


def test_thirds_and_sixths_are_bracketed_not_rounded_to_nearest():
    assert format_bounds(1 / 6, 1 / 6) == "[0.166666, 0.166667]"
    assert format_bounds(1 / 3, 1 / 3) == "[0.333333, 0.333334]"
    assert format_bounds(2 / 3, 2 / 3) == "[0.666666, 0.666667]"
    assert format_bounds(0.5, 0.5) == "[0.500000, 0.500000]"
    assert str(Probability(0, 1)) == "[0.000000, 1.000000]"
    assert format_bounds(-1 / 6, 0.9999999) == "[-0.166667, 1.000000]"
    assert format_bounds(2.5, 2.5, digits=0) == "[2, 3]"
    for p, q in [(1, 6), (1, 3), (2, 3), (5, 6), (1, 7)]:
        x = p / q
        for d in (math.nextafter(x, 0), x, math.nextafter(x, 1)):
            lo, hi = shown(format_bounds(d, d))
            assert lo <= Fraction(p, q) <= hi and hi - lo <= Fraction(1, 10**6)


def test_every_float_is_bracketed_exactly():
    rng = random.Random(29)
    for _ in range(5000):
        x = rng.random() * 10 ** -rng.randrange(0, 12)
        for digits in (0, 2, 6, 9):
            lo, hi = shown(format_bounds(x, x, digits))
            assert lo <= Fraction(x) <= hi, (x, digits)
            assert hi - lo <= Fraction(1, 10**digits)
            assert (lo == hi) == ((Fraction(x) * 10**digits).denominator == 1)


def test_the_servers_bounds_as_shown_contain_the_exact_values(server):
    cases = {  # (specification, state): p*, then p*_W per node
        ("po1.pref", "x=4,y=0,battery=3"): (Fraction(1, 6), {"{B}": Fraction(1, 6)}),
        ("po1.pref", "x=2,y=1,battery=1"): (Fraction(1, 3), {"{B}": Fraction(1, 3)}),
        ("po2.pref", "x=2,y=1,battery=4"):
            (Fraction(1), {"{B~C}": Fraction(2, 3), "{D}": Fraction(1, 6),
                           "{F}": Fraction(1, 2)}),
    }
    with Client(server.target) as client:
        sessions = {}
        for (spec, state), (best, per_node) in cases.items():
            if spec not in sessions:
                sessions[spec] = client.create_session(
                    Client.gridworld(read_example("cleaning-robot.grid")),
                    read_example(spec), mode="max-probability", node_probabilities=True)
            d = client.act(sessions[spec].id, state, node_probabilities=True).decision
            lo, hi = shown(str(d.improvement_probability))
            assert lo <= best <= hi, (spec, state, str(d.improvement_probability))
            if "max-probability" in d.explanation:
                lo, hi = shown(d.explanation)
                assert lo <= best <= hi, d.explanation
            assert set(d.node_probabilities) == set(per_node)
            for node, exact in per_node.items():
                lo, hi = shown(str(d.node_probabilities[node]))
                assert lo <= exact <= hi, (spec, state, node)
