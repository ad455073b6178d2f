"""Shared bits of the teaching examples: where plots go, and the fast switch CI uses."""
from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

#: CI runs every example with LTLKIT_FAST=1 (smaller batches, fewer epochs)
FAST = os.environ.get("LTLKIT_FAST", "") not in ("", "0")
#: plots and files land here (override with LTLKIT_OUT)
OUT = Path(os.environ.get("LTLKIT_OUT", Path(__file__).resolve().parent / "out"))
OUT.mkdir(parents=True, exist_ok=True)
DATA = Path(__file__).resolve().parent / "data"
