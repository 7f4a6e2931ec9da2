"""The shipped component library and models pass mdlc check; the library files follow the
library's conventions: a within clause that matches the folder, one class per file named like it,
a description on every class and element, a unit on every Real, the thesis' equation numbers in
the comments."""
from __future__ import annotations

import contextlib
import io
from pathlib import Path

import pytest

from mdlsim.compiler import cli
from mdlsim.dsl.parser import parse_file
from .helpers import LIBRARY, MODELS

LIBRARY_FILES = sorted(LIBRARY.rglob("*.mdl"))
MODEL_FILES = sorted(MODELS.glob("*.mdl"))


def _rel(p: Path) -> str:
    return str(p.relative_to(LIBRARY.parents[1]))


#: checking the electric car runs its whole analysis, 15-20 s, the hybrid car 1-2 minutes, the braked
#: basic powertrain about 27 s (its state space): slow tests
SLOW_TO_CHECK = ("ElectricCar.mdl", "HybridCar.mdl", "BasicPowertrainBraked.mdl")


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW_TO_CHECK else p
                                  for p in LIBRARY_FILES + MODEL_FILES], ids=_rel)
def test_mdlc_check_passes(path):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main(["check", str(path)])
    assert status == 0, err.getvalue()
    assert ": ok (" in out.getvalue()


def test_the_library_has_the_expected_classes():
    names = {_rel(p)[len("stdlib/"):-len(".mdl")].replace("/", ".") for p in LIBRARY_FILES}
    expected = {
        "Powertrain.Interfaces.Flange", "Powertrain.Interfaces.FlangeT", "Powertrain.Interfaces.GasPort",
        "Powertrain.Mechanics.Inertia", "Powertrain.Mechanics.IdealGear", "Powertrain.Mechanics.GearBox",
        "Powertrain.Mechanics.SpringDamper", "Powertrain.Mechanics.LaunchClutch",
        "Powertrain.Vehicle.Wheel", "Powertrain.Vehicle.Chassis", "Powertrain.Vehicle.FrictionBrake",
        "Powertrain.Vehicle.PedalSplit",
        "Powertrain.Engine.Throttle", "Powertrain.Engine.IntakeManifold", "Powertrain.Engine.MeanValueTorque",
        "Powertrain.Engine.MeanValueEngine", "Powertrain.Engine.MapEngine",
        "Powertrain.Electric.ElectricMachine", "Powertrain.Electric.Battery", "Powertrain.Electric.ReductionGear",
        "Powertrain.Electric.RegenerativeBrake", "Powertrain.Electric.AuxiliaryLoad",
        "Powertrain.Hybrid.FuelConverter", "Powertrain.Hybrid.EngineCoupling", "Powertrain.Hybrid.EnergyManagement",
        "Powertrain.Diesel.IntakeManifold", "Powertrain.Diesel.ExhaustManifold", "Powertrain.Diesel.Cylinders",
        "Powertrain.Diesel.EGRValve", "Powertrain.Diesel.Turbine", "Powertrain.Diesel.Compressor",
        "Powertrain.Diesel.TurboShaft", "Powertrain.Functions.throttleFlow", "Powertrain.SI",
    }
    assert expected <= names


@pytest.mark.parametrize("path", LIBRARY_FILES, ids=_rel)
def test_library_file_conventions(path):
    tree = parse_file(path)
    assert len(tree.classes) == 1
    cls = tree.classes[0]
    folder = path.parent.relative_to(LIBRARY.parent)
    package = ".".join(folder.parts)
    if path.name == "package.mdl":
        assert cls.name == path.parent.name and cls.kind == "package"
        expected_within = ".".join(folder.parts[:-1]) or None
    else:
        assert cls.name == path.stem
        expected_within = package
    assert (tree.within or None) == expected_within
    problems = []
    for c in [cls, *cls.classes]:
        if not c.description.strip():
            problems.append(f"class {c.name} has no description")
        if c.short_base == "Real" and not any(m.name == "unit" for m in c.short_modifications):
            problems.append(f"type {c.name} has no unit")
        for comp in c.components:
            if not comp.description.strip():
                problems.append(f"{c.name}.{comp.name} has no description")
            if comp.type_name == "Real" and not any(m.name == "unit" for m in comp.modifications):
                problems.append(f"{c.name}.{comp.name} (Real) has no unit")
    assert not problems, problems


# the equations each component implements, as cited in its comments
CITATIONS = {
    "Mechanics/Inertia.mdl": ["(6.1)"],
    "Mechanics/IdealGear.mdl": ["(6.12)"],
    "Mechanics/GearBox.mdl": ["(6.12)"],
    "Mechanics/SpringDamper.mdl": ["(6.20)", "(6.22)"],
    "Vehicle/Wheel.mdl": ["(6.13)"],
    "Vehicle/Chassis.mdl": ["(2.1)", "(6.14)"],
    "Engine/Throttle.mdl": ["(6.10)", "(6.11)"],
    "Engine/IntakeManifold.mdl": ["(6.9)"],
    "Engine/MeanValueTorque.mdl": ["(6.2)", "(6.5)", "(6.6)", "(6.7)", "(6.8)"],
    "Engine/MapEngine.mdl": ["(6.1)"],
    "Diesel/IntakeManifold.mdl": ["(6.28)"],
    "Diesel/ExhaustManifold.mdl": ["(6.29)"],
    "Diesel/Cylinders.mdl": ["(6.30)", "(6.31)", "(6.32)"],
    "Diesel/EGRValve.mdl": ["(6.34)", "(6.35)", "(6.36)"],
    "Diesel/Turbine.mdl": ["(6.39)", "(6.41)", "(6.42)"],
    "Diesel/Compressor.mdl": ["(6.40)", "(6.43)", "(6.44)"],
    "Diesel/TurboShaft.mdl": ["(6.38)"],
}


@pytest.mark.parametrize("name", sorted(CITATIONS))
def test_components_cite_their_equations(name):
    text = (LIBRARY / name).read_text()
    missing = [eq for eq in CITATIONS[name] if eq not in text]
    assert not missing
