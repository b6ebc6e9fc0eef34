"""Connecting to Ray: one place that decides whether to start, join or reuse a cluster."""

from __future__ import annotations

from typing import Any

import ray


def init(address: str | None = None, **kwargs: Any) -> None:
    """Connects to Ray unless already connected: ``address`` ``"auto"`` (the cluster this machine
    belongs to, as ``ray start`` left it), ``"HOST:PORT"`` (a head node's GCS address, port 6379
    by default) or None (a cluster of this machine alone, started for this process). ``kwargs``
    go to ``ray.init`` (``num_cpus``, ``runtime_env``, ...)."""
    if ray.is_initialized():
        return
    kwargs.setdefault("logging_level", "warning")
    kwargs.setdefault("log_to_driver", False)
    ray.init(address=address, **kwargs)


def cluster_cpus() -> int:
    """The CPUs the connected cluster has (at least 1)."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))
