"""Subprocesses of these tests (`python -m benchmark ...`, from any working directory) run
this checkout's code: its root goes first on PYTHONPATH, ahead of an installed copy."""
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
