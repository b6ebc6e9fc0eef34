"""The pretrained policies shipped inside the package: the README's learned rows, as small numpy
policy files (:class:`~bekker.policies.NumpyPolicy`, ``.npz``) in this folder.

``bekker.load_policy("pretrained/NAME")`` (or :func:`load`) reads one;
``python -m bekker evaluate pretrained:NAME`` scores it; ``make leaderboard`` re-evaluates every
one trained on the suite it runs. Each file's metadata records how it was made and what it
scored, so that both can be checked (``tests/test_pretrained.py``):

- ``command``: the ``python -m bekker train`` command that trained it, and ``retrain_command``,
  the same with the iterations it made and no time budget (it trains this very policy again), with
  its ``seed``, the
  ``suite`` and its ``suite_fingerprint``, the ``bekker_version``, the ``env_steps``, ``wall_s``
  and ``machine`` of the training;
- ``first_iterates``: the first training iterations' (env steps, the candidates' mean return),
  which a retraining with the same command reproduces;
- ``test``: its test-split summary on the suite (goal rate, goal in band, J/m, return), the
  README's row;
- ``generalisation``: the same summary on the held-out conditions
  (:mod:`bekker.benchmark.generalisation`).
"""

from __future__ import annotations

from typing import Any

from bekker.policies import NumpyPolicy, load_policy, pretrained_file, pretrained_names

__all__ = ["describe", "load", "names", "path"]


def names(suite: str | None = None) -> list[str]:
    """The shipped policies' names (sorted); with ``suite``, only those trained on it."""
    found = pretrained_names()
    if suite is None:
        return found
    return [n for n in found if load(n).metadata.get("suite") == suite]


def path(name: str) -> str:
    """The file of the shipped policy ``name``.

    Raises:
        ConfigError: no shipped policy has that name (the message lists them).
    """
    return pretrained_file(name)


def load(name: str) -> NumpyPolicy:
    """The shipped policy ``name`` (its metadata says how it was trained and what it scored)."""
    return load_policy(f"pretrained/{name}")


def describe(name: str) -> dict[str, Any]:
    """The metadata of the shipped policy ``name``."""
    return dict(load(name).metadata)
