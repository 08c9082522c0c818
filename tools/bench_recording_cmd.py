"""``python -m tools.bench_recording_cmd``: what a Rerun recording costs per step (time
beside ``env.step``, bytes on disk), from :func:`ecl_sim.recording_bench.bench_recording`.
The result is printed as JSON after the one-line summary."""

from __future__ import annotations

import argparse
import json

from ecl_sim.recording import DEPTH_FORMATS
from ecl_sim.recording_bench import bench_recording


def add_arguments(ap) -> None:
    """``[--scene ID] [--steps N] [--size PX] [--out FILE.rrd] [--depth-format u16|f32]``."""
    ap.add_argument("--scene", default="kitchen_0000_p0")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--size", type=int, default=300)
    ap.add_argument("--out", default="/tmp/ecl_bench_recording.rrd")
    ap.add_argument("--depth-format", default="u16", choices=DEPTH_FORMATS)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description="bench_recording: logging cost and size per step")
    add_arguments(ap)
    a = ap.parse_args(argv)
    result = bench_recording(a.scene, a.steps, a.size, a.size, a.out,
                             depth_format=a.depth_format)
    print(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
