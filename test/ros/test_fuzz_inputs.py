"""A short run of the input fuzzing (benchmarks/fuzz_inputs.py; the long run there): domain files, session log
lines and bag metadata mutated by hypothesis end in their one-line errors — no traceback, no hang."""

import importlib.util
import io
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def load_fuzzer():
    spec = importlib.util.spec_from_file_location("fuzz_inputs", ROOT / "benchmarks" / "fuzz_inputs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_few_hundred_hostile_inputs_end_in_one_line_errors():
    fuzz = load_fuzzer()
    out = io.StringIO()
    tallies = fuzz.fuzz({"domain": 70, "log": 130, "bag": 70}, seed=12, hang=10.0, out=out)
    assert sum(t.cases for t in tallies.values()) >= 250, out.getvalue()
    for kind, tally in tallies.items():
        assert not tally.tracebacks, f"{kind}:\n{tally.tracebacks[0]}"
        assert tally.hangs == 0, out.getvalue()
        assert 0 < tally.accepted < tally.cases, out.getvalue()      # both outcomes are exercised
