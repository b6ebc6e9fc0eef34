"""Policies on the conditions their training never saw (:mod:`bekker.benchmark.generalisation`):
the suite's test split, the held-out soil (regolith-simulant), the held-out terrain family
(rolling ground) and twice the rover sensors' noise; a Markdown table of the goal rate within the
speed band and the energy per metre under each.

    python scripts/generalisation.py                     # the pretrained policies and the SMCs
    python scripts/generalisation.py pretrained:NAME smc --suite traction-v2

≈ 30 s per row on the 2-core VM (`make generalisation`, ≈ 3 min).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from bekker import pretrained
from bekker.benchmark import resolve_policy
from bekker.benchmark.generalisation import CONDITIONS, evaluate_generalisation

#: The rows beside the pretrained policies by default: the estimator SMC (the row a policy on
#: the rover's sensors must beat), and the privileged SMC and load-allocating PID.
BASELINES = ({"kind": "smc", "sensing": "estimated"}, "smc", "velocity_pid_kn")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policies", nargs="*", help="as python -m bekker evaluate takes them")
    parser.add_argument("--suite", default="traction-v2")
    parser.add_argument("--threads", type=int, default=0)
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args()
    policies = args.policies or [
        *(f"pretrained:{n}" for n in pretrained.names(args.suite)),
        *BASELINES,
    ]
    rows = {}
    started = time.perf_counter()
    for p in policies:
        try:
            spec = json.loads(p) if isinstance(p, str) and p.strip().startswith("{") else p
        except json.JSONDecodeError as exc:
            parser.error(f"{p!r}: not valid JSON ({exc})")
        label = resolve_policy(spec).label
        rows[label] = evaluate_generalisation(spec, args.suite, num_threads=args.threads)
        print(f"{label}: {time.perf_counter() - started:.0f} s", file=sys.stderr)
    print(f"goal rate within the band · J/m on {args.suite}'s test split and the held-out ones:")
    print()
    print("| policy | " + " | ".join(CONDITIONS) + " |")
    print("|---|" + "---:|" * len(CONDITIONS))
    for label, figures in rows.items():
        cells = [
            f"{figures[c]['goal_in_band']:.2f} · {figures[c]['energy_per_m']:.1f}"
            for c in CONDITIONS
        ]
        print(f"| {label} | " + " | ".join(cells) + " |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
