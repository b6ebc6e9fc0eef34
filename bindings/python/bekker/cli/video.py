"""``python -m bekker video``: a baseline or a saved policy driving a scenario, recorded to MP4 or
GIF (:mod:`bekker.video`)."""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence

from bekker.errors import ConfigError
from bekker.video import record

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m bekker video``."""
    parser = argparse.ArgumentParser(
        prog="bekker video", description="record a baseline or a saved policy to MP4 or GIF"
    )
    parser.add_argument("--scenario", default="paper-ditch", help="a built-in or a JSON file")
    parser.add_argument("--controller", help="a baseline's name (default smc)")
    parser.add_argument("--policy", help="a saved policy (.npz) instead of a controller")
    parser.add_argument("--out", required=True, help="the video file (.mp4 or .gif)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seconds", type=float, help="stop after this much simulated time")
    parser.add_argument("--every", type=int, default=1, help="record every N-th env step")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed × real time")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=320)
    parser.add_argument("--sinkage-exaggeration", type=float, default=4.0)
    parser.add_argument("--camera", choices=["follow", "fixed"], default="follow")
    args = parser.parse_args(argv)
    if args.policy is not None and not os.path.exists(args.policy):
        raise ConfigError(f"no policy file {args.policy!r}")
    result = record(
        args.out,
        args.scenario,
        controller=args.controller,
        policy=args.policy,
        seed=args.seed,
        seconds=args.seconds,
        every=args.every,
        speed=args.speed,
        width=args.width,
        height=args.height,
        render_options={
            "sinkage_exaggeration": args.sinkage_exaggeration,
            "camera": args.camera,
        },
    )
    print(
        f"wrote {result['file']}: {result['frames']} frames at {result['fps']:.3g} fps, "
        f"{result['simulated_s']:.1f} s simulated ({result['end_reason']}), "
        f"in {result['wall_s']:.1f} s"
    )
    return 0
