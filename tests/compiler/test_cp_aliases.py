"""Any name of a variable is taken where a name is taken (issue 16): the rotor's angle is the state
``phi_out`` after alias elimination (the declared output ``phi_out = rotor.phi``), and
``rotor.phi`` is accepted by --at and --eta and answers in a result.

Reference: phi' = y - phi with phi(0) = 0 and y = sin t gives phi = (sin t - cos t + e^-t) / 2.
"""
from __future__ import annotations

import numpy as np

from .helpers import module, write

ROTOR = """
model Rotor
  parameter Real J = 0.5;
  parameter Real d = 0.2;
  Real phi(start = 0);
  Real w(start = 0);
  Real tau;
equation
  der(phi) = w;
  J*der(w) = tau - d*w;
end Rotor;
"""
DRIVE = """
model Drive "A rotor driven by a torque; its angle is also the output phi_out"
  Rotor rotor;
  input Real u(start = 0);
  output Real y;
  output Real phi_out;
equation
  rotor.tau = u;
  phi_out = rotor.phi;
  y = rotor.w + rotor.phi;
  annotation(inverse(inputs = {u}, outputs = {y}));
end Drive;
"""


def _drive(tmp_path):
    write(tmp_path, "Rotor", ROTOR)
    return write(tmp_path, "Drive", DRIVE)


def test_at_and_eta_by_alias(tmp_path, cli):
    path = _drive(tmp_path)
    inv = module(path, "inverse", at=(("rotor.phi", 0.3),))
    assert inv.ETA == ("phi_out",) and inv.OPERATING_POINT["phi_out"] == 0.3
    rc, out, err = cli("info", path, "--at", "rotor.phi=0.3")
    assert rc == 0, err
    assert "with rotor.phi=0.3 given" in out
    rc, out, err = cli("info", path, "--eta", "rotor.phi")
    assert rc == 0 and "eta = (phi_out): given by the command line" in out, err
    rc, _, err = cli("info", path, "--at", "rotor.ph=0.3")
    assert rc == 1 and "'rotor.ph' is not a state or input of the model (nor an alias of one)" in err
    assert "did you mean 'rotor.phi'" in err


def test_result_answers_to_every_name(tmp_path):
    inv = module(_drive(tmp_path), "inverse")
    t = np.linspace(0.0, 2.0, 2001)
    res = inv.simulate(t, {"y": np.array([np.sin(t), np.cos(t)])}, eta0=[0.0])
    phi = (np.sin(t) - np.cos(t) + np.exp(-t)) / 2
    np.testing.assert_allclose(res["rotor.phi"], phi, atol=1e-6)
    np.testing.assert_array_equal(res["rotor.phi"], res["phi_out"])
    np.testing.assert_array_equal(res["rotor.tau"], res["u"])
    np.testing.assert_allclose(res["rotor.w"], np.sin(t) - phi, atol=1e-6)
