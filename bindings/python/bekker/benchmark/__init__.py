"""The benchmark: named, versioned suites of traction tasks with held-out seeds, an evaluator for
any policy on the Rust vector env, and a leaderboard (Markdown, CSV, plot).

``traction-v1`` (:data:`TRACTION_V1`) has eight tasks, every one a 5 m drive within 240 s at a
commanded speed drawn per episode from 150–250 m/h (the paper's 200 m/h ± 25%):

==============  ================================================================================
task            terrain (drawn per seed)
==============  ================================================================================
``flat``        level ground
``slope-4``     the whole rover on a 4° incline
``slope-8``     the paper's 8° incline (about 37% slip needed)
``slope-12``    a 12° incline (about 54% slip needed)
``ditch``       the paper's ditch: 0.10 m deep, 0.60 m wide, 30° walls, 1 m ahead
``step``        a single step 1.5 m ahead, 4–7 cm high (drawn), 45° face
``soft-patch``  level ground with 2 m of soft soil (c = 50 Pa, kφ = 3·10⁵, φ = 30°) from 1.5 m
``rough``       the ``rough`` scenario's terrain (roughness and rocks), wide soil ranges
==============  ================================================================================

The soil of the first seven is drawn near ``lunar-nominal`` (cohesion 130–250 Pa, friction angle
33–37°, K 0.015–0.022 m); the rough task draws it as the ``rough`` scenario does (100–800 Pa,
30–40°, 0.012–0.036 m).

**Seed splits.** Each task's episodes are the resets ``reset(seed=s)`` of its scenario. The
**test** split is seeds 2 000 000 + [0, n_test) (8 per task, 60 for ``rough``), the
**validation** split 1 000 000 + [0, n_val) (4 per task, 20 for ``rough``), and the **train** split
is every seed below 1 000 000. The trainers draw only train seeds (:func:`check_train_seeds`
refuses the others), and results are reported on the test split.

**Metrics** (per task, and overall as the mean over the tasks, each task weighing the same):
goal rate; energy per metre (the task's E⁺ over its furthest distances, both summed over its
episodes); slip excess (the mean of max(\\|λ\\| − \\|λ_need\\|, 0) over the rims' travel: slip
beyond what the terrain needs); slip spread (time mean of mean \\|λᵢ − λ̄\\|); peak slip (after
the first 10 s); time to goal (over the episodes that reach it); return. 95% confidence intervals
are percentile bootstraps over the seeds (stratified by task for the overall means; 2 000
resamples, seeded).

**Engineering score** (:func:`engineering_order`): goal rate first, then energy per metre, then
slip excess, each compared at a resolution below which two policies tie on it: 0.02 of goal rate
(about one test episode in the overall mean), 2% of energy per metre, 0.002 of slip excess.
The v1 reward is built so that mean return orders policies the same way (a test checks it on
the reference policies below).

``traction-v2`` (:data:`TRACTION_V2`) holds the same tasks and seeds as ``-v2`` tasks
(:data:`bekker.envs.TASK_V2`), two of them resized and one added, so that the privileged planner
ceiling (:mod:`bekker.planner`) shows every test seed passable within the band
(``scripts/passability.py``):

================  ==============================================================================
task              what traction-v2 changes
================  ==============================================================================
``slope-12``      firm soil (cohesion 250–500 Pa, friction angle 35–39°, K 13–19 mm): on the mild
                  soils a 12° climb needs 53–70% steady slip, beyond the slip check's 60% on most
                  seeds whatever the controller
``patchy-climb``  new: the 8° incline with three 0.3 m patches of the soft-patch soil, 1 m apart,
                  from 1.5 m — shorter than the 0.5 m between axles, so the wheels cross them one
                  after another and equal slips are not what the climb needs
``rough``         rocks up to 4 cm (not 5) and K drawn from 12–27 mm (not 36): on the softest
                  soils and the highest rocks the slip check stopped every controller, the
                  planner's included
================  ==============================================================================

In every task the commanded speed is part of the task (the v2 reward charges the
path driven above and below the band [0.8, 1.2] v* and caps progress at its top), a drive stops at
a slip fault (visual odometry measuring more than 60% slip over 0.5 m of wheel travel, as rover
operations stop one), and the observation is the rover's sensors (visual odometry every 2 s with
1 s latency, IMU bias and noise, encoders, motor currents). Its leaderboard adds the goal rate
within the band (an arrival with at most 10% of its steps above the band), the speed tracking
error (the time mean of \\|v/v* − 1\\|), the time above the band (the cost, Safety Gymnasium's
convention: ``info["cost"]``) and how the episodes ended. The privileged baselines read the
simulator's state, their speed loops included (``ControlInput.ideal``); the scripted reference
policies run on the ideal sensing; ``smc[sensing=estimated]`` is the SMC on the state estimator
of the sensing track (wheel odometry corrected by the slip visual odometry measured).

``traction-v3`` (:data:`TRACTION_V3`) holds traction-v2's tasks and seeds on physics v2: in every
task the sinkage grows with the slip (the soil's ``slip_sinkage_exponent`` n₁ = 0.78, the fit to
Ding et al.'s smooth wheel; 0.55 on the soft patches, the largest the rover holds on their soil),
the following wheels drive in the ruts of those ahead (``rover.ruts``), and half the rough
terrain's rocks are rigid (``rigid_rock_fraction`` 0.5). At the step the paper's controllers'
spinning wheels now dig in (36–45 mm against 14 mm on traction-v2) and reach none of its goals;
the planner ceiling reaches all.

Anything a user has can be evaluated (:func:`resolve_policy`): a baseline controller's name or
JSON config, a reference policy's name (:data:`REFERENCE_POLICIES`), a policy file
(:func:`bekker.load_policy`), a pretrained policy shipped with bekker (``pretrained:NAME``,
:mod:`bekker.pretrained`), a Stable-Baselines3 model (an object with ``predict``, or a ``.zip``
path with SB3 installed), or a Python callable taking one observation or a batch. Each task runs
as one :class:`~bekker.RoverVectorEnv` with one sub-env per seed, ``DISABLED`` autoreset (an ended
sub-env is frozen and costs no physics), until every episode has ended.

**Generalisation** (:mod:`bekker.benchmark.generalisation`,
:func:`evaluate_generalisation`): a policy on the test split of conditions its training never
saw — the held-out soil (``regolith-simulant``), a held-out terrain family (rolling ground, the
``profile`` family no task uses) and twice the rover sensors' noise (:func:`noisier_sensors`).
"""

from __future__ import annotations

# The public names, from the modules that define them (bekker.benchmark.suite, .policies,
# .results, .run, .leaderboard), in the order the module held them before its split: the API
# reference lists them in the order of these imports, so they are not sorted.
# isort: off
from bekker.benchmark.suite import (
    SPLITS,
    SPLIT_BASE as SPLIT_BASE,
    TRAIN_LIMIT as TRAIN_LIMIT,
    Task,
    Suite,
    TRACTION_V1,
    TRACTION_V2,
    TRACTION_V3,
    SUITES,
    get_suite as get_suite,
    check_train_seeds,
)
from bekker.benchmark.policies import (
    Actor as Actor,
    PolicySpec as PolicySpec,
    REFERENCE_POLICIES,
    resolve_policy,
)
from bekker.benchmark.results import (
    EpisodeResult,
    METRICS as METRICS,
    BOOTSTRAP_RESAMPLES as BOOTSTRAP_RESAMPLES,
    Result,
)
from bekker.benchmark.run import (
    with_soil as with_soil,
    run_episodes as run_episodes,
    evaluate,
)
from bekker.benchmark.leaderboard import (
    RESOLUTION as RESOLUTION,
    engineering_order,
    leaderboard_markdown,
    write_leaderboard,
    DEFAULT_BASELINES as DEFAULT_BASELINES,
)
from bekker.benchmark.run import evaluate_cached as evaluate_cached
from bekker.benchmark.run import noisier_sensors as noisier_sensors
from bekker.benchmark.generalisation import evaluate_generalisation as evaluate_generalisation

# isort: on


__all__ = [
    "REFERENCE_POLICIES",
    "SPLITS",
    "SUITES",
    "TRACTION_V1",
    "TRACTION_V2",
    "TRACTION_V3",
    "EpisodeResult",
    "Result",
    "Suite",
    "Task",
    "check_train_seeds",
    "engineering_order",
    "evaluate",
    "leaderboard_markdown",
    "resolve_policy",
    "write_leaderboard",
]
