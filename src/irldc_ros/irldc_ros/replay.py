"""``irldc-replay BAG``: re-estimate θ from a recorded teaching session, no live graph.

Reads ``irldc/experience`` and the session record (``irldc/session``: the
domain file and its hash, the estimator's parameters) from the bag, validates
every record against the contract with the estimator's own unpacking
(:func:`irldc_ros.messages.unpack_experience`, steps strictly increasing) and
runs MLIRLDC (ALGORITHM.md §5) on the estimator's inputs: demonstrations
(``source 0``) and the learner's critiqued steps (``source 1``, critique ±1)
as ``D_T ∪ D_L``, those critiques as ``F``.

``--schedule estimator`` (default) drives the live ``reward_estimator``'s own
:class:`irldc_core.estimator.Estimator` on the bag's records in bag order —
an update after every ``batch`` learner steps (or critiques), one at each of
the learner's mode changes to ``learn`` or ``satisfied`` in the experience
stream, each warm-started and restarted as live (``restarts``, ``seed`` of the
session record) — and ends with one on the full buffer, as
``irldc/update_reward`` does: the θ of the live session, bit for bit (to the optimiser's tolerance when its
estimator restarted mid-session: a restored estimator plans its first fit from cold).
``--schedule final`` fits once, from θ = 0. A bag from an estimator before the
ordered mode changes (no ``source 2`` records) gets them where that estimator
acted: at the first record at least its ``settle`` seconds (bag time) after
an ``irldc/mode`` of ``learn``/``satisfied``, or at the end.

On an arena it plans, as the estimator did, on the §7 transition model the
session record names (checked by its SHA-256; a model recorded on another
machine is looked for among the models ``epuck_sim`` ships), or on the one
``--transition-model`` gives.

Prints θ per feature and, when the domain gives a true θ, the §8 score
(raw and normalised), with a note for the steps the bag lacks (records carry
consecutive step numbers from the session record's ``first_step``); writes the
same as JSON, atomically, to ``out/replay/<bag>-<session id>.json`` or
``--json FILE``. It never writes into the bag nor over a file that is not an
earlier irldc-replay result (:data:`RESULT_MARKER`). A bad bag is one line,
``irldc-replay: <bag>: <problem>``, and exit status 1; so is a refused output,
``irldc-replay: <file>: <problem>``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import stat
import sys
import time
from pathlib import Path
from typing import List, NamedTuple

import numpy as np

from irldc_core import DomainError, Scorer, load_domain
from irldc_core.domains.arena import ModelFileError, planning_mdp
from irldc_core.domains.spec import builtin_domain_path
from irldc_core.estimator import PARAMETERS, UPDATE_MODES, Estimator, ModeChange, parameters
from irldc_core.failures import argument_in_range, command
from irldc_core.limits import write_replacing
from irldc_ros_base import topics

from . import bagio
from . import messages as m
from .packages import shipped_model
from .worlds import DomainNotSupported, file_sha256, load_world

SCHEDULES = ("estimator", "final")
RESULT_MARKER = "irldc_replay"          # the key that marks a result of this program; its value, the format
RESULT_FORMAT = 1
LEGACY_RESULT_KEYS = {"bag", "storage", "session", "schedule", "features", "theta", "log_likelihood"}  # unmarked
MAX_RESULT_BYTES = 64 << 20             # a larger file is not taken for an earlier result
DEFAULT_DIR = Path("out/replay")


class OutputError(ValueError):
    """A result file irldc-replay will not write; said as ``<path>: <problem>``."""

    def __init__(self, path, problem):
        super().__init__(f"{path}: {problem}")


class Session(NamedTuple):
    header: dict                       # the irldc/session JSON (empty when the bag has none)
    events: list                       # (kind, t_ns, value): "experience" Experience / "mode" str, in bag order
    rejected: List[str]                # records skipped under --skip-invalid


class Estimate(NamedTuple):
    theta: np.ndarray
    log_likelihood: float
    updates: int
    pairs: int
    critiques: int
    seconds: float


def relative_topics(bag: bagio.BagContents, namespace):
    """``{relative name: fully qualified name}`` of the bag's topics in ``namespace``."""
    out = {}
    for topic in bag.topics:
        rel = bagio.relative_name(topic, namespace)
        if rel is not None:
            out[rel] = topic
    return out


def read_session_header(bag, names):
    """The one session record of the bag (``{}`` if it has none)."""
    topic = names.get(topics.SESSION.name)
    if topic is None:
        return {}
    _check_type(bag, topic, topics.SESSION.name)
    headers = {}
    for msg in bag.messages:
        if msg.topic == topic:
            text = bagio.deserialize(bag.path, msg).data
            try:
                header = m.validate_session_record(json.loads(text))
            except (m.MessageError, RecursionError) as exc:         # types and ranges of every field used
                raise bagio.BagError(bag.path, f"{topic} at t={msg.t_ns} ns: "
                                     f"{'nested too deeply' if isinstance(exc, RecursionError) else exc}") from None
            except ValueError:
                raise bagio.BagError(bag.path, f"{topic} at t={msg.t_ns} ns is not JSON") from None
            if header.get("refresh") is True and header.get("id") in headers:
                continue                   # the latched record kept current: the session's own says where it began
            headers[header.get("id")] = header
    if len(headers) > 1:
        raise bagio.BagError(bag.path, f"holds {len(headers)} sessions ({', '.join(map(str, headers))}); "
                                       "irldc-replay re-estimates one session per bag")
    return next(iter(headers.values()), {})


def resolve_domain(bag_path, header, override=None):
    """The session's domain file: ``--domain``, else the recorded path, else the shipped domain of that
    name; its SHA-256 must be the one the session recorded."""
    want = header.get("domain_sha256")
    candidates = [override] if override else [c for c in (header.get("domain_file"), header.get("domain")) if c]
    if not candidates:
        raise bagio.BagError(bag_path, "no session record (irldc/session) names the domain; pass --domain FILE")
    tried = []
    for candidate in candidates:
        path = Path(candidate)
        special = not path.is_file() and path.exists()
        if not path.is_file():                  # recorded on another machine: the shipped file of that name
            path = builtin_domain_path(path.stem)
        if not path.is_file():
            tried.append(f"{candidate} ({'not a regular file' if special else 'not found'})")
            continue
        sha = file_sha256(path)
        if want and sha != want:
            tried.append(f"{path} (sha256 {sha[:12]}…, the session's is {want[:12]}…)")
            continue
        return path
    raise bagio.BagError(bag_path, f"the session's domain file is not here: tried {'; '.join(tried)}; "
                                   "pass --domain FILE with the same contents")


def resolve_model(bag_path, header, world, override=None):
    """``(mdp, model path or None)``: the §7 transition model the session's estimator planned on."""
    if override == "nominal":
        return world.mdp, None
    recorded = (header.get("parameters") or {}).get("transition_model") or ""
    if override:
        candidates = [Path(override)]
    elif recorded:
        candidates = [Path(recorded)]
        if not candidates[0].is_file():         # recorded on another machine: the shipped model of that name
            shipped = shipped_model(world)
            if shipped is not None and shipped.name == candidates[0].name:
                candidates.append(shipped)
    else:
        return world.mdp, None
    want = None if override else header.get("transition_model_sha256")
    tried = []
    for path in candidates:
        if not path.is_file():
            tried.append(f"{path} ({'not a regular file' if path.exists() else 'not found'})")
            continue
        if want and file_sha256(path) != want:
            tried.append(f"{path} (sha256 differs from the session's {want[:12]}…)")
            continue
        try:
            return planning_mdp(world, str(path)), path
        except ModelFileError as exc:
            raise bagio.BagError(bag_path, f"transition model: {exc}") from None
    if override:
        raise bagio.BagError(bag_path, f"--transition-model: tried {'; '.join(tried)}")
    raise bagio.BagError(bag_path, f"the session planned on the transition model {recorded}, not here: tried "
                                   f"{'; '.join(tried)}; pass --transition-model FILE (or nominal)")


def read_events(bag, names, world, *, skip_invalid=False):
    """The experience stream — records and the learner's mode changes (:class:`irldc_core.estimator.ModeChange`),
    validated as the estimator validates them — and the teacher's ``irldc/mode`` messages, in bag order:
    ``(kind, t_ns, value)`` with kind ``"experience"``, ``"mode_change"`` or ``"mode"``; the problems of the
    records skipped (``skip_invalid``) and the step numbers those records carry (they are in the bag)."""
    topic = names.get(topics.EXPERIENCE.name)
    if topic is None:
        raise bagio.BagError(bag.path, f"no {topics.EXPERIENCE.name} topic: not a teaching-session recording")
    _check_type(bag, topic, topics.EXPERIENCE.name)
    mode_topic = names.get(topics.MODE.name)
    if mode_topic is not None:
        _check_type(bag, mode_topic, topics.MODE.name)
    store = bagio.typestore()
    events, rejected, rejected_steps = [], [], []
    last_step = -1
    index = 0
    for msg in bag.messages:
        if msg.topic == mode_topic:
            mode = bagio.deserialize(bag.path, msg, store).data.strip()
            events.append(("mode", msg.t_ns, mode))
            continue
        if msg.topic != topic:
            continue
        index += 1
        record = bagio.deserialize(bag.path, msg, store)
        try:
            e = m.unpack_experience(record, world.n_states, world.n_actions, topic=topic, mode_changes=True)
            if e.step <= last_step:
                raise m.MessageError("unknown_step", f"{topic}: step {e.step} is not after the last recorded "
                                                     f"step {last_step} (steps strictly increase within a session)")
        except m.MessageError as exc:
            problem = f"experience record {index} (t={msg.t_ns} ns) breaks the contract: {exc}"
            if not skip_invalid:
                raise bagio.BagError(bag.path, problem) from None
            rejected.append(problem)
            if len(record.data):
                rejected_steps.append(int(record.data[0]))
            continue
        last_step = e.step
        events.append(("mode_change" if isinstance(e, ModeChange) else "experience", msg.t_ns, e))
    if index == 0:
        raise bagio.BagError(bag.path, f"no experience: {topic} holds no messages")
    return events, rejected, rejected_steps


def missing_steps(events, first=None, also_present=()):
    """``[first, last]`` ranges of the step numbers the experience stream lacks: from ``first`` (the
    session's first step; default: the first one recorded) to the last one recorded. ``also_present``: steps
    of records in the bag that were skipped. Nothing can be said of steps after the last recorded one."""
    steps = [value.step for kind, _, value in events if kind != "mode"]
    if not steps:
        return []
    last = steps[-1]                                            # steps strictly increase in the stream
    present = sorted(set(steps).union(s for s in also_present if 0 <= s <= last))
    expected = present[0] if first is None else min(first, present[0])
    gaps = []
    for step in present:
        if step > expected:
            gaps.append([expected, step - 1])
        expected = step + 1
    return gaps


def _steps(lo, hi):
    return f"step {lo}" if lo == hi else f"steps {lo}–{hi}"


def missing_note(result):
    """The note for the steps the bag lacks (``result["missing_ranges"]``), as lines; none if it lacks none."""
    gaps = list(result["missing_ranges"])
    lines = []
    if gaps and gaps[0][1] + 1 == result["first_recorded_step"]:    # before the first record: not recorded yet
        lo, hi = gaps.pop(0)
        why = (f"the session was resumed at step {hi + 1}; the earlier ones are in its session log"
               if result["session_next_step"] == hi + 1 else "recorder started late?")
        lines.append(f"  note: {_steps(lo, hi)} {'is' if lo == hi else 'are'} not in the bag ({why}): "
                     "θ is fitted without them")
    if gaps:
        count = sum(hi - lo + 1 for lo, hi in gaps)
        lines.append(f"  note: {count} step{'s' if count > 1 else ''} in {len(gaps)} gap{'s' if len(gaps) > 1 else ''} "
                     f"{'are' if count > 1 else 'is'} not in the bag (first: {_steps(*gaps[0])}; recorder lost "
                     "messages?): θ is fitted without them")
    return lines


def _check_type(bag, topic, relative):
    want = bagio.CONTRACT[relative].msgtype
    got = bag.topics[topic]
    if got != want:
        raise bagio.BagError(bag.path, f"{topic} has type {got}; the contract says {want}")


def legacy_stream(events, settle):
    """The ordered stream of a bag from an estimator before the ordered mode changes: a
    :class:`ModeChange` where that estimator's settle timer fired — at the first record at least
    ``settle`` s (bag time) after a ``learn``/``satisfied`` on ``irldc/mode`` — or at the end."""
    settle_ns = int(round(float(settle) * 1e9))
    out, pending, last_arrival = [], None, None
    for kind, t_ns, value in events:
        if kind == "experience":
            if pending is not None and last_arrival is not None and t_ns - last_arrival >= settle_ns:
                out.append(ModeChange(None, pending))
                pending = None
            out.append(value)
            last_arrival = t_ns
        elif kind == "mode" and value in UPDATE_MODES:
            pending = value
    if pending is not None:
        out.append(ModeChange(None, pending))
    return out


def stream(events, settle):
    """The Estimator's input: the bag's own ordered stream, or the legacy one (:func:`legacy_stream`)."""
    if any(kind == "mode_change" for kind, _, _ in events):
        return [value for kind, _, value in events if kind != "mode"]
    return legacy_stream(events, settle)


def estimate(world, events, params, schedule="estimator", progress=None, mdp=None) -> Estimate:
    """θ by MLIRLDC on the session's records, following ``schedule`` (see the module docstring),
    planning on ``mdp`` (default: the domain's nominal ``world.mdp``)."""
    mdp = world.mdp if mdp is None else mdp
    t0 = time.perf_counter()
    est = Estimator(mdp, params)
    for item in stream(events, params.get("settle", 0.0)):
        if isinstance(item, ModeChange):
            if schedule == "estimator":
                est.mode(item)
        else:
            est.add(item, fit=schedule == "estimator")
        if progress is not None:
            progress(1)
    est.update("end of the recording")      # what irldc/update_reward does at the end of a session
    pairs, critiques = est.data_sizes()
    return Estimate(est.theta, float(est.last_fit.log_likelihood), est.updates, pairs, critiques,
                    time.perf_counter() - t0)


def session_parameters(header, args):
    recorded = m.recorded_parameters(header)
    params = parameters(recorded)
    params["settle"] = recorded["settle"]
    for key in ("beta", "epsilon"):
        if getattr(args, key) is not None:
            params[key] = getattr(args, key)
    return params


def parser():
    p = argparse.ArgumentParser(prog="irldc-replay", description=(
        "Re-estimate the reward θ of a recorded IRLDC teaching session (a rosbag2 directory) by MLIRLDC, "
        "offline; prints θ and, where the domain's true θ is known, the score."))
    p.add_argument("bag", help="rosbag2 directory recorded by `recorder` (MCAP or sqlite3)")
    p.add_argument("--domain", help="domain file to use instead of the one the session record names "
                                    "(its contents must match the recorded hash)")
    p.add_argument("--schedule", choices=SCHEDULES, default="estimator",
                   help="estimator: repeat the live estimator's updates, then one on the full buffer; "
                        "final: one fit from θ = 0 (default: %(default)s)")
    p.add_argument("--transition-model", metavar="FILE",
                   help="§7 transition model (.npz) to plan on instead of the one the session record names; "
                        "'nominal' for the domain's nominal model (arena domains)")
    spec = {q.name: q for q in PARAMETERS}          # the estimator's ranges, said once
    p.add_argument("--beta", type=argument_in_range(float, spec["beta"].lo, spec["beta"].hi, "a β"),
                   help="override the session's β")
    p.add_argument("--epsilon", type=argument_in_range(float, spec["epsilon"].lo, spec["epsilon"].hi, "an ε"),
                   help="override the session's assumed feedback error ε")
    p.add_argument("--namespace", default="/", help="namespace of the recorded robot (default: %(default)s)")
    p.add_argument("--skip-invalid", action="store_true",
                   help="skip records that break the contract (as the live estimator does) instead of failing")
    p.add_argument("--json", metavar="FILE", help="where to write the result: a new file or an earlier result, "
                                                  "not in the bag (default: out/replay/<bag>-<session id>.json; "
                                                  "'-' for stdout only)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def run(args):
    bag = bagio.open_bag(args.bag)
    names = relative_topics(bag, args.namespace)
    if topics.EXPERIENCE.name not in names:
        others = sorted(t[: -len(topics.EXPERIENCE.name) - 1] or "/" for t in bag.topics
                        if t.endswith("/" + topics.EXPERIENCE.name))
        if others:
            raise bagio.BagError(bag.path, f"no {topics.EXPERIENCE.name} in namespace {args.namespace}; the bag "
                                           f"has it in {', '.join(others)}: pass --namespace")
        shown = ", ".join(sorted(bag.topics)[:5]) + (", ..." if len(bag.topics) > 5 else "")
        raise bagio.BagError(bag.path, f"no {topics.EXPERIENCE.name} topic: not a teaching-session recording "
                                       f"(its topics: {shown or 'none'})")
    header = read_session_header(bag, names)
    domain_path = resolve_domain(bag.path, header, args.domain)
    try:
        world = load_world(domain_path)
    except (DomainError, DomainNotSupported) as exc:
        raise bagio.BagError(bag.path, f"domain: {exc}") from None
    mdp, model = resolve_model(bag.path, header, world, args.transition_model)
    events, rejected, rejected_steps = read_events(bag, names, world, skip_invalid=args.skip_invalid)
    first_step = header.get("first_step", 0) if header else None
    gaps = missing_steps(events, first_step, rejected_steps)
    recorded = [value.step for kind, _, value in events if kind != "mode"]
    params = session_parameters(header, args)
    from tqdm import tqdm
    quiet = args.no_progress or not sys.stderr.isatty()
    with tqdm(total=len(events), unit="record", desc="re-estimating", disable=quiet, leave=False) as bar:
        est = estimate(world, events, params, args.schedule, progress=bar.update, mdp=mdp)
    result = {
        RESULT_MARKER: RESULT_FORMAT,
        "bag": bag.path, "bag_dir": str(Path(bag.path).resolve()), "storage": bag.storage, "finished": bag.finished,
        "session": header.get("id"), "domain": world.name, "domain_file": str(domain_path),
        "domain_sha256": load_domain(domain_path).sha256,
        "transition_model": None if model is None else str(model), "parameters": params, "schedule": args.schedule,
        "records": sum(k == "experience" for k, _, _ in events), "rejected": rejected,
        "first_step": first_step, "first_recorded_step": recorded[0] if recorded else None,
        "session_next_step": header.get("next_step"),
        "missing_steps": sum(hi - lo + 1 for lo, hi in gaps), "missing_ranges": gaps,
        "pairs": est.pairs, "critiques": est.critiques, "updates": est.updates,
        "features": list(world.feature_names), "theta": est.theta.tolist(),
        "log_likelihood": est.log_likelihood, "seconds": est.seconds,
    }
    if world.true_theta is not None:
        scorer = Scorer(mdp, world.true_theta)
        result.update(score=float(scorer.raw(est.theta)), normalised_score=float(scorer.normalised(est.theta)),
                      teacher_score=float(scorer.baselines.teacher), random_score=float(scorer.baselines.random))
    return result


def report(result):
    lines = [f"{result['bag']}: session {result['session'] or '(no record)'} on {result['domain']}, "
             f"{result['records']} experience records → {result['pairs']} pairs, {result['critiques']} critiques; "
             f"{result['updates']} MLIRLDC updates ({result['schedule']} schedule) in {result['seconds']:.2f} s"]
    if result["transition_model"]:
        lines.append(f"  planned and scored on the transition model {result['transition_model']} (§7)")
    if not result["finished"]:
        lines.append("  note: the recording was not closed (recorder killed?): read up to its last flush")
    lines += missing_note(result)
    if result["rejected"]:
        lines.append(f"  skipped {len(result['rejected'])} records that break the contract; "
                     f"first: {result['rejected'][0]}")
    width = max(map(len, result["features"]))
    lines.append("  θ:")
    lines += [f"    {name:<{width}}  {value:+10.4f}" for name, value in zip(result["features"], result["theta"])]
    if "score" in result:
        lines.append(f"  score (§8): {result['score']:.4f}  (teacher {result['teacher_score']:.4f}, "
                     f"random {result['random_score']:.4f})  normalised {result['normalised_score']:.3f}")
    return "\n".join(lines)


@command("irldc-replay")
def main(argv=None):
    """A bad bag, a refused or failed write or Ctrl-C is one line and a non-zero exit (irldc_core.failures)."""
    args = parser().parse_args(argv)
    if args.json and args.json != "-":
        check_output(Path(args.json), args.bag)             # refused before the bag is read, and again at the end
    _write(args, run(args))
    return 0


def earlier_result(path):
    """The irldc-replay result (a dict) in the existing regular file ``path``, or None if it holds anything else."""
    try:
        if path.stat().st_size > MAX_RESULT_BYTES:
            return None
        doc = json.loads(path.read_bytes().decode("utf-8"))
    except (ValueError, RecursionError):                       # not UTF-8, not JSON, nested too deeply
        return None
    if isinstance(doc, dict) and (isinstance(doc.get(RESULT_MARKER), int) or LEGACY_RESULT_KEYS <= doc.keys()):
        return doc
    return None


def check_output(out, bag):
    """The earlier result at ``out`` (None if there is no file): :class:`OutputError` if ``out`` is in the bag
    ``bag`` (or in another rosbag2 directory), under a path that is not a directory, or holds anything but an
    earlier irldc-replay result."""
    parent = out.parent
    while not parent.exists() and parent != parent.parent:    # the first existing folder on the way
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(out, f"cannot write: {parent} is not a directory")
    if (out.parent.resolve() / out.name).is_relative_to(Path(bag).resolve()):
        raise OutputError(out, f"is in the bag {bag}: irldc-replay never writes into a recording")
    if (out.parent / "metadata.yaml").is_file():
        raise OutputError(out, f"is in the bag {out.parent}: irldc-replay never writes into a recording")
    try:
        mode = out.lstat().st_mode
    except FileNotFoundError:
        return None
    if stat.S_ISLNK(mode):
        raise OutputError(out, "is a symbolic link: not writing through it (pass the file it names)")
    if not stat.S_ISREG(mode):
        raise OutputError(out, f"exists and is {'a directory' if stat.S_ISDIR(mode) else 'not a regular file'}: "
                               "not writing there")
    previous = earlier_result(out)
    if previous is None:
        raise OutputError(out, "exists and is not an irldc-replay result: not writing over it (pass another --json)")
    return previous


def default_output(result):
    """``out/replay/<bag>-<session id>.json`` (``<bag>.json`` without a session id); ``-2``, ``-3``, … when that
    holds another bag's result or another file. The same bag's earlier result is replaced."""
    name = Path(result["bag_dir"]).name or "bag"
    session = re.sub(r"[^A-Za-z0-9._-]+", "_", str(result["session"] or ""))[:120].strip("._")
    stem = name if not session or session == name else f"{name}-{session}"
    for n in range(1, 1000):
        out = DEFAULT_DIR / (f"{stem}.json" if n == 1 else f"{stem}-{n}.json")
        try:
            previous = check_output(out, result["bag"])
        except OutputError:
            if not os.path.lexists(out):                       # not a taken name: a path that cannot be written
                raise
            continue
        if previous is None or _same_bag(previous, result["bag_dir"]):
            return out
    raise OutputError(DEFAULT_DIR / f"{stem}.json", "taken, and so are its 998 numbered variants: pass --json FILE")


def _same_bag(previous, bag_dir):
    recorded = previous.get("bag_dir")
    if not isinstance(recorded, str):                          # a result from before bag_dir
        recorded = str(Path(str(previous.get("bag"))).resolve())
    return recorded == bag_dir


def write_result(out, result, bag):
    """``result`` as JSON in ``out``, atomically (a temporary file beside it, then ``os.replace``), after
    :func:`check_output`; an OSError is ``<out>: cannot write: ...``."""
    check_output(out, bag)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        write_replacing(out, json.dumps(result, indent=2).encode("utf-8"))
    except OSError as exc:                  # said by the one rule as "irldc-replay: <out>: cannot write: ..."
        raise OSError(exc.errno, f"cannot write: {exc.strerror or exc}", str(out)) from None


def _write(args, result):
    print(report(result))
    if args.json != "-":
        out = Path(args.json) if args.json else default_output(result)
        write_result(out, result, result["bag"])
        print(f"wrote {out}")
    else:
        print(json.dumps(result, indent=2))


if __name__ == "__main__":
    sys.exit(main())
