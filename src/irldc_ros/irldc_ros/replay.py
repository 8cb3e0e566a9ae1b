"""``irldc-replay BAG``: re-estimate θ from a recorded teaching session, no live graph (docs/GUIDE.md,
"Recording and replaying sessions").

Reads ``irldc/experience`` and the session record (``irldc/session``: the domain file and its hash, the
estimator's parameters) from the bag, validates every record with the estimator's own unpacking
(:func:`irldc_ros.messages.unpack_experience`, steps strictly increasing) and runs MLIRLDC (ALGORITHM.md §5).
``--schedule estimator`` (default) drives the live ``reward_estimator``'s own
:class:`irldc_core.estimator.Estimator` on the bag's records in bag order, with its updates where the live
one made them and one on the full buffer at the end, as ``irldc/update_reward`` does: the live session's θ,
bit for bit (to the optimiser's tolerance when its estimator restarted mid-session). ``--schedule final``
fits once, from θ = 0. A bag from an estimator before the ordered mode changes gets them where that
estimator acted (``settle`` seconds after an ``irldc/mode`` of ``learn``/``satisfied``). An arena plans on
the §7 model the session record names (checked by its SHA-256), or on ``--transition-model``.

Prints θ per feature and, when the domain gives a true θ, the §8 score, with a note for the steps the bag
lacks; writes the same as JSON (:mod:`.replay_output`: atomically, never into the bag nor over a file that
is not an earlier result). A bad bag is one line, ``irldc-replay: <bag>: <problem>``, and exit status 1; so
is a refused output, ``irldc-replay: <file>: <problem>``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import List, NamedTuple

import numpy as np

from irldc_core import DomainError, Scorer, load_domain
from irldc_core.domains.arena import ModelFileError, planning_mdp
from irldc_core.domains.spec import builtin_domain_path
from irldc_core.estimator import PARAMETERS, Estimator, ModeChange, parameters
from irldc_core.failures import argument_in_range, command
from irldc_core.teaching.sessions import refit
from irldc_ros_base import topics

from . import bagio
from . import messages as m
from .packages import shipped_model
# where a result goes and what it never writes over: its own module (re-exported)
# the bag's records as the Estimator's stream, and the steps it lacks (re-exported)
from .replay_stream import _check_type, legacy_stream, missing_note, missing_steps, read_events, stream  # noqa: F401
from .replay_output import (DEFAULT_DIR, LEGACY_RESULT_KEYS, RESULT_FORMAT, RESULT_MARKER, OutputError,  # noqa: F401
                            check_output, default_output, write_result)
from .worlds import DomainNotSupported, file_sha256, load_world

SCHEDULES = ("estimator", "final")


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


def estimate(world, events, params, schedule="estimator", progress=None, mdp=None) -> Estimate:
    """θ by MLIRLDC on the session's records, following ``schedule`` (see the module docstring),
    planning on ``mdp`` (default: the domain's nominal ``world.mdp``)."""
    mdp = world.mdp if mdp is None else mdp
    t0 = time.perf_counter()
    est = Estimator(mdp, params)
    records = stream(events, params.get("settle", 0.0))
    if schedule == "estimator":             # as the live estimator took them (irldc_core.teaching.sessions)
        refit(est, records, progress=progress)
    else:
        for item in records:
            if not isinstance(item, ModeChange):
                est.add(item, fit=False)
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
