"""mdlsim run-time library: what generated simulation modules and users import.

The shipped ``.mdl`` component library lives beside this file in ``Powertrain/``.
"""
from pathlib import Path

#: Folder of the shipped ``.mdl`` library (the last entry of the class search path).
MDL_ROOT = Path(__file__).resolve().parent
