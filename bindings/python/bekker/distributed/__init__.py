"""bekker on a Ray cluster: rollouts, evaluation and controller tuning beyond one machine.

An optional extra (``pip install 'bekker[ray]'``); ``import bekker`` never imports Ray.

- :class:`RayVectorEnv`: a Gymnasium ``VectorEnv`` whose sub-envs live in ``num_actors`` Ray
  actors, each running a Rust vector env of its contiguous shard; the same seeds, autoreset modes
  and results as :class:`bekker.RoverVectorEnv` (bit for bit, whatever the number of actors);
  synchronous :meth:`~RayVectorEnv.step` and asynchronous :meth:`~RayVectorEnv.send` /
  :meth:`~RayVectorEnv.recv`; a failed actor is restarted, restored from its last checkpoint and
  replayed up to the step it missed, and the step says which sub-envs it held.
- :func:`evaluate` and :func:`compare`: :func:`bekker.benchmark.evaluate` and
  :func:`bekker.reproduce.compare` sharded over the cluster, with the same numbers.
- :func:`tune`: a Ray Tune search (Optuna's TPE) over a baseline's gains on the benchmark suite's
  train split, the best config evaluated on the test split beside the default and written as a
  controller JSON file that the rest of bekker takes.

Connect with :func:`init` (``address="auto"`` or ``"HOST:6379"`` for a running cluster, None for a
local one), or call ``ray.init`` yourself first: every function here uses the Ray it finds.
"""

from __future__ import annotations

try:
    import ray  # noqa: F401
except ImportError as exc:  # pragma: no cover - the tests run with Ray installed
    raise ImportError(
        "bekker.distributed needs Ray (and Optuna for tune): pip install 'bekker[ray]'"
    ) from exc

from bekker.distributed._cluster import init
from bekker.distributed._evaluate import compare, evaluate
from bekker.distributed._tune import SEARCH_SPACES, TuneResult, tune
from bekker.distributed._vec import ActorFailure, RayVectorEnv

__all__ = [
    "SEARCH_SPACES",
    "ActorFailure",
    "RayVectorEnv",
    "TuneResult",
    "compare",
    "evaluate",
    "init",
    "tune",
]
