"""Fuzzing the external inputs (issue 12): domain files, session log lines, bag metadata.

    ./project run python benchmarks/fuzz_inputs.py [--count N] [--seed S] [--hang SECONDS]

``hypothesis`` mutates the shipped files — a key dropped, replaced by a value of any
type (huge integers, NaN, ±inf, strings, lists, nested mappings), an unknown key added
— and, as raw text, cuts, splices and deep nesting. Each case must end in the input's
own one-line error (or load); anything else is a *traceback*, any case slower than
``--hang`` seconds a *hang*:

- **domain**: the YAML written to a file and :func:`irldc_core.load_domain` on it; a domain
  that loads is also built (grid, arena, highway) when it has at most 1000 states;
- **log**: 1–8 lines (mutated records and raw bytes, the last one maybe torn) as a session
  log: :func:`irldc_core.experience_log.load` with the domain's sizes, every record it returns
  within range, then :class:`~irldc_core.experience_log.ExperienceLog` opened on it (the log
  never shrinks, its bytes stay a prefix) and loaded again;
- **bag**: a copy of the ``grid_short`` fixture with a mutated ``metadata.yaml``:
  :func:`irldc_ros.bagio.open_bag` returns or raises ``BagError``.

``N`` cases of each kind (default 3400: over 10 000 in all). Prints the counts per kind and
the first few tracebacks; exit status 1 if there was any traceback or hang. The test suite
runs the same properties on a few hundred cases (``test/ros/test_fuzz_inputs.py``).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import shutil
import sys
import tempfile
import time
import traceback
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, seed as hypothesis_seed, settings, strategies as st

ROOT = Path(__file__).resolve().parents[1]
BAG_FIXTURE = ROOT / "test" / "bags" / "grid_short"
N_STATES, N_ACTIONS, N_FEATURES = 100, 5, 5
MAX_BUILD_STATES = 1000

INTERESTING = [0, 1, -1, 2, 5, 200, 447, 10 ** 6, 2 ** 31, 2 ** 63, 10 ** 30, 10 ** 400, 1.5, -0.0, 1e308,
               float("nan"), float("inf"), float("-inf"), "", "abc", ".nan", "uniform", "goal", "*", "x" * 300,
               "mcap", "sqlite3", "none", "zstd", "this/msg/Zen", "os/path/join", "std_msgs/msg/String", True, False,
               None, [], {}, [1], [[0, 0]], {"a": 1}]

scalars = st.one_of(st.sampled_from(INTERESTING), st.none(), st.booleans(), st.integers(),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4)
                      | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=8)


@st.composite
def mutated(draw, base):
    """``base`` (a parsed YAML/JSON document) with 1–3 random mutations at random paths."""
    doc = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(1, 3))):
        node = doc
        for _ in range(draw(st.integers(0, 3))):            # walk down a few levels
            if isinstance(node, dict) and node:
                child = node[draw(st.sampled_from(sorted(node)))]
            elif isinstance(node, list) and node:
                child = node[draw(st.integers(0, len(node) - 1))]
            else:
                break
            if not isinstance(child, (dict, list)):
                break
            node = child
        op = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if isinstance(node, dict):
            if op == "add" or not node:
                node[draw(st.text(max_size=10))] = copy.deepcopy(draw(values))   # (never the shared samples)
            else:
                key = draw(st.sampled_from(sorted(node)))
                if op == "delete":
                    del node[key]
                else:
                    node[key] = copy.deepcopy(draw(values))
        elif isinstance(node, list):
            if op == "add" or not node:
                node.append(copy.deepcopy(draw(values)))
            else:
                i = draw(st.integers(0, len(node) - 1))
                if op == "delete":
                    del node[i]
                else:
                    node[i] = copy.deepcopy(draw(values))
    return doc


@st.composite
def text_damage(draw, text: bytes):
    """Raw damage to a file's bytes: a cut, a splice of random bytes, or deep nesting."""
    kind = draw(st.sampled_from(["cut", "splice", "nest", "none"]))
    if kind == "cut":
        return text[:draw(st.integers(0, len(text)))]
    if kind == "splice":
        i = draw(st.integers(0, len(text)))
        return text[:i] + draw(st.binary(max_size=16)) + text[i + draw(st.integers(0, 8)):]
    if kind == "nest":
        depth = draw(st.sampled_from([10, 1000, 20000]))
        return b"k: " + b"[" * depth + b"]" * depth + b"\n" + text
    return text


def dump(doc) -> bytes:
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True).encode("utf-8")


class Tally:
    def __init__(self, hang):
        self.hang, self.cases, self.tracebacks, self.hangs, self.accepted = hang, 0, [], 0, 0
        self.slowest, self.slow = 0.0, []

    def run(self, check, *args):
        self.cases += 1
        t0 = time.perf_counter()
        try:
            if check(*args):
                self.accepted += 1
        except Exception:       # noqa: BLE001 — counted: this is what the fuzzing looks for
            self.tracebacks.append(traceback.format_exc())
        seconds = time.perf_counter() - t0
        self.slowest = max(self.slowest, seconds)
        if seconds > self.hang:
            self.hangs += 1
            self.slow.append(f"{seconds:.1f} s: {repr(args)[:300]}")


# ------------------------------------------------------------------ the properties
def check_domain(raw: bytes, path: Path) -> bool:
    from irldc_core import DomainError, load_domain
    path.write_bytes(raw)
    try:
        spec = load_domain(path)
    except DomainError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
        return False
    from irldc_core.domains.arena import ArenaWorld
    from irldc_core.domains.gridworld import GridWorld
    from irldc_core.domains.highway import HighwayWorld
    cls = {"grid": GridWorld, "arena": ArenaWorld, "highway": HighwayWorld}[spec.kind]
    if spec.kind == "highway":
        d = spec.raw.get("window", 3) + 1
        n = 3 * len(spec.raw.get("speeds", {"low": 1, "high": 2})) * d ** 3
    else:
        n = spec.rows * spec.cols * (4 if spec.kind == "arena" else 1)
    if n <= MAX_BUILD_STATES:
        world = cls(spec)
        assert world.mdp.n_states == n
    return True


def check_log(lines, torn: bool, path: Path) -> bool:
    from irldc_core import experience_log as xlog
    data = b"\n".join(lines) + (b"" if torn else b"\n")
    path.write_bytes(data)
    loaded = xlog.load(path, n_states=N_STATES, n_actions=N_ACTIONS, n_features=N_FEATURES)
    assert path.read_bytes() == data                          # load never writes
    for e in loaded.experience:
        assert 0 <= e.state < N_STATES and 0 <= e.next_state < N_STATES and 0 <= e.action < N_ACTIONS
        assert e.critique in (-1, 0, 1) and e.source in (0, 1) and 0 <= e.step < 2 ** 31
    for u in loaded.updates:
        assert len(u.theta) == N_FEATURES and all(math.isfinite(v) for v in u.theta)
        assert 0 <= u.records <= len(loaded.experience)
    assert all("\n" not in w for w in loaded.warnings)
    log = xlog.ExperienceLog(path)                            # appending: a torn tail is set aside
    log.close()
    after = path.read_bytes()
    assert after.startswith(data) and (after == b"" or after.endswith(b"\n")), (data, after)  # only appended
    again = xlog.load(path, n_states=N_STATES, n_actions=N_ACTIONS, n_features=N_FEATURES)
    assert again.experience[:len(loaded.experience)] == loaded.experience
    for copy in path.parent.glob(path.name + ".torn-*"):
        copy.unlink()
    return loaded.skipped == 0


def check_bag(raw: bytes, bag: Path) -> bool:
    from irldc_ros.bagio import BagError, open_bag
    (bag / "metadata.yaml").write_bytes(raw)
    try:
        open_bag(bag)
    except BagError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(f"{bag}: ")
        return False
    return True


# ------------------------------------------------------------------ the strategies
def domain_cases():
    from irldc_core.domains.spec import builtin_domain_path
    bases = [yaml.safe_load(builtin_domain_path(n).read_text()) for n in ("grid_10x10", "arena_a", "highway")]
    tiny = {"name": "tiny", "kind": "grid", "rows": 1, "cols": 2, "features": ["ground", "goal"],
            "legend": {".": "ground", "*": "goal"}, "cells": [".*"], "goal": ["goal"]}
    docs = st.sampled_from(bases + [tiny]).flatmap(mutated)
    return st.one_of(docs.map(dump), docs.map(dump).flatmap(text_damage), st.sampled_from(bases + [tiny]).map(dump))


def log_line_cases():
    good = [
        {"kind": "session", "id": "s", "domain_sha256": "0" * 64},
        {"kind": "experience", "step": 3, "state": 12, "action": 0, "next_state": 22, "critique": 1, "source": 1},
        {"kind": "update", "records": 1, "theta": [0.0] * N_FEATURES, "log_likelihood": -1.0, "seconds": 0.1},
        {"kind": "mode", "step": 2, "mode": "learn"},
        {"kind": "torn", "bytes": 3, "copy": "x.torn-1"},
    ]
    line = st.one_of(st.sampled_from(good).flatmap(mutated).map(lambda d: json.dumps(d).encode()),
                     st.sampled_from(good).map(lambda d: json.dumps(d).encode()),
                     st.binary(max_size=40).map(lambda b: b.replace(b"\n", b" ")),
                     st.sampled_from(good).map(lambda d: json.dumps(d).encode()).flatmap(text_damage)
                     .map(lambda b: b.replace(b"\n", b" ")))
    return st.tuples(st.lists(line, min_size=1, max_size=8), st.booleans())


def bag_cases():
    base = yaml.safe_load((BAG_FIXTURE / "metadata.yaml").read_text())
    docs = mutated(base)
    return st.one_of(docs.map(dump), docs.map(dump).flatmap(text_damage))


def fuzz(count, seed=0, hang=10.0, show=3, out=sys.stdout):
    """Run ``count`` cases of each kind (or ``{kind: count}``); ``{kind: Tally}``."""
    counts = count if isinstance(count, dict) else {"domain": count, "log": count, "bag": count}
    tallies = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        bag = tmp / "grid_short"
        shutil.copytree(BAG_FIXTURE, bag)
        kinds = (("domain", domain_cases(), lambda raw: check_domain(raw, tmp / "domain.yaml")),
                 ("log", log_line_cases(), lambda case: check_log(case[0], case[1], tmp / "session-f.jsonl")),
                 ("bag", bag_cases(), lambda raw: check_bag(raw, bag)))
        for kind, strategy, check in kinds:
            if not counts.get(kind):
                continue
            tally = tallies[kind] = Tally(hang)

            @hypothesis_seed(seed)
            @settings(max_examples=counts[kind], deadline=None, database=None, suppress_health_check=list(HealthCheck))
            @given(strategy)
            def case(value):
                tally.run(check, value)

            t0 = time.perf_counter()
            case()
            print(f"{kind:7s} {tally.cases:6d} cases, {tally.accepted:5d} accepted, {len(tally.tracebacks)} tracebacks, "
                  f"{tally.hangs} hangs (slowest {tally.slowest:.2f} s) in {time.perf_counter() - t0:.1f} s",
                  file=out, flush=True)
            for tb in tally.tracebacks[:show] + tally.slow[:show]:
                print(tb, file=out)
    return tallies


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--count", type=int, default=3400, help="cases per kind (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="hypothesis seed (default: %(default)s)")
    p.add_argument("--hang", type=float, default=10.0, help="seconds after which a case counts as a hang")
    args = p.parse_args(argv)
    tallies = fuzz(args.count, args.seed, args.hang)
    cases = sum(t.cases for t in tallies.values())
    tracebacks = sum(len(t.tracebacks) for t in tallies.values())
    hangs = sum(t.hangs for t in tallies.values())
    print(f"total: {cases} cases, {tracebacks} tracebacks, {hangs} hangs")
    return 1 if tracebacks or hangs else 0


if __name__ == "__main__":
    sys.exit(main())
