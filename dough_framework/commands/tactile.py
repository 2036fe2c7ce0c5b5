"""``dough tactile``: the tactile experiment (paper's G) on the simulated or the real rig.

Presses every material ``--presses`` times a fixed ``--depth-mm`` into the moulded
dough and writes ``tactile.md`` (table), ``tactile.json`` (all numbers, and the
``press.gain=...`` override each stiffness maps to) and ``<material>.png`` into
``--out``. ``--real`` uses the FSR board (``--port``) and the WidowX behind the bridge
(``--host``/``--bridge-port``) and asks before each press for the dough to be re-moulded.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

from dough_framework.hardware.tactile import (
    PressMeasurement,
    PressTestParams,
    StiffnessToPress,
    markdown_table,
    measure_real,
    measure_sim,
    plot_material,
    report_json,
    summarise,
)
from dough_framework.perception.rig import target_center
from dough_framework.progress import Progress

MATERIALS = ("play_doh", "plasticine", "kinetic_sand")


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "tactile", help="press each material N times: resisting force and compliance"
    )
    parser.add_argument("--materials", nargs="+", default=list(MATERIALS))
    parser.add_argument("--presses", type=int, default=5)
    parser.add_argument("--depth-mm", type=float, default=5.0, help="press depth below the top")
    parser.add_argument("--dough-height-mm", type=float, default=17.5, help="moulded height")
    parser.add_argument("--xy", type=float, nargs=2, default=target_center(), metavar=("X", "Y"))
    parser.add_argument("--seed", type=int, default=0, help="simulation: seed of the moulds")
    parser.add_argument("--out", type=Path, default=Path("outputs/tactile"))
    real = parser.add_argument_group("real rig")
    real.add_argument("--real", action="store_true", help="use the FSR board and the WidowX")
    real.add_argument("--port", default="/dev/ttyACM0", help="FSR board serial port or URL")
    real.add_argument("--r-ref-ohm", type=float, default=3000.0)
    real.add_argument("--v-cc", type=float, default=5.0)
    real.add_argument("--host", default="127.0.0.1", help="the WidowX bridge")
    real.add_argument("--bridge-port", type=int, default=8765)
    real.add_argument("--token-file", default=None)
    press = parser.add_argument_group("stiffness -> press gain of the rolls")
    defaults = StiffnessToPress()
    press.add_argument("--reference", default=defaults.reference)
    press.add_argument("--gain-ref", type=float, default=defaults.gain_ref)
    press.add_argument("--exponent", type=float, default=defaults.exponent)
    press.add_argument("--gain-min", type=float, default=defaults.gain_min)
    press.add_argument("--gain-max", type=float, default=defaults.gain_max)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    params = PressTestParams(
        presses=args.presses,
        depth_m=args.depth_mm / 1000.0,
        dough_height_m=args.dough_height_mm / 1000.0,
        xy=list(args.xy),
    )
    params.check()
    mapping = StiffnessToPress(
        args.reference, args.gain_ref, args.exponent, args.gain_min, args.gain_max
    )
    source = "real rig" if args.real else "simulated rig"
    if args.real:
        measurements = _measure_real(args, params)
    else:
        measurements = {}
        with Progress(len(args.materials), "tactile", "materials") as progress:
            for material in args.materials:
                measurements[material] = measure_sim(material, params, args.seed)
                progress.update(note=f"{material}: {params.presses} presses")
    summaries = summarise(measurements, mapping)
    args.out.mkdir(parents=True, exist_ok=True)
    table = markdown_table(summaries, source)
    (args.out / "tactile.md").write_text(table)
    data = report_json(summaries, measurements, params, mapping, source)
    (args.out / "tactile.json").write_text(json.dumps(data, indent=2) + "\n")
    for summary in summaries:
        path = args.out / f"{summary.material}.png"
        plot_material(summary, measurements[summary.material], str(path), source)
    print(table, end="")
    for material, override in data["overrides"].items():
        print(f"{material}: dough run material={material} {override}")
    print(f"written to {args.out}")
    return 0


def _measure_real(
    args: argparse.Namespace, params: PressTestParams
) -> dict[str, list[PressMeasurement]]:
    from dough_framework.config import WorkspaceParams
    from dough_framework.hardware.clock import monotonic_clock
    from dough_framework.plugin_manager import build_plugin_manager
    from dough_framework.plugins.sensors.tactile_fsr import TactileFsrParams, open_reader

    pm = build_plugin_manager()
    ctx = pm.context({"workspace": dataclasses.asdict(WorkspaceParams())}, 0, args.out)
    clock = monotonic_clock(ctx)
    fsr = TactileFsrParams(port=args.port, r_ref_ohm=args.r_ref_ohm, v_cc=args.v_cc)
    reader = open_reader(fsr, clock)
    try:
        actuator = pm.registry("actuators").create(
            "widowx",
            ctx,
            {
                "host": args.host,
                "port": args.bridge_port,
                "token_file": args.token_file,
                "timing": dataclasses.asdict(params.timing),
            },
        )
        try:
            return {
                m: measure_real(m, params, actuator, reader, clock, _ask) for m in args.materials
            }
        finally:
            actuator.close()
    finally:
        reader.close()


def _ask(material: str, press: int) -> None:
    input(f"{material}, press {press + 1}: re-mould the dough, put it in place, press Enter ")
