"""An estimator's session: resume its latest log, or start a new one (docs/GUIDE.md, "Each estimator its own log").

Plain logic, no ROS: the reward estimator node calls :func:`open_session` on start and on
``irldc/reset``, and says the lines it returns. The rules:

- **Its own log.** The latest log in ``log_dir`` whose header names this node is resumed, unless
  another estimator holds it (:class:`irldc_core.experience_log.LogInUse`), it was recorded for
  another domain file, or its header cannot be fitted with (:func:`resume_refusal`): then a new
  session, said in one line.
- **As it was fitted.** A resumed session keeps the parameters its header recorded (so its replay
  gives its live θ), says which differ from the node's, and replays its records and updates into
  the :class:`irldc_core.estimator.Estimator`.
- **Numbering goes on.** A new session after a reset starts at ``first_step``, where the old one
  ended, so a learner's numbering goes on without a gap.
"""

from __future__ import annotations

import time
from typing import Callable, List, Optional, Tuple

from .. import experience_log as xlog
from ..estimator import PARAMETERS, Estimator, ModeChange, Parameter
from ..limits import INT32_MAX
from .session_record import MessageError, recorded_parameters, validate_session_record

Line = Tuple[str, str]      # (level, text) for the node's log

# The reward estimator node's own parameters, besides the Estimator's (irldc_core.estimator.PARAMETERS); all
# read-only (irldc_ros.reward_estimator declares them).
NODE_PARAMETERS = (
    Parameter("domain_file", "grid_10x10", "domain YAML file, or the name of a domain shipped with irldc_core"),
    Parameter("log_dir", "~/.ros/irldc/sessions", "directory of the session logs (one JSON-lines file per session)"),
    Parameter("resume", True, "on start, continue this node's latest session log in log_dir"),
    Parameter("transition_model", "", "§7 transition model (.npz from collect_transitions) to plan on; empty: the "
                                      "domain's nominal model"),
    Parameter("frame_id", "arena", "frame of irldc/reward_map"),
    Parameter("publish_warm", True, "publish the warm start's optimum as soon as it is found, before the restarts "
              "run (a person sees the robot answer at the plain fit's cost), and again if a restart wins; false: "
              "each update's final θ only (a simulated teacher, which judges every estimate it receives)"),
    Parameter("gap_wait", 2.0, "seconds a record that follows a gap in the step numbering waits for the missing "
              "ones: the estimator asks for them again (irldc/session next_step) and the learner sends them on "
              "irldc/experience_again; then it is taken and the rest counted as records missed. 0: take it at "
              "once", 0.0, 600.0),
)


class EstimatorSession:
    """An open session: its :class:`Estimator`, its log and header, and what ``irldc/estimator_status`` says
    (the learner's last mode in the stream, records missed, the last step the latest fit covers and its L).

    :meth:`take` is the one way a record enters: logged (fsync-ed) before it is counted, then fitted on; every
    update (:meth:`take`, :meth:`update`, :meth:`catch_up`) has its final θ logged."""

    def __init__(self, estimator: Estimator, log: xlog.ExperienceLog, header: dict, resumed: bool,
                 lines: List[Line]):
        self.est, self.log, self.header, self.resumed, self.lines = estimator, log, header, resumed, lines
        self.learner_mode: Optional[str] = None
        self.missed = 0
        self.log_likelihood: Optional[float] = None
        # a resumed session's fit covers what its log held; a new one nothing yet
        self.fitted_through = estimator.next_step - 1 if estimator.updates else -1

    def take(self, e, topic: str = "irldc/experience"):
        """Log a record or mode change and hand it to the Estimator: ``(update or None, records missed before
        it, log lines)``. A step beyond the next is records this estimator never received (sent before it
        read the stream, or while it was down): they are not in its log, and counted as missed."""
        est, lines, missed = self.est, [], 0
        if e.step > est.next_step:
            missed = e.step - est.next_step
            self.missed += missed
            lines.append(("warning", f"{topic}: step {e.step} follows step {est.next_step - 1}: {missed} record(s) "
                                     "never received (this session's θ is fitted without them)"))
        if isinstance(e, ModeChange):
            self.log.append_mode(e.step, e.mode)          # durable before it acts
            self.learner_mode = e.mode
            update = est.mode(e)
        else:
            self.log.append_experience(e)                 # durable before it is counted
            update = est.add(e)
        return self._logged(update), missed, lines

    def update(self, reason: str):
        """An update asked for (the ``irldc/update_reward`` service), logged."""
        return self._logged(self.est.update(reason))

    def catch_up(self):
        """The update a crash between a record and its update left undone, if any, logged."""
        return self._logged(self.est.catch_up())

    def _logged(self, update):
        """The update's final θ into the log (the warm θ published before the restarts is not), and the status's
        fit: the last step it covers (every record taken) and its L."""
        if update is not None:
            fit = update.fit
            self.log.append_update(xlog.Update(update.records, self.est.theta.tolist(), fit.log_likelihood,
                                               fit.seconds))
            self.fitted_through, self.log_likelihood = self.est.next_step - 1, float(fit.log_likelihood)
        return update

    def status(self) -> dict:
        """``irldc/estimator_status``'s fields (irldc_ros.messages.pack_estimator_status)."""
        est, c = self.est, self.est.counts
        counts = {"records": c["records"], "demonstrations": c["demonstrations"], "critiques": c["critiques"],
                  "updates": est.updates, "next_step": est.next_step, "records_missed": self.missed}
        return dict(session=self.header["id"], mode=self.learner_mode, fitted_through=self.fitted_through,
                    theta=est.theta, log_likelihood=self.log_likelihood, counts=counts)

    def summary(self, feature_names) -> dict:
        """The ``irldc/update_reward`` service's reply."""
        est = self.est
        pairs, critiques = est.data_sizes()
        out = {"session": self.header["id"], "records": len(est.experience), "pairs": pairs, "critiques": critiques,
               "updates": est.updates, "theta": est.theta.tolist(), "features": list(feature_names),
               "next_step": est.next_step}
        if est.last_fit is not None:
            out.update(log_likelihood=float(est.last_fit.log_likelihood), seconds=float(est.last_fit.seconds))
        return out


def resume_refusal(header: dict, domain_sha256: str) -> Optional[str]:
    """Why the session of a log with ``header`` cannot be resumed on a domain file of ``domain_sha256``
    (None if it can)."""
    if header.get("domain_sha256") != domain_sha256:
        return f"recorded for another domain file ({header.get('domain_file')})"
    try:
        # its parameters are fitted on: they must be in range (a bad first_step alone is ignored, below)
        validate_session_record({k: v for k, v in header.items() if k != "first_step"})
    except MessageError as exc:
        return f"header not usable: {str(exc).split(': ', 1)[-1]}"
    return None


def log_events(events):
    """A log's events (:attr:`irldc_core.experience_log.Loaded.events`) as the Estimator's records."""
    for ev in events:
        yield ModeChange(ev[1], ev[2]) if ev[0] == "mode" else ev[1]


def refit(est: Estimator, events, asked=(), progress: Optional[Callable[[int], None]] = None) -> Estimator:
    """Drive ``est`` through a session's ``events`` in order (:class:`Experience` / :class:`ModeChange`) as the
    live estimator took them: its schedule's updates where they fall, and an update asked for
    (``irldc/update_reward``) wherever ``asked`` — record counts, e.g. of a log's update lines — has one the
    schedule did not make. The same fits in the same order, each warm-started where the live one was: the
    live θ, bit for bit. ``progress(1)`` after each event."""
    asked, fitted = sorted(set(asked)), set()

    def owed():                       # a requested update at the records taken so far, before the next record
        n = len(est.experience)
        while asked and asked[0] <= n:
            if asked.pop(0) == n and n not in fitted and est.update("request") is not None:
                fitted.add(n)

    for ev in events:
        if isinstance(ev, ModeChange):
            update = est.mode(ev)
        else:
            owed()
            update = est.add(ev)
        if update is not None:
            fitted.add(update.records)
        if progress is not None:
            progress(1)
    owed()
    return est


def replay_log(path, mdp) -> Estimator:
    """The Estimator of a session log refitted from its first record (:func:`refit`, at the parameters its
    header recorded): what a reward estimator given the same stream computes."""
    loaded = xlog.load(path, n_states=mdp.n_states, n_actions=mdp.n_actions, n_features=mdp.n_features)
    first = loaded.header.get("first_step", 0)
    est = Estimator(mdp, recorded_parameters(loaded.header), first_step=first if type(first) is int else 0)
    return refit(est, log_events(loaded.events), [u.records for u in loaded.updates])


def open_session(mdp, params: dict, log_dir, node: str, new_header: dict, *, resume: bool, first_step: int = 0,
                 on_warm_fit: Optional[Callable] = None) -> EstimatorSession:
    """The estimator's session: its latest log in ``log_dir`` resumed (``resume``), or a new log whose header
    is ``new_header`` (its ``domain_sha256`` is the domain file's) and whose steps begin at ``first_step``.
    ``params``: the Estimator's parameters (irldc_core.estimator.PARAMETERS) as the node declares them."""
    lines: List[Line] = []
    path = xlog.latest_session(log_dir, node=node) if resume else None
    loaded, log = None, None
    if path is not None:
        loaded = xlog.load(path, n_states=mdp.n_states, n_actions=mdp.n_actions, n_features=mdp.n_features)
        lines += [("warning", w) for w in loaded.warnings]
        refusal = resume_refusal(loaded.header, new_header.get("domain_sha256"))
        if refusal is None:
            try:
                log = xlog.ExperienceLog(path)
            except xlog.LogInUse:
                refusal = "in use by another estimator (each estimator needs its own name or log_dir)"
        if refusal is not None:
            lines.append(("warning", f"{path}: {refusal}: starting a new session"))
            loaded = None
    if loaded is not None:
        header = loaded.header
        recorded = recorded_parameters(header)
        own = {spec.name: recorded.get(spec.name, params[spec.name]) for spec in PARAMETERS}
        differ = {k: v for k, v in own.items() if v != params[k]}
        if differ:        # the session continues as it was fitted, so that its replay gives its live θ
            lines.append(("warning", f"{path}: resuming a session recorded with "
                          + ", ".join(f"{k} {v!r} (this node: {params[k]!r})" for k, v in differ.items())
                          + "; the session keeps its own values (irldc/reset starts a new one with this node's)"))
        first = header.get("first_step", 0)
        if not (type(first) is int and 0 <= first <= INT32_MAX):
            lines.append(("warning", f"{path}: first_step {first!r} is not a step number: ignored"))
            header = {k: v for k, v in header.items() if k != "first_step"}     # nor published
            first = 0
        est = Estimator(mdp, own, on_warm_fit=on_warm_fit, first_step=first)
        for problem in est.restore(log_events(loaded.events), [(u.records, u.theta) for u in loaded.updates]):
            lines.append(("warning", f"{path}: {problem}: skipped"))
        lines.append(("info", f"resumed {path}: {len(est.experience)} records, {est.updates} updates, "
                              f"next step {est.next_step}"))
    else:
        est = Estimator(mdp, params, on_warm_fit=on_warm_fit, first_step=first_step)
        header = {"id": None, "node": node, **new_header, "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        if first_step:
            header["first_step"] = int(first_step)
        log = xlog.ExperienceLog.create(log_dir, header)
        lines.append(("info", f"new session log {log.path}"))
    if not log.locked:
        lines.append(("warning", f"{log.path}: its file system takes no locks: another estimator on this log_dir "
                                 "would not be kept out of it"))
    header = dict(header, id=log.path.stem, log=str(log.path))
    header.pop("kind", None)
    return EstimatorSession(est, log, header, loaded is not None, lines)
