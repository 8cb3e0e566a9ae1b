"""The shipped reward_estimator.yaml repeats the Estimator's defaults for a person to read and edit; it
must say what irldc_core.estimator.DEFAULTS says (the e-puck study keys its kept sessions by those)."""

from pathlib import Path

import yaml

from irldc_core.estimator import DEFAULTS

CONFIG = Path(__file__).resolve().parents[2] / "src" / "irldc_ros" / "config" / "reward_estimator.yaml"


def test_the_shipped_estimator_config_states_the_estimators_defaults():
    params = yaml.safe_load(CONFIG.read_text())["/**/reward_estimator"]["ros__parameters"]
    shared = sorted(set(params) & set(DEFAULTS))
    assert "demo_weight" in shared and "beta" in shared
    assert {k: params[k] for k in shared} == {k: DEFAULTS[k] for k in shared}
