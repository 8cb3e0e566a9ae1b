"""irldc-teach and irldc-highway run the graph's own code in one process (irldc_core.teaching.local): their θ is
a replay of their own event log through the reward estimator's code, bit for bit (issue 30)."""

import json

import numpy as np
import pytest

from irldc_core import GridWorld
from irldc_core import experience_log as xlog
from irldc_core.cli import teach_main
from irldc_core.domains.highway import HighwayWorld
from irldc_core.domains.highway_cli import HighwayTeaching
from irldc_core.estimator import OWN, Estimator
from irldc_core.teaching.session_record import recorded_parameters
from irldc_core.teaching.sessions import log_events, open_session, refit, replay_log


@pytest.mark.parametrize("exploration", ["probabilistic", "active"])
def test_irldc_teach_theta_is_the_replay_of_its_own_event_log(tmp_path, exploration):
    assert teach_main(["--budget", "30", "--exploration", exploration, "--out", str(tmp_path), "--no-progress"]) == 0
    run = json.loads((tmp_path / "run.json").read_text())
    theta = np.array(list(run["final_theta"].values()))
    world = GridWorld()
    replayed = replay_log(run["event_log"], world.mdp)
    assert np.array_equal(replayed.theta, theta)                     # bit for bit
    assert replayed.updates == len(run["curve"])                     # stage 1's fit and one per batch
    loaded = xlog.load(run["event_log"])
    assert loaded.header["node"] == "irldc-teach" and loaded.header["domain_sha256"] == world.spec.sha256
    assert [m for _, m in loaded.modes] == ["demonstrate", "learn", "satisfied"]
    assert sum(e.source == OWN and e.critique != 0 for e in loaded.experience) == 30
    assert [u.theta for u in loaded.updates][-1] == list(theta)
    # the reward estimator node's own session (what its irldc/experience callback calls) given the same stream
    # logs the same updates
    again = open_session(world.mdp, recorded_parameters(loaded.header), tmp_path / "again", "/reward_estimator",
                         {"domain_sha256": world.spec.sha256, "parameters": loaded.header["parameters"]}, resume=False)
    for ev in log_events(loaded.events):
        again.take(ev)
    again.log.close()
    relogged = xlog.load(again.log.path)
    assert relogged.events == loaded.events
    assert [(u.records, u.theta) for u in relogged.updates] == [(u.records, u.theta) for u in loaded.updates]


def test_the_replay_tells_a_log_with_one_critique_changed(tmp_path):
    """The comparison above can fail: the same log with one critique turned over refits to another θ."""
    assert teach_main(["--budget", "20", "--out", str(tmp_path), "--no-progress"]) == 0
    run = json.loads((tmp_path / "run.json").read_text())
    mdp = GridWorld().mdp
    loaded = xlog.load(run["event_log"])
    events = list(log_events(loaded.events))
    i = next(i for i, e in enumerate(events) if getattr(e, "source", None) == OWN and e.critique != 0)
    events[i] = events[i]._replace(critique=-events[i].critique)
    turned = refit(Estimator(mdp, recorded_parameters(loaded.header)), events)
    assert not np.array_equal(turned.theta, np.array(list(run["final_theta"].values())))


class Keys:
    """A person at the keyboard, scripted: each ``get`` the next key, then ``q``."""

    def __init__(self, keys):
        self.keys = list(keys)

    def get(self, timeout=None):
        return self.keys.pop(0) if self.keys else "q"


def test_irldc_highway_theta_is_the_replay_of_its_own_event_log(tmp_path, capsys):
    """Demonstrations, a hand-over, critiques and uncommented decisions, an update asked for between two batches
    (``u``: logged, so the replay makes it too), the wheel taken back and handed over again."""
    world = HighwayWorld(style="style1")
    keys = "wdsa. wdl" + "bgb gub" + "ggbb" + "t" + "dw" + "l" + "bbg g"
    teaching = HighwayTeaching(world, Keys(keys), tmp_path / "session.json", batch=3, pace=0.0, colour=False, seed=4)
    teaching.run()
    teaching.close()
    record = teaching.save()
    capsys.readouterr()
    assert len(record["demos"]) == 10 and len(record["critiques"]) == 13
    replayed = replay_log(record["event_log"], world.mdp)
    assert np.array_equal(replayed.theta, np.array(record["theta"]))
    assert replayed.updates == record["updates"] >= 5
    loaded = xlog.load(record["event_log"])
    assert [m for _, m in loaded.modes] == ["demonstrate", "learn", "demonstrate", "learn"]
    assert [[e.state, e.action] for e in loaded.experience if e.source == 0] == record["demos"]
