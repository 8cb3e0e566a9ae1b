"""``irldc-highway``: a person teaches the highway with the keyboard (paper §5.2).

The interactive framework of ALGORITHM.md §6 in a terminal, with the person as
the teacher. First the person drives (demonstrations ``D_T``); then the
learner drives with its Boltzmann policy and the person judges each decision
while it is on screen (critiques ``F``; the critiqued pairs join ``D_L``);
every ``--batch`` decisions (when one of them drew a critique) the estimator
re-fits θ by MLIRLDC (§5) and the learner acts on its new policy. The road is redrawn once per decision.

On exit (``q``, Ctrl-C or an error) the terminal is restored and the session —
demonstrations, experience, critiques, θ — is written as JSON to ``--out``. The loop and the
estimator are the graph's own (:class:`HighwayTeaching`), so the session's event log (``--log-dir``)
replays to its θ bit for bit.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import sys
import termios
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional

import numpy as np

from ..estimator import BAD, DEMONSTRATE, GOOD, LEARN, add_flag, flag_problem, parameter, parameters
from ..evaluation import Scorer
from ..failures import ConfigError, command
from ..feedback import DEMO_WEIGHT
from ..limits import write_replacing
from ..teaching.bodies import HighwayBody
from ..teaching.local import SIMULATED, LocalSession, open_local_session
from ..teaching.rules import refusal_words
from ..teaching.settings import Settings
from .highway import LEFT, NO_OP, RIGHT, SLOW_DOWN, SPEED_UP, HighwayWorld
from .highway_view import render_road
from .spec import DomainError

# Key bindings are data (teleop_twist_keyboard style): key name -> meaning.
DRIVE_KEYS = {"left": LEFT, "a": LEFT, "right": RIGHT, "d": RIGHT, "up": SPEED_UP, "w": SPEED_UP,
              "down": SLOW_DOWN, "s": SLOW_DOWN, " ": NO_OP, ".": NO_OP}
CRITIQUE_KEYS = {"g": GOOD, "+": GOOD, "b": BAD, "-": BAD}
PASS_KEYS = (" ", ".", "n")
ESCAPES = {"\x1b[A": "up", "\x1b[B": "down", "\x1b[C": "right", "\x1b[D": "left",
           "\x1bOA": "up", "\x1bOB": "down", "\x1bOC": "right", "\x1bOD": "left"}
HELP = {
    DEMONSTRATE: "you drive:  <- / a  left   -> / d  right   ^ / w  speed up   v / s  slow down   "
                 "space  keep going   |  l  let the learner drive   q  quit",
    LEARN: "the learner drives:  g  good   b  bad   space  no comment   |  u  update now   "
           "t  take the wheel   q  quit",
}


class KeyReader:
    """Single keys from a terminal in cbreak mode; arrow escapes become ``"up"``, ``"left"``, ..."""

    def __init__(self, fd):
        self.fd = fd
        self._buffer = ""

    def get(self, timeout=None) -> Optional[str]:
        """The next key, or ``None`` after ``timeout`` seconds (``None``: wait for ever)."""
        if not self._buffer and not self._fill(timeout):
            return None
        if self._buffer.startswith("\x1b"):
            # An escape sequence may arrive split over reads: wait briefly for the rest.
            while len(self._buffer) < 3 and self._fill(0.05):
                pass
            for seq, name in ESCAPES.items():
                if self._buffer.startswith(seq):
                    self._buffer = self._buffer[len(seq):]
                    return name
            self._buffer = self._buffer[1:]
            return "escape"
        key, self._buffer = self._buffer[0], self._buffer[1:]
        return key.lower() if key.isalpha() else key

    def _fill(self, timeout):
        ready, _, _ = select.select([self.fd], [], [], timeout)
        if not ready:
            return False
        data = os.read(self.fd, 64)
        if not data:
            raise EOFError("the terminal closed")
        self._buffer += data.decode("utf-8", errors="replace")
        return True


@dataclass
class Session:
    """What the person taught: ``demos (N, 2)``, ``experience (M, 2)``, ``critiques (M, 3)``."""
    demos: List[tuple] = field(default_factory=list)
    experience: List[tuple] = field(default_factory=list)
    critiques: List[tuple] = field(default_factory=list)
    updates: int = 0

    def arrays(self):
        return (np.array(self.demos, dtype=np.int64).reshape(-1, 2),
                np.array(self.experience, dtype=np.int64).reshape(-1, 2),
                np.array(self.critiques, dtype=np.int64).reshape(-1, 3))


class HighwayTeaching:
    """The teaching loop over a terminal: ``run()`` until the person quits.

    The graph's own code in this process (:mod:`irldc_core.teaching.local`): the learner's acting loop drives
    a :class:`~irldc_core.teaching.bodies.HighwayBody`, the reward estimator's session takes its records into
    its Estimator and its log (in ``log_dir``, default ``sessions/`` beside ``out``); the clock is simulated,
    moved by the person's keys (an unanswered decision's window ends when the next key or ``pace`` comes)."""

    def __init__(self, world, keys, out, *, beta=5.0, epsilon=0.0, batch=10, pace=0.0, episode_len=50,
                 colour=True, seed=0, scorer=None, demo_weight=DEMO_WEIGHT, log_dir=None):
        self.world, self.keys, self.out = world, keys, out
        self._saved = False                         # the record is written (then only this file is replaced)
        self.pace, self.episode_len, self.colour = pace, episode_len, colour
        self.scorer = scorer
        self.rng = np.random.default_rng(seed)
        self.params = parameters({"beta": beta, "epsilon": epsilon, "batch": batch, "batch_mode": "steps",
                                  "demo_weight": demo_weight})
        self.log_dir = Path(out).parent / "sessions" if log_dir is None else Path(log_dir)
        self.local: Optional[LocalSession] = None   # open() makes it and its session log (main, or run())
        self.session = Session()
        self.mode = DEMONSTRATE
        self.decision = 0
        self.message = ""

    @property
    def est(self):
        return None if self.local is None else self.local.est

    def open(self):
        """The estimator's session (its log) and the learner's loop, in demonstrate mode."""
        session = open_local_session(self.world, self.params, self.log_dir, "irldc-highway")
        body = HighwayBody(self.world, self.rng.integers(2**32))
        self.local = LocalSession(self.world, session, body, np.random.default_rng(self.rng.integers(2**32)),
                                  Settings(episode_length=self.episode_len, **SIMULATED), on_update=self._updated)
        self.local.set_mode(DEMONSTRATE)

    # ---- drawing
    def draw(self, state=None, action=None, critique=None):
        title = f"IRLDC highway - {'you drive' if self.mode == DEMONSTRATE else 'the learner drives'}"
        demos, _, crit = self.session.arrays()
        status = (f" demonstrations {len(demos)}   critiques {len(crit)} "
                  f"(bad {int((crit[:, 2] < 0).sum()) if len(crit) else 0})   updates {self.session.updates}")
        if self.scorer is not None and self.session.updates:
            status += f"   score {self.scorer.normalised(self.est.theta):.2f}"
        state = self.local.body.state() if state is None else state
        lines = render_road(self.world, state, action, step=self.decision, critique=critique,
                            colour=self.colour, title=title, status=status)
        lines += ["", HELP[self.mode], self.message]
        sys.stdout.write("\x1b[H\x1b[2J" + "\r\n".join(lines) + "\r\n")
        sys.stdout.flush()

    # ---- the loop
    def run(self):
        if self.local is None:
            self.open()
        self.draw()
        while True:
            if self.mode == DEMONSTRATE:
                if not self._demonstrate_once():
                    return
            elif not self._learn_once():
                return

    def close(self):
        """The loop stops (a decision still in its window is recorded) and the log is closed."""
        if self.local is not None:
            self.local.close()

    def _demonstrate_once(self):
        key = self.keys.get()
        if key == "q":
            return False
        if key == "l":
            self._hand_over()
        elif key in DRIVE_KEYS:
            action, state = DRIVE_KEYS[key], self.local.body.state()
            refused = self.local.demonstrate(action)
            if refused is None:
                self.session.demos.append((state, action))
                self.message = f"you: {self.world.describe(state, action)}"
                self.decision += 1
            else:
                self.message = refusal_words(refused, mode=self.mode, what="action")
        self.draw()
        return True

    def _hand_over(self):
        self.mode = LEARN
        self.message = "learning from your demonstrations ..."
        self.draw()
        self.local.set_mode(LEARN)          # the estimator fits on the demonstrations (ordered stream)
        self.message = "the learner drives: judge each decision"

    def _learn_once(self):
        d = self.local.next_decision()      # chosen by the loop from the estimator's latest policy, and executed
        self.draw(d.state, d.action)
        key = self.keys.get(self.pace if self.pace > 0 else None)
        if key == "q":
            return False
        if key == "t":
            self.decision += 1
            self.mode = DEMONSTRATE
            self.local.set_mode(DEMONSTRATE)
            self.local.tick()               # the decision's window ends: its record goes before the change
            self.message = "you drive again"
            self.draw()
            return True
        critique = CRITIQUE_KEYS.get(key)
        if critique is not None and self.local.critique(d.step, critique).accepted:
            self.session.experience.append((d.state, d.action))
            self.session.critiques.append((d.state, d.action, critique))
            self.draw(d.state, d.action, critique)
        self.decision += 1
        if key == "u":
            self.message = "updating the reward (MLIRLDC) ..."
            self.draw(d.state, d.action)
            self.local.update("request")      # the node's irldc/update_reward: logged, so a replay makes it too
        return True

    def _updated(self, update):
        self.session.updates = self.est.updates
        self.message = f"updated with {self.est.counts['critiques']} critiques"

    # ---- the record
    def save(self):
        demos, experience, critiques = self.session.arrays()
        record = {
            "domain": self.world.spec.source, "domain_sha256": self.world.spec.sha256,
            "feature_names": list(self.world.feature_names), "action_names": list(self.world.action_names),
            "demos": demos.tolist(), "experience": experience.tolist(), "critiques": critiques.tolist(),
            "theta": self.est.theta.tolist() if self.session.updates else None,
            "updates": self.session.updates, "decisions": self.decision,
            "beta": self.params["beta"], "epsilon": self.params["epsilon"], "demo_weight": self.params["demo_weight"],
            "event_log": None if self.local is None else str(self.local.session.log.path),
        }
        if self.scorer is not None and self.session.updates:
            record["style"] = self.world.style
            record["normalised_score"] = self.scorer.normalised(self.est.theta)
        self.out.parent.mkdir(parents=True, exist_ok=True)
        data = json.dumps(record).encode("utf-8")
        if self._saved:                             # this session's own record, brought up to date atomically
            write_replacing(self.out, data)
        else:                                       # never over another session's: a free name if one appeared
            base, n = self.out, 1
            while True:
                try:
                    fd = os.open(self.out, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
                    break
                except FileExistsError:
                    n += 1
                    self.out = base.with_name(f"{base.stem}-{n}{base.suffix}")
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            self._saved = True
        return record


def parser():
    p = argparse.ArgumentParser(prog="irldc-highway", description=(
        "Teach the highway your driving style with the keyboard: drive first (demonstrations), "
        "then judge the learner's decisions (critiques); the learner re-estimates its reward by "
        "MLIRLDC (ALGORITHM.md §5, §6)."))
    p.add_argument("--domain", default="highway", help="highway domain YAML or shipped name (default: %(default)s)")
    p.add_argument("--style", default=None,
                   help="a style of the domain to score the learner against (e.g. style1); default: none")
    add_flag(p, "batch", "decisions per MLIRLDC update")
    p.add_argument("--pace", type=float, default=1.5,
                   help="seconds the learner waits for your judgement per decision; 0 = until a key (default: %(default)s)")
    add_flag(p, "beta")
    add_flag(p, "epsilon")
    add_flag(p, "demo_weight", parameter("demo_weight").description + "; 1 if you will only say 'bad'")
    p.add_argument("--episode-len", type=int, default=50, help="decisions per drive (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the traffic (default: %(default)s)")
    p.add_argument("--out", default=None,
                   help="session record, a new file: an existing one is refused, never overwritten "
                        "(default: out/highway/session-<UTC time>.json)")
    p.add_argument("--log-dir", default=None,
                   help="folder of the session's event log, the reward estimator's log (default: sessions/ beside "
                        "--out); irldc_core.teaching.sessions.replay_log refits θ from it")
    p.add_argument("--no-colour", action="store_true", help="no ANSI colours")
    return p


@command("irldc-highway")
def main(argv=None):
    args = parser().parse_args(argv)
    if args.out is None:
        args.out = str(Path("out/highway") / f"session-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}.json")
    problem = (f"--out {args.out}: exists (another session's record?): not overwriting it; choose another --out"
               if os.path.lexists(args.out) else
               "--episode-len: must be ≥ 1" if args.episode_len < 1 else
               f"--seed {args.seed}: must be 0..{2**32 - 1}" if not 0 <= args.seed < 2**32 else
               "--pace: must be 0..3600 seconds" if not 0 <= args.pace <= 3600 else      # NaN too
               flag_problem(args, ("batch", "beta", "epsilon", "demo_weight")))
    if problem:
        print(f"irldc-highway: {problem}", file=sys.stderr)
        return 2
    try:
        world = HighwayWorld(args.domain, style=args.style)
    except (DomainError, ValueError) as exc:
        print(f"irldc-highway: {exc}", file=sys.stderr)
        return 2
    scorer = Scorer(world.mdp, world.true_theta) if args.style is not None else None
    fd = sys.stdin.fileno()
    if not os.isatty(fd):
        print("irldc-highway: needs an interactive terminal (stdin is not a tty)", file=sys.stderr)
        return 2
    teaching = HighwayTeaching(world, KeyReader(fd), Path(args.out), beta=args.beta, epsilon=args.epsilon,
                               batch=args.batch, pace=args.pace, episode_len=args.episode_len,
                               colour=not args.no_colour, seed=args.seed, scorer=scorer,
                               demo_weight=args.demo_weight, log_dir=args.log_dir)
    try:
        teaching.open()                        # the session log, before the terminal is taken
    except ConfigError as exc:
        print(f"irldc-highway: --log-dir: {exc}", file=sys.stderr)
        return 2
    saved = termios.tcgetattr(fd)
    interrupted, record, save_error, log_error = False, None, None, None
    try:
        tty.setcbreak(fd)
        sys.stdout.write("\x1b[?25l")          # hide the cursor while the road is drawn
        teaching.run()
    except (KeyboardInterrupt, EOFError):
        interrupted = True
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        sys.stdout.write("\x1b[?25h\r\n")
        sys.stdout.flush()
        try:                                   # the decision still in its window goes into the log
            teaching.close()
        except OSError as exc:                 # the log failed (irldc_core.experience_log.LogWriteError): said below
            log_error = exc
        try:                                   # whatever ended the session, keep what was taught
            record = teaching.save()
        except OSError as exc:
            save_error = exc
    if save_error is not None:
        print(f"irldc-highway: {teaching.out}: cannot write the session: {save_error.strerror or save_error}",
              file=sys.stderr)
        return 1
    if log_error is not None:
        print(f"irldc-highway: {log_error}", file=sys.stderr)
        return 1
    demos, critiques = record["demos"], record["critiques"]
    print(f"irldc-highway: {'interrupted; ' if interrupted else ''}saved {len(demos)} demonstrations and "
          f"{len(critiques)} critiques to {teaching.out}")
    if record.get("normalised_score") is not None:
        print(f"irldc-highway: normalised score against {record['style']}: {record['normalised_score']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
