"""The fixtures of dough_framework.testing (a short sim run, a replay, a plugin manager);
the package's source is importable from a checkout without installing it."""

import sys
from pathlib import Path

from dough_framework.testing import dough_episode, dough_pm, dough_replay  # noqa: F401

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
