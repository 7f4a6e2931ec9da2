"""method="compiled" where the compiled path cannot run: the scipy path, with the reason.

These run without numba too (then every case falls back for that reason).
"""
import numpy as np
import pytest

from fo_helpers import mdl_model
from mdlsim.stdlib.runtime import forward_compiled

#: the numba kernels' first compile takes minutes in a fresh clone (README: the slow tests)
pytestmark = pytest.mark.slow

T = np.linspace(0.0, 3.0, 31)


def _lsoda(mod, u, **kw):
    return mod.simulate(T, u, rtol=1e-8, **kw)


def test_arbitrary_callable_input_falls_back():
    mod = mdl_model("Halving")
    res = mod.simulate(T, lambda t, x, y: [1.0], method="compiled", rtol=1e-8)
    assert res.stats["method"].startswith("LSODA (the compiled path is not used: ")
    if forward_compiled.numba_available():
        assert "arbitrary callable" in res.stats["method"]
    ref = _lsoda(mod, lambda t, x, y: [1.0])
    assert np.array_equal(res.x, ref.x)


def test_without_numba_falls_back(monkeypatch):
    monkeypatch.setattr(forward_compiled, "numba_available", lambda: False)
    mod = mdl_model("Switch")
    res = mod.simulate(T, None, method="compiled", rtol=1e-8)
    assert res.stats["method"] == ("LSODA (the compiled path is not used: numba cannot be imported "
                                   "(pip install numba))")
    assert np.array_equal(res.x, _lsoda(mod, None).x)
    assert res.stats["events"] == 1


def test_module_without_compiled_flavour_falls_back(monkeypatch):
    mod = mdl_model("Decay")
    monkeypatch.setattr(mod, "NUMBA_READY", False)
    res = mod.simulate(T, None, method="compiled:rodas4", rtol=1e-8)
    assert res.stats["method"].startswith("LSODA (the compiled path is not used: ")
    if forward_compiled.numba_available():
        assert "NUMBA_READY is false" in res.stats["method"]


def test_a_driver_that_is_not_a_pid_falls_back():
    mod = mdl_model("Halving")

    class Bound:
        n_states = 0

        def initial_state(self):
            return np.zeros(0)

        def control(self, t, z, y):
            return np.ones((1,) + np.shape(t))

        def state_derivative(self, t, z, y):
            return np.zeros((0,) + np.shape(t))

    class Driver:
        def bind(self, module):
            return Bound()

    res = mod.simulate(T, Driver(), method="compiled", rtol=1e-8)
    assert res.stats["method"].startswith("LSODA (the compiled path is not used: ")
    if forward_compiled.numba_available():
        assert "not a PID driver" in res.stats["method"]
    assert np.allclose(res.u, 1.0)


def test_the_default_method_is_still_the_scipy_path():
    res = mdl_model("Decay").simulate(T, None)
    assert "method" not in res.stats or not str(res.stats["method"]).startswith("compiled")


def test_a_process_without_numba(tmp_path):
    # numba made unimportable: the compiled method runs the scipy path and says so
    import subprocess
    import sys
    code = (
        "import sys; sys.modules['numba'] = None\n"
        "import numpy as np\n"
        "from fo_helpers import mdl_model\n"
        "res = mdl_model('Decay').simulate(np.linspace(0, 1, 11), None, method='compiled')\n"
        "print(res.stats['method'])\n"
        "print('numba' in sys.modules and sys.modules['numba'] is not None)\n"
    )
    import os
    env = dict(os.environ)
    here = os.path.dirname(__file__)
    root = os.path.dirname(os.path.dirname(here))
    env["PYTHONPATH"] = os.pathsep.join([here, root, env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=str(tmp_path),
                         timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert lines[0] == "LSODA (the compiled path is not used: numba cannot be imported (pip install numba))"
    assert lines[1] == "False"
