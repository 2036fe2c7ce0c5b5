"""Where the original rig's reference data lies (``../shared`` beside the repository).

Tests that read it skip when it is absent; nothing of it is ever copied into the tree.
"""

from pathlib import Path

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
REFERENCE = SHARED / "reference" / "robotic-dough-shaping"
CAPTURES = REFERENCE / "captures"
EXP01 = REFERENCE / "logs" / "exp01"
