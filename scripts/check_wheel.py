"""Install a built bekker wheel into a fresh venv with no Rust on PATH and run it.

`make wheel` builds the wheel (abi3, manylinux2014) into ./dist; `make test-wheel` (part of
`make test`) then runs this script. It checks what a user who runs `pip install bekker-….whl`
gets: the wheel's tags (one file for every CPython ≥ 3.10, a platform tag PyPI accepts), that
it installs with its dependencies from PyPI into an empty venv, and that, with no `cargo` or
`rustc` reachable, the package imports from that venv (not from this checkout), registers its
envs, steps the single and the vector env, runs a baseline and the command line.

    python scripts/check_wheel.py [dist/bekker-*.whl]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import venv
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Runs inside the fresh venv, from a directory outside the checkout.
SMOKE = r"""
import importlib.util, json, os, shutil, subprocess, sys, warnings
assert shutil.which("cargo") is None and shutil.which("rustc") is None, "Rust is on PATH"
import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env
import bekker
from bekker import baselines, terramechanics as tm

where = os.path.realpath(bekker.__file__)
assert where.startswith(os.path.realpath(sys.prefix)), f"bekker imported from {where}"
native = os.path.basename(bekker._native.__file__)
# The limited-API extension: _native.abi3.so on Linux and macOS; Windows names it _native.pyd.
assert ".abi3." in native or (os.name == "nt" and native == "_native.pyd"), native

env = gym.make("bekker/PaperSlope-v2", episode={"time_limit_s": 2})
obs, info = env.reset(seed=0)
policy = baselines.smc(env)
steps, done = 0, False
while not done:
    obs, reward, terminated, truncated, info = env.step(policy(obs))
    steps, done = steps + 1, terminated or truncated
assert steps == 40 and np.isfinite(reward), (steps, reward)

# Gymnasium's checker (render modes included) passes on the runtime dependencies alone: no pygame
# here, so `human` is not declared.
assert importlib.util.find_spec("pygame") is None, "pygame is installed in the smoke venv"
for env_id in [*bekker.ENV_IDS_V2.values(), *bekker.ENV_IDS.values()]:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # Gymnasium's note, for a -v1 id, that its -v2 exists (the -v1 envs are kept as they are).
        warnings.filterwarnings("ignore", ".*upgrading to version", DeprecationWarning)
        checked = gym.make(env_id)
        assert checked.metadata["render_modes"] == ["rgb_array"], checked.metadata
        check_env(checked.unwrapped)
        checked.close()

venv_ = gym.make_vec("bekker/Rough-v2", num_envs=4)
obs, _ = venv_.reset(seed=1)
for _ in range(5):
    obs, rewards, terminated, truncated, infos = venv_.step(venv_.action_space.sample())
assert obs.shape == (4, venv_.single_observation_space.shape[0]) and np.isfinite(rewards).all()

sol = tm.solve_sinkage(32.0, np.array([0.2]), radius_m=0.1, width_m=0.1)
assert 0.0 < float(sol.sinkage_m[0]) < 0.1

asy = bekker.RoverVectorEnv("flat", 4, batch_size=2)
asy.async_reset(seed=0)
for _ in range(4):
    obs, rewards, terminated, truncated, infos = asy.recv()
    asy.send(np.zeros((2, 3)), infos["env_id"])
assert obs.shape[0] == 2 and list(infos["env_id"]) == [2, 3], infos["env_id"]  # send order

def cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "bekker", *args], capture_output=True, text=True, check=True
    ).stdout

# The pretrained policies are inside the wheel and act on the env they were trained for.
names = bekker.pretrained.names()
assert names, "the wheel ships no pretrained policy"
for name in names:
    shipped = bekker.load_policy(f"pretrained/{name}")
    assert os.path.realpath(bekker.pretrained.path(name)).startswith(os.path.realpath(sys.prefix))
    scored = bekker.benchmark.evaluate(
        shipped, shipped.metadata["suite"], "validation", tasks=["flat"], progress=False
    )
    assert np.isfinite(scored.overall()["return"]), name
assert cli("--version").strip().endswith(bekker.__version__)
schema = json.loads(cli("config", "--schema"))
assert "terrain" in schema["properties"], sorted(schema)
try:  # the ray extra is not installed here: the message names it
    import bekker.distributed
except ImportError as exc:
    assert "bekker[ray]" in str(exc), exc
else:
    raise AssertionError("bekker.distributed imported without Ray")
print(json.dumps({"bekker": bekker.__version__, "native": native, "steps": steps}))
"""


def _wheel(arg: str | None) -> Path:
    if arg is not None:
        return Path(arg)
    found = sorted((ROOT / "dist").glob("bekker-*.whl"), key=lambda p: p.stat().st_mtime)
    if not found:
        raise SystemExit("no wheel in ./dist: run `make wheel` first")
    return found[-1]


def _check_wheel_file(wheel: Path) -> None:
    # The WHEEL file's tags (PEP 427), and the package's parts (an old wheel lacks them).
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        meta = next(n for n in names if n.endswith(".dist-info/WHEEL"))
        tags = [
            line.split(":", 1)[1].strip()
            for line in zf.read(meta).decode().splitlines()
            if line.startswith("Tag:")
        ]
    if not tags or not all(tag.startswith("cp310-abi3-") for tag in tags):
        raise SystemExit(f"{wheel.name}: WHEEL tags {tags}, expected cp310-abi3-*")
    parts = ("bekker/distributed/__init__.py", "bekker/config.py", "bekker/py.typed")
    if not any(n.startswith("bekker/pretrained/") and n.endswith(".npz") for n in names):
        raise SystemExit(f"{wheel.name}: no pretrained policy (bekker/pretrained/*.npz) inside")
    for part in parts:
        if part not in names:
            raise SystemExit(f"{wheel.name}: {part} is missing (an old wheel? run `make wheel`)")


def _check_tags(wheel: Path) -> None:
    # name-version-python-abi-platform.whl (PEP 427); the platform may hold several tags.
    _, _, python, abi, platform = wheel.stem.split("-", 4)
    problems = []
    if (python, abi) != ("cp310", "abi3"):
        problems.append(f"expected cp310-abi3 (one wheel for CPython ≥ 3.10), got {python}-{abi}")
    if sys.platform.startswith("linux") and "manylinux2014" not in platform:
        problems.append(f"expected a manylinux2014 platform tag, got {platform}")
    if problems:
        raise SystemExit(f"{wheel.name}: " + "; ".join(problems))


def _no_rust_path() -> str:
    keep = [
        d
        for d in os.environ.get("PATH", "").split(os.pathsep)
        if d
        and not any(
            (Path(d) / (tool + ext)).exists() for tool in ("cargo", "rustc") for ext in ("", ".exe")
        )
    ]
    return os.pathsep.join(keep)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("wheel", nargs="?", help="the wheel (default: the newest in ./dist)")
    args = parser.parse_args()
    wheel = _wheel(args.wheel).resolve()
    _check_tags(wheel)
    _check_wheel_file(wheel)
    with tempfile.TemporaryDirectory(prefix="bekker-wheel-") as tmp:
        env_dir = Path(tmp) / "venv"
        venv.create(env_dir, with_pip=True, clear=True)
        bindir = env_dir / ("Scripts" if os.name == "nt" else "bin")
        python = bindir / ("python.exe" if os.name == "nt" else "python")
        clean = {
            k: v
            for k, v in os.environ.items()
            if k not in ("VIRTUAL_ENV", "PYTHONPATH", "CARGO_HOME", "RUSTUP_HOME")
        }
        clean["PATH"] = os.pathsep.join([str(bindir), _no_rust_path()])
        subprocess.run(
            [str(python), "-m", "pip", "install", "--quiet", str(wheel)], env=clean, check=True
        )
        if shutil.which("cargo", path=clean["PATH"]) is not None:
            raise SystemExit("could not hide cargo from PATH")
        result = subprocess.run(
            [str(python), "-c", SMOKE], env=clean, cwd=tmp, capture_output=True, text=True
        )
        if result.returncode != 0:
            sys.stderr.write(result.stdout + result.stderr)
            raise SystemExit(f"{wheel.name}: the installed wheel failed its smoke run")
    print(f"{wheel.name}: installs into a fresh venv, runs without Rust: {result.stdout.strip()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
