"""The installed distribution: one import namespace (``mdlsim``) over the repository's folders."""
from __future__ import annotations

import subprocess
import tomllib
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = ("dsl", "compiler", "stdlib", "models")


def _declared() -> tuple[dict, list]:
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    return tool["package-dir"], tool["packages"]


def test_every_package_folder_is_declared_under_the_namespace():
    package_dir, packages = _declared()
    assert package_dir == {f"mdlsim.{f}": f for f in FOLDERS}
    found = sorted("mdlsim." + ".".join(p.parent.relative_to(ROOT).parts)
                   for f in FOLDERS for p in (ROOT / f).rglob("__init__.py")
                   if "__pycache__" not in p.parts)
    assert sorted(packages) == found


@pytest.mark.slow
def test_a_clean_install_adds_only_the_mdlsim_namespace(tmp_path):
    env = tmp_path / "venv"
    venv.create(env, with_pip=True)
    python = env / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--no-deps", str(ROOT)],
                   check=True, capture_output=True, cwd=tmp_path)
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               check=True, capture_output=True, text=True).stdout.strip())
    before = {"pip", "_distutils_hack", "setuptools", "pkg_resources", "__pycache__"}
    added = {p.name for p in site.iterdir()
             if not p.name.endswith((".dist-info", ".pth")) and p.name not in before}
    assert added == {"mdlsim"}
    installed = site / "mdlsim"
    assert (installed / "dsl" / "grammar.lark").is_file()
    assert (installed / "models" / "BasicPowertrain.mdl").is_file()
    assert (installed / "stdlib" / "Powertrain" / "Vehicle").is_dir()
    assert (installed / "stdlib" / "cycles" / "ftp75.csv").is_file()
    assert (installed / "stdlib" / "Modelica" / "Units" / "SI.mdl").is_file()
    assert (installed / "stdlib" / "StateSelect.mdl").is_file()
    # the electric car's tables and FASTSim's vehicle file it is read from
    assert (installed / "models" / "ElectricCar_machine.csv").is_file()
    assert (installed / "models" / "fastsim" / "2016_Nissan_Leaf_30_kWh_thrml.yaml").is_file()
    # the installed copy is importable from anywhere (not the source tree)
    out = subprocess.run([str(python), "-c", "import mdlsim.dsl.ast as a; print(a.__file__)"],
                         check=True, capture_output=True, text=True, cwd=tmp_path).stdout
    assert str(installed) in out
