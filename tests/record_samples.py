"""Hand-made frames and records for the recording tests, and a file rewriter that
makes bad recordings (dropped messages, other metadata) with the mcap library."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np
from mcap.records import Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from dough_framework.context import RunContext
from dough_framework.plugin_manager import DoughPluginManager
from dough_framework.types import (
    CameraIntrinsics,
    Frame,
    IterationRecord,
    Metrics,
    Observation,
    Plan,
    RollResult,
    Stroke,
    Target,
)

W, H = 320, 240
INTRINSICS = CameraIntrinsics(W, H, 305.0, 305.0, 159.5, 119.5)
CONFIG = {
    "seed": 7,
    "t_max": 300.0,
    "material": {"name": "play_doh"},
    "start_point": {"name": "highest_point"},
    "end_point": {"name": "target"},
    "shrink": {"name": "side"},
    "rig": {"name": "pinhole"},
}


def frame(i: int, rng: np.random.Generator, with_points: bool = False) -> Frame:
    """A grey, slightly noisy frame with every optional part filled."""
    c2b = np.array([[0.0, -1, 0, 0.2], [-1, 0, 0, 0.0], [0, 0, -1, 0.6], [0, 0, 0, 1]])
    return Frame(
        index=i,
        stamp=0.25 + 6.9 * i,
        color=np.clip(190 + rng.normal(0, 3, (H, W, 3)), 0, 255).astype(np.uint8),
        depth=rng.integers(0, 1000, (H, W)).astype(np.uint16),
        intrinsics=INTRINSICS,
        camera_to_base=c2b,
        points_camera=rng.random((50, 3)) if with_points else None,
        tactile_n=float(i) * 0.5,
    )


def observation(f: Frame, rng: np.random.Generator) -> Observation:
    mask = np.zeros((H, W), bool)
    return Observation(
        frame_index=f.index,
        stamp=f.stamp,
        mask=mask,
        labels=mask.astype(np.int32),
        n_fragments=1,
        outline=rng.random((12, 2)) * 0.05,
        cloud=rng.random((80, 3)) * 0.05,
        fragment_areas_m2=[0.0025],
    )


def record(i: int, f: Frame, rng: np.random.Generator) -> IterationRecord:
    s = (0.17 + rng.random() * 0.01, rng.random() * 0.01, 0.015)
    e = (0.20, 0.01, 0.015)
    stroke = Stroke("roll", (s[0], s[1], 0.054), (e[0], e[1], 0.054), float(rng.random()))
    metrics = Metrics(
        iou=0.3 + 0.01 * i,
        iou_px=0.31 + 0.01 * i,
        max_height=0.019 - 0.0002 * i,
        chamfer=0.004,
        dough_area_m2=0.0025,
        n_fragments=1,
    )
    plan = Plan(s, e, stroke, predicted_iou=0.32 + 0.01 * i, estimates={"flow_stress_pa": 9e2 + i})
    return IterationRecord(i, f.stamp, metrics, s[2], plan)


def target() -> Target:
    t = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    outline = np.c_[0.172 + 0.05 * np.cos(t), 0.006 + 0.05 * np.sin(t)]
    return Target(
        "circle", outline, np.array([0.172, 0.006]), None, {"center_px": [31, 23], "radius_px": 5}
    )


def context(
    output_dir: Path, config: dict | None = None, pm: DoughPluginManager | None = None
) -> RunContext:
    """A run context for hand-driven observers (an empty plugin manager by default)."""
    cfg = dict(CONFIG if config is None else config)
    plugins = pm or DoughPluginManager()
    return plugins.context(cfg, int(cfg["seed"]), output_dir)


def drive(
    observer: object,
    ctx: RunContext,
    n: int,
    seed: int = 0,
    after: Callable[[int], None] | None = None,
) -> list[IterationRecord]:
    """Call ``observer``'s hooks in the kernel's order (hookspecs.py) for ``n``
    iterations (the last one stops before planning); ``after(i)`` runs after each."""
    rng = np.random.default_rng(seed)
    pm = DoughPluginManager()
    pm.register(observer, name="observer-under-test")
    hook = pm.hook
    records = []
    for i in range(n):
        f = frame(i, rng)
        hook.dough_after_capture(frame=f, ctx=ctx)
        if i == 0:
            hook.dough_run_start(ctx=ctx, target=target())
        obs = observation(f, rng)
        rec = record(i, f, rng)
        hook.dough_after_evaluate(observation=obs, metrics=rec.metrics, target=target(), ctx=ctx)
        if i == n - 1:
            rec = dataclasses.replace(rec, plan=None, height_at_s=None, stop_reason="max rolls")
        else:
            hook.dough_after_plan(record=rec, ctx=ctx)
            roll = RollResult(True, 6.9, press_force_n=4.0 + i, pin_bottom_z=0.01)
            rec = dataclasses.replace(rec, roll=roll)
            hook.dough_after_roll(record=rec, result=roll, ctx=ctx)
        records.append(rec)
        hook.dough_iteration_end(record=rec, ctx=ctx)
        if after is not None:
            after(i)
    hook.dough_run_end(ctx=ctx, records=records, stop_reason="max rolls")
    return records


def rewrite(
    src: Path,
    dst: Path,
    keep: Callable[[str, int], bool] = lambda topic, n: True,
    metadata: dict[str, str] | None = None,
    profile: str | None = None,
    edit: Callable[[str, int, bytes], bytes] = lambda topic, n, data: data,
) -> None:
    """Copy a recording message by message: drop the ``n``-th message of a topic where
    ``keep(topic, n)`` is False, pass each message's data through ``edit``, replace the
    metadata and the header profile if given."""
    with open(src, "rb") as f:
        records = list(StreamReader(f).records)
    header = next(r for r in records if isinstance(r, Header))
    with open(dst, "wb") as out:
        w = Writer(out)
        w.start(profile=header.profile if profile is None else profile, library=header.library)
        schemas: dict[int, int] = {}
        channels: dict[int, tuple[int, str]] = {}
        counts: dict[str, int] = {}
        for r in records:
            if isinstance(r, Metadata):
                w.add_metadata(r.name, metadata if metadata is not None else r.metadata)
            elif isinstance(r, Schema) and r.id not in schemas:
                schemas[r.id] = w.register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel) and r.id not in channels:
                cid = w.register_channel(r.topic, r.message_encoding, schemas[r.schema_id])
                channels[r.id] = (cid, r.topic)
            elif isinstance(r, Message):
                cid, topic = channels[r.channel_id]
                n = counts.get(topic, 0)
                counts[topic] = n + 1
                if keep(topic, n):
                    data = edit(topic, n, r.data)
                    w.add_message(cid, r.log_time, data, r.publish_time, r.sequence)
        w.finish()
