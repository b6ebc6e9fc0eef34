"""``python -m bekker bench``: bekker's speed beside the envs its users know
(:mod:`bekker.bench`)."""

from __future__ import annotations

from bekker.bench import markdown, run

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Runs the benchmark and prints the tables."""
    quick = bool(argv) and "--quick" in (argv or [])
    res = run(quick=quick)
    print()
    print(markdown(res))
    return 0
