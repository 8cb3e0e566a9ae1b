"""Hostile §7 transition-model files (issue 12): only a regular file, only a transition matrix, one error."""

import os
import time

import numpy as np
import pytest

from irldc_core import ArenaWorld
from irldc_core.domains.arena import load_transition_model, save_transition_model


@pytest.fixture(scope="module")
def world():
    return ArenaWorld()


def saved(tmp_path, world, **changes):
    path = tmp_path / "model.npz"
    save_transition_model(path, world, [])
    with np.load(path) as f:
        fields = {k: f[k] for k in f.files}
    fields.update(changes)
    for key in [k for k, v in fields.items() if v is None]:
        del fields[key]
    np.savez_compressed(path, **fields)
    return path


def test_a_fifo_is_refused_at_once(tmp_path, world):
    fifo = tmp_path / "model.npz"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    with pytest.raises(ValueError, match="not a regular file"):
        load_transition_model(fifo, world)
    assert time.monotonic() - t0 < 5


@pytest.mark.parametrize("change, problem", [
    ({"shape": None}, "no shape"),
    ({"indices": np.array([10 ** 6] * 10)}, "not a sparse transition matrix"),
    ({"shape": np.array([[1, 2], [3, 4]])}, "does not fit"),
    ({"data": None, "indices": None}, "no data, indices"),
])
def test_a_broken_model_is_one_error_naming_the_file(tmp_path, world, change, problem):
    path = saved(tmp_path, world, **change)
    with pytest.raises(ValueError, match=problem) as info:
        load_transition_model(path, world)
    assert str(path) in str(info.value)


def test_rows_that_are_not_distributions_are_refused(tmp_path, world):
    path = tmp_path / "model.npz"
    save_transition_model(path, world, [])
    with np.load(path) as f:
        fields = {k: f[k] for k in f.files}
    data = fields["data"].copy()
    data[0] = 5.0
    np.savez_compressed(path, **dict(fields, data=data))
    with pytest.raises(ValueError, match=r"sums to"):
        load_transition_model(path, world)
    data[0] = np.nan
    np.savez_compressed(path, **dict(fields, data=data))
    with pytest.raises(ValueError, match="non-finite"):
        load_transition_model(path, world)
    path.write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(ValueError, match="not a transition model file"):
        load_transition_model(path, world)
