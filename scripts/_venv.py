"""Re-execute a user script inside the project's .venv (imported first by each script)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / ".venv"


def ensure_venv() -> None:
    """Run the calling script with .venv's interpreter, or say how to create it."""
    if Path(sys.prefix).resolve() == VENV.resolve():
        return
    python = VENV / "bin" / "python"
    if not python.exists():
        sys.stderr.write(f"platoon is not set up yet: run `make setup` in {ROOT} (or `make demo`).\n")
        sys.exit(1)
    os.execv(str(python), [str(python), *sys.argv])
