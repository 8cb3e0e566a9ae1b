"""numba is an optional accelerator: without it the §2 sweeps run as plain Python and the dense
Newton and policy iteration take their scipy path, with the same numbers."""

import json
import subprocess
import sys

import numpy as np

from irldc_core import soft_solve

SWEEP = """
import sys, json, warnings
sys.modules["numba"] = None                 # as on a machine without numba: `import numba` fails
import numpy as np
from irldc_core.domains.gridworld import GridWorld
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from irldc_core import soft_solve
    world = GridWorld()
    sol = soft_solve(world.mdp, world.true_theta, 5.0, method="sweep", tol=1e-9, jacobian=False)
print(json.dumps({"Q": sol.Q.tolist(), "converged": sol.converged,
                  "warnings": [str(w.message) for w in caught if "numba" in str(w.message)]}))
"""


def test_without_numba_the_sweep_falls_back_to_python_with_one_line_saying_what_to_install():
    from irldc_core.domains.gridworld import GridWorld
    proc = subprocess.run([sys.executable, "-c", SWEEP], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["converged"]
    (warning,) = out["warnings"]
    assert "\n" not in warning and "pip install numba" in warning
    world = GridWorld()
    compiled = soft_solve(world.mdp, world.true_theta, 5.0, method="sweep", tol=1e-9, jacobian=False)
    np.testing.assert_allclose(np.array(out["Q"]), compiled.Q, rtol=1e-12, atol=1e-12)


DENSE = """
import sys, json, warnings
sys.modules["numba"] = None
import numpy as np
warnings.simplefilter("ignore")
from irldc_core import _kernels, soft_solve
from irldc_core.planning import hard_q
from irldc_core.domains.gridworld import GridWorld
world = GridWorld()
sol = soft_solve(world.mdp, world.true_theta, 5.0)
Q, policy = hard_q(world.mdp, world.mdp.reward(world.true_theta))
print(json.dumps({"compiled": _kernels.COMPILED, "Q": sol.Q.tolist(), "dQ": sol.dQ.tolist(),
                  "hardQ": Q.tolist(), "policy": policy.tolist()}))
"""


def test_without_numba_newton_and_policy_iteration_take_the_scipy_path_with_the_same_numbers():
    from irldc_core import _kernels
    from irldc_core.domains.gridworld import GridWorld
    from irldc_core.planning import hard_q
    proc = subprocess.run([sys.executable, "-c", DENSE], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["compiled"] is False and _kernels.COMPILED
    world = GridWorld()
    sol = soft_solve(world.mdp, world.true_theta, 5.0)
    Q, policy = hard_q(world.mdp, world.mdp.reward(world.true_theta))
    np.testing.assert_allclose(np.array(out["Q"]), sol.Q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array(out["dQ"]), sol.dQ, rtol=0, atol=1e-7)
    np.testing.assert_allclose(np.array(out["hardQ"]), Q, rtol=0, atol=1e-9)
    assert out["policy"] == policy.tolist()
