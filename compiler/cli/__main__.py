"""``python -m mdlsim.compiler.cli``: the same as ``mdlc``."""
import sys

from . import main

sys.exit(main())
