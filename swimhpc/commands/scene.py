"""``swimhpc describe`` and ``swimhpc simulate``: one scene."""

from __future__ import annotations

import argparse
import json
import math
import tomllib

from swimhpc.errors import SceneError


def parse_assignment(text: str) -> tuple[str, object]:
    """``key.path=value`` with a TOML value (``20``, ``"rpy"``, ``true``); bare words are strings."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise SceneError(text, "an override must look like key.path=value")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return key, parsed


def _overrides(items: list[str] | None) -> dict[str, object]:
    return dict(parse_assignment(s) for s in items or [])


def _describe(args: argparse.Namespace) -> int:
    from swimhpc.describe import describe, render_tree, to_json
    from swimhpc.scene.load import load_scene

    info = describe(load_scene(args.scene, _overrides(args.set)))
    print(to_json(info) if args.json else render_tree(info))
    return 0


def _simulate(args: argparse.Namespace) -> int:
    from swimhpc.api import simulate
    from swimhpc.scene.load import load_scene
    from swimhpc.storage.netcdf import write_atomic

    scene = load_scene(args.scene, _overrides(args.set))
    if args.output and not args.force:
        from pathlib import Path

        if Path(args.output).exists():
            raise SceneError("--output", f"{args.output} exists; refusing to overwrite "
                             "(use --force)")
    ds = simulate(scene)
    summary = {"status": ds.attrs["status"], "diagnostic": ds.attrs["diagnostic"]}
    for name, var in ds.data_vars.items():
        if var.ndim == 0:
            value = float(var)
            summary[name] = None if math.isnan(value) else value
    summary["runtime_s"] = ds.attrs["runtime_s"]
    if args.output:
        write_atomic(ds, args.output, overwrite=args.force)
        summary["output"] = args.output
    print(json.dumps(summary, indent=2) if args.json else
          "  ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                    for k, v in summary.items() if v not in ("", None)))
    return 0 if ds.attrs["status"] == "ok" else 1


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("describe", help="print the assembled model of a scene as a tree")
    p.add_argument("scene", help="scene TOML file")
    p.add_argument("--json", action="store_true", help="print JSON instead of the tree")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scene key, e.g. shaking.amplitude=20 (repeatable)")
    p.set_defaults(handler=_describe)

    p = sub.add_parser("simulate", help="run one scene and print v_n (optionally write NetCDF)")
    p.add_argument("scene", help="scene TOML file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scene key (repeatable)")
    p.add_argument("--output", "-o", help="write the result dataset to this NetCDF file")
    p.add_argument("--force", action="store_true", help="overwrite an existing --output")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=_simulate)
