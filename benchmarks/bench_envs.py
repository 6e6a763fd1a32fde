"""Throughput of ``teamloc/TeamLocalization-v0`` (10 e-pucks, 20 Hz control and sensing, no
rendering, localizability reward) on one core, and of an ``AsyncVectorEnv`` with 2 workers.

Targets (issue 6): >= 1,000 env steps/s for the single env; the 2-worker async vector env >=
1.6x the single env's throughput. The machine is shared and noisy, so each figure is the median
of many short repeats, the single env and the vector env alternating (bursts of foreign load
then spoil a few windows, not the median); the ratio is the median of the per-repeat ratios.
Also printed: where a single env step's time goes (physics; the sensing tick's Python part,
recording it; the rest of the World, which includes the event loop's compiled call with the
control event and the tick's compiled part: kinematics, line of sight, the rows; the
env), timed on the same world, with the step's overhead over its own physics in bare
``mj_step``s (issue 16: at most 2; the median of five rounds, run first); the env's own parts
(its hooks, each timed on a second env); per reward kind, the step's overhead and the reward and
observation hooks (the ``"localization"`` reward runs the team localizer); and the ceiling of
the async ratio on this machine, from two stand-in envs with the same spaces that replay one
recorded step: one returning at once
(the vector env's own cost per step, ``o``: pipes, pickling, shared memory, waking the workers),
one busy-waiting a real step's time ``s`` first (what any env of this cost gets from
``AsyncVectorEnv``). Without contention for the cores the best ratio is ``2 s / (s + o)``.

    .venv/bin/python benchmarks/bench_envs.py [--steps 100] [--repeats 15]
"""

from __future__ import annotations

import argparse
import os
import time
from functools import partial

import gymnasium as gym
import mujoco
import numpy as np

import teamloc.envs  # noqa: F401  (registers the ids)
from teamloc.envs.team import REWARDS

ENV_ID = "teamloc/TeamLocalization-v0"
ASYNC_ID = "teamloc.envs:teamloc/TeamLocalization-v0"  # importable in fresh workers


def make_async() -> gym.Env:
    return gym.make(ASYNC_ID)


def pin_to_core(cpu: int, make) -> gym.Env:
    """``make()`` in a worker pinned to its own core: with 2 cores for 3 processes, unpinned
    workers and the main process keep displacing each other."""
    os.sched_setaffinity(0, {cpu})
    return make()


class Replay(gym.Env):
    """The team env's spaces, one recorded observation and info; ``step`` optionally
    busy-waits ``busy`` seconds (the cost of a real step without its work)."""

    def __init__(self, busy: float = 0.0) -> None:
        env = gym.make(ENV_ID)
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self._obs, self._info = env.reset(seed=0)
        self._obs, _, _, _, self._step_info = env.step(env.action_space.sample())
        self.busy = busy

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._obs, self._info

    def step(self, action):
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < self.busy:
            pass
        return self._obs, 0.0, False, False, self._step_info


def replay_vector_step(busy: float, acts: list, repeats: int, cpus=None) -> float:
    """Median wall seconds per step of a 2-worker ``AsyncVectorEnv`` of :class:`Replay`
    (workers pinned to ``cpus`` when given)."""
    fns = (
        [partial(Replay, busy)] * 2
        if cpus is None
        else [partial(pin_to_core, c, partial(Replay, busy)) for c in cpus]
    )
    venv = gym.vector.AsyncVectorEnv(fns, context="spawn")
    venv.reset(seed=0)
    for a in acts[:20]:
        venv.step(a)
    per_step = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a in acts:
            venv.step(a)
        per_step.append((time.perf_counter() - t0) / len(acts))
    venv.close()
    return float(np.median(per_step))


def actions(space: gym.Space, n: int, seed: int = 0) -> list:
    space.seed(seed)
    return [space.sample() for _ in range(n)]


def run_single(env: gym.Env, acts: list) -> tuple[float, float]:
    """Env steps per second of wall time and of this process's CPU time over ``len(acts)``
    steps (resets when an episode ends). CPU time leaves out the time the process waited for
    the core while other processes ran."""
    env.reset(seed=0)
    t0, c0 = time.perf_counter(), time.process_time()
    for a in acts:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return len(acts) / (time.perf_counter() - t0), len(acts) / (time.process_time() - c0)


def run_vector(venv: gym.vector.VectorEnv, acts: list) -> float:
    """Env steps per second (all workers together; autoreset as configured)."""
    venv.reset(seed=0)
    t0 = time.perf_counter()
    for a in acts:
        venv.step(a)
    return venv.num_envs * len(acts) / (time.perf_counter() - t0)


def timed(times: dict[str, list[float]], name: str, fn):
    """``fn`` wrapped to append each call's wall time [s] to ``times[name]``."""

    def shim(*args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        times[name].append(time.perf_counter() - t0)
        return out

    return shim


def breakdown(steps: int) -> dict[str, float]:
    """Median microseconds per env step of its parts, all timed inside the same steps: the
    World's step and its sensing tick's Python part through timing shims on this env's world
    (``World._record_ticks`` where the event loop runs the whole tick, else
    ``Sensors.measure``), the physics of one control period by stepping a copy of the state
    alongside."""
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    world = env.world
    times: dict[str, list[float]] = {"World.step": [], "sensing": []}

    world.step = timed(times, "World.step", world.step)
    if world._packed_loop()[3]:  # the ticks recorded from the loop's blocks
        world._record_ticks = timed(times, "sensing", world._record_ticks)
    else:
        world.sensors.measure = timed(times, "sensing", world.sensors.measure)
    return steps_beside_physics(env, actions(env.action_space, steps, seed=1), times)


def steps_beside_physics(env, acts: list, times: dict[str, list[float]]) -> dict[str, float]:
    """Step ``env`` through ``acts`` (reset where an episode ends), the physics of each step
    timed on a copy of the state just before it; median microseconds per step of the step,
    of that physics, and of each shim's entries in ``times`` (their last one per step: the
    resets' come first)."""
    world = env.world
    twin = mujoco.MjData(world.model)
    total, physics = [], []
    for a in acts:
        mujoco.mj_copyData(twin, world.model, world.data)
        t0 = time.perf_counter()
        mujoco.mj_step(world.model, twin, world.steps_per_control)
        t1 = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(a)
        total.append(time.perf_counter() - t1)
        physics.append(t1 - t0)
        if terminated or truncated:
            env.reset()
    med = {k: 1e6 * float(np.median(v[-len(total) :])) for k, v in times.items()}
    med["physics"] = 1e6 * float(np.median(physics))
    med["env step"] = 1e6 * float(np.median(total))
    return med


# The env's own work in a step (WorldEnv's hooks), as bench output names it.
HOOKS = {
    "_check_action": "action check",
    "_apply_action": "apply",
    "_observation": "observation",
    "_reward": "reward",
    "_failures": "failures",
    "_info": "info",
}


def hook_breakdown(steps: int) -> dict[str, float]:
    """Median microseconds per env step of each of the env's hooks (:data:`HOOKS`), timed by
    shims on a separate env (the shims' own cost stays out of :func:`breakdown`'s total)."""
    env = gym.make(ENV_ID).unwrapped
    times: dict[str, list[float]] = {name: [] for name in HOOKS.values()}

    for hook, name in HOOKS.items():
        setattr(env, hook, timed(times, name, getattr(env, hook)))
    env.reset(seed=0)
    for a in actions(env.action_space, steps, seed=2):
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return {name: 1e6 * float(np.median(v)) for name, v in times.items()}


def reward_breakdown(steps: int) -> dict[str, dict[str, float]]:
    """Per reward kind of the env: median microseconds per step of the whole step, its own
    physics (stepped on a copy of the state alongside, as in :func:`breakdown`), the reward
    hook and the observation hook (where the ``"localization"`` reward runs the team
    localizer's streaming update)."""
    out = {}
    for kind in REWARDS:
        env = gym.make(ENV_ID, reward=kind).unwrapped
        times: dict[str, list[float]] = {"reward": [], "observation": []}
        env._reward = timed(times, "reward", env._reward)
        env._observation = timed(times, "observation", env._observation)
        env.reset(seed=0)
        out[kind] = steps_beside_physics(env, actions(env.action_space, steps, seed=3), times)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=100, help="env steps per repeat")
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()

    all_cpus = os.sched_getaffinity(0)
    one_cpu = {min(all_cpus)}
    single = gym.make(ENV_ID)
    sc = single.unwrapped.scenario
    print(
        f"{ENV_ID}: {len(sc.robots)} robots, control {sc.control_rate:g} Hz, sensing "
        f"{sc.sensing_rate:g} Hz, physics_dt {sc.physics_dt:g} s "
        f"({single.unwrapped.world.steps_per_control} MuJoCo steps per env step), "
        f"reward {single.unwrapped.reward_kind}; {len(all_cpus)} CPUs"
    )
    acts = actions(single.action_space, args.steps)
    # The step's breakdown first, in a process that has run nothing else yet (after the
    # vector envs it read about 0.2 bare steps higher), five rounds: their median and range.
    os.sched_setaffinity(0, one_cpu)
    rounds = [breakdown(400) for _ in range(5)]
    hooks = hook_breakdown(400)
    rewards = reward_breakdown(300)
    os.sched_setaffinity(0, all_cpus)
    venv = gym.vector.AsyncVectorEnv([make_async, make_async], context="spawn")
    vacts = actions(venv.action_space, args.steps)
    run_single(single, acts[:20])  # warm up (first-step checks, caches)
    run_vector(venv, vacts[:20])

    single_sps, single_cpu, vector_sps, ratios = [], [], [], []
    for _ in range(args.repeats):
        os.sched_setaffinity(0, one_cpu)
        s, c = run_single(single, acts)
        os.sched_setaffinity(0, all_cpus)
        v = run_vector(venv, vacts)
        single_sps.append(s)
        single_cpu.append(c)
        vector_sps.append(v)
        ratios.append(v / s)
    venv.close()
    cpus = sorted(all_cpus)[:2]
    pinned = gym.vector.AsyncVectorEnv(
        [partial(pin_to_core, c, make_async) for c in cpus], context="spawn"
    )
    run_vector(pinned, vacts[:20])
    pinned_sps = float(np.median([run_vector(pinned, vacts) for _ in range(5)]))
    pinned.close()
    s_step = 1.0 / float(np.median(single_sps))
    o_null = replay_vector_step(0.0, vacts, 5)
    busy_step = replay_vector_step(s_step, vacts, 5)
    busy_pinned = replay_vector_step(s_step, vacts, 5, cpus)

    s_med, c_med, v_med, r_med = (
        float(np.median(x)) for x in (single_sps, single_cpu, vector_sps, ratios)
    )
    print(
        f"single env, one core: median {s_med:.0f} env steps/s "
        f"(repeats: {', '.join(f'{x:.0f}' for x in single_sps)}); target >= 1000: "
        f"{'met' if s_med >= 1000 else 'NOT met'}"
    )
    print(
        f"single env, per CPU-second of its process: median {c_med:.0f} env steps/s "
        f"(repeats: {', '.join(f'{x:.0f}' for x in single_cpu)})"
    )
    print(
        f"AsyncVectorEnv, 2 workers: median {v_med:.0f} env steps/s "
        f"(repeats: {', '.join(f'{x:.0f}' for x in vector_sps)})"
    )
    print(
        f"async / single: median {r_med:.2f}x (repeats: {', '.join(f'{x:.2f}' for x in ratios)}); "
        f"target >= 1.6x: {'met' if r_med >= 1.6 else 'NOT met'}"
    )
    print(
        f"AsyncVectorEnv, 2 workers pinned to cores {cpus}: median {pinned_sps:.0f} env steps/s"
        f" ({pinned_sps / s_med:.2f}x the single env)"
    )
    print(
        f"async ceiling here: the vector env's own cost o = {1e3 * o_null:.2f} ms per step "
        f"(replay env), single step s = {1e3 * s_step:.2f} ms: best 2s/(s+o) = "
        f"{2 * s_step / (s_step + o_null):.2f}x; a replay env busy for s gets "
        f"{2 * s_step / busy_step:.2f}x ({2 * s_step / busy_pinned:.2f}x with pinned workers)"
    )
    spc = single.unwrapped.world.steps_per_control
    overheads = [(r["env step"] - r["physics"]) / (r["physics"] / spc) for r in rounds]
    parts = rounds[int(np.argsort(overheads)[len(overheads) // 2])]  # the median round
    env_us = parts["env step"]
    rest = parts["World.step"] - parts["physics"] - parts["sensing"]
    bare = parts["physics"] / spc
    print(
        f"one env step, median us: total {env_us:.0f} = World.step {parts['World.step']:.0f} "
        f"(physics {parts['physics']:.0f}, sensing tick's Python part {parts['sensing']:.0f}, "
        f"rest {rest:.0f}: the loop's events and the tick's compiled part, the World's Python)"
        f" + env {env_us - parts['World.step']:.0f} (observation, reward, checks, info); "
        f"{bare:.0f} us per MuJoCo step (the machine's speed at the time)"
    )
    overhead = (env_us - parts["physics"]) / bare
    print(
        f"overhead over its own physics: median of {len(rounds)} rounds {overhead:.2f} bare "
        f"mj_steps (rounds {', '.join(f'{x:.2f}' for x in overheads)}; that round: tick's Python "
        f"{parts['sensing'] / bare:.2f}, rest of World {rest / bare:.2f}, env "
        f"{(env_us - parts['World.step']) / bare:.2f}); target <= 2: "
        f"{'met' if overhead <= 2 else 'NOT met'}"
    )
    print(
        "the env's own parts, median us (timed on a second env): "
        + ", ".join(f"{name} {us:.1f}" for name, us in hooks.items())
    )
    print("per reward kind (issue 16: the reward's estimator call on the hot path), median us:")
    for kind, r in rewards.items():
        bare_k = r["physics"] / spc
        print(
            f"  {kind:<12} env step {r['env step']:.0f} (physics {r['physics']:.0f}): overhead "
            f"{(r['env step'] - r['physics']) / bare_k:.2f} bare mj_steps; reward hook "
            f"{r['reward']:.1f}, observation hook {r['observation']:.1f}"
            + (" (the localizer's streaming update inside)" if kind == "localization" else "")
        )


if __name__ == "__main__":
    main()
