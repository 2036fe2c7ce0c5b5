"""A sweep checks a covering subset of its jobs before it launches any: every config
group choice composed once, every plain value applied to the first job's config."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np

from dough_framework.experiments.sweep_check import covering


def test_covering_jobs_hold_every_override_in_order() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        keys = [f"k{i}" for i in range(int(rng.integers(1, 5)))]
        values = {k: [f"{k}={v}" for v in range(int(rng.integers(1, 6)))] for k in keys}
        batch = [[*job, "fixed=1"] for job in itertools.product(*values.values())]
        chosen = covering(batch)
        assert {o for job in chosen for o in job} == {o for job in batch for o in job}
        positions = [batch.index(job) for job in chosen]
        assert positions == sorted(positions)  # jobs of the batch, in its order
        longest = max(len(v) for v in values.values())
        assert longest <= len(chosen) <= 1 + sum(len(v) - 1 for v in values.values())


def test_only_group_choices_need_a_composed_job() -> None:
    batch = [
        [f"shrink={s}", f"seed={k}"] for s in ("disabled", "forward", "side") for k in range(30)
    ]
    chosen = covering(batch, lambda o: o.startswith("shrink="))
    assert chosen == [batch[0], batch[30], batch[60]]  # the first job, one per shrink mode
    assert covering([], lambda o: True) == []


def sweep_fails(tmp_path: Path, *overrides: str) -> str:
    """stderr of a sweep of ``overrides`` that must fail before launching any job."""
    sweep = tmp_path / "sweep"
    proc = subprocess.run(
        [sys.executable, "-m", "dough_framework.cli", "run", "-m", *overrides]
        + ["max_rolls=0", f"hydra.sweep.dir={sweep}"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode != 0
    assert not list(sweep.glob("**/.hydra"))  # no job was launched
    return proc.stderr


def test_a_bad_plain_value_fails_before_any_run(tmp_path: Path) -> None:
    err = sweep_fails(tmp_path, "seed=0,1,abc", "start_point=highest_point,centroid_2d")
    assert "seed=abc" in err and "could not be converted to Integer" in err
    err = sweep_fails(tmp_path, "seed=0,1", "no_such_key=1,2")
    assert "no_such_key" in err


def test_a_bad_value_anywhere_in_the_sweep_fails_before_any_run(tmp_path: Path) -> None:
    err = sweep_fails(tmp_path, "seed=0,1,2", "start_point=highest_point,centroid_2d,no_such_start")
    assert "no_such_start" in err
