#!/usr/bin/env python3
"""The bare U-K step against MuJoCo, in the same run: `t3-sim bench` (RK4, dt 1 ms, near-hover
inputs) beside MuJoCo stepping the same two-body vehicle (a free fuselage, the thrust part on a
universal joint — two hinges, pitch about the fuselage's y then roll about the thrust part's x —,
the same masses, inertias and joint offsets from config/src/default_vehicle.toml, RK4 at 1 ms,
four rotor thrusts and two joint torques varied near hover as t3-sim's bench varies them).

MuJoCo is timed in its own C loop (`mujoco.rollout`), so no Python call per step is counted.

Optional, not a test dependency:  pip install mujoco
Run from the repository:          python3 tools/mujoco_bench.py [--steps N] [--runs K]
Prints a Markdown table (medians of K runs of each, alternating) and one JSON line.
"""
import argparse
import json
import math
import statistics
import subprocess
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def mjcf(v):
    t, f, r = v["tgp"], v["fp"], v["rotors"]
    d = r["arm"] / math.sqrt(2.0)
    km = r["yaw_moment_coeff"]
    # z up here (MuJoCo's convention); the joint centre l_uf above the fuselage's COM, the
    # thrust part's COM l_ut above the joint.
    sites = "".join(
        f'<site name="r{i}" pos="{x * d} {y * d} 0" size="0.01"/>'
        for i, (x, y) in enumerate([(1, 1), (-1, -1), (1, -1), (-1, 1)])
    )
    spin = [1, 1, -1, -1]
    rotors = "".join(
        f'<general site="r{i}" gear="0 0 1 0 0 {km * spin[i]}" ctrllimited="false"/>' for i in range(4)
    )
    return f"""
<mujoco model="t3">
  <option timestep="0.001" integrator="RK4" gravity="0 0 -{v['gravity']}"/>
  <worldbody>
    <body name="fp" pos="0 0 10">
      <freejoint/>
      <inertial pos="0 0 0" mass="{f['mass']}" diaginertia="{' '.join(map(str, f['inertia']))}"/>
      <body name="tgp" pos="0 0 {f['joint_offset'] + t['joint_offset']}">
        <joint name="pitch" type="hinge" axis="0 1 0" pos="0 0 {-t['joint_offset']}" limited="false"/>
        <joint name="roll" type="hinge" axis="1 0 0" pos="0 0 {-t['joint_offset']}" limited="false"/>
        <inertial pos="0 0 0" mass="{t['mass']}" diaginertia="{' '.join(map(str, t['inertia']))}"/>
        {sites}
      </body>
    </body>
  </worldbody>
  <actuator>
    {rotors}
    <motor joint="roll" ctrllimited="false"/>
    <motor joint="pitch" ctrllimited="false"/>
  </actuator>
</mujoco>"""


def controls(n, hover):
    """t3-sim bench's inputs: hover thrust with a slow differential, small joint torques."""
    import numpy as np
    k = np.arange(n) % 4000
    phase = k * (2 * math.pi / 4000)
    s, c = np.sin(phase), np.cos(phase)
    d = 0.01 * hover
    u = np.empty((n, 6))
    u[:, 0] = hover + d * s
    u[:, 1] = hover - d * s
    u[:, 2] = hover + d * c
    u[:, 3] = hover - d * c
    u[:, 4] = 0.02 * c
    u[:, 5] = -0.02 * s
    return u


def mujoco_ns_per_step(model, steps):
    import mujoco
    import numpy as np
    from mujoco import rollout
    data = mujoco.MjData(model)
    hover = (model.body_subtreemass[1]) * abs(model.opt.gravity[2]) / 4.0
    u = controls(steps, hover)
    state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    # Chunks of 4000 steps from the rest state, as t3-sim's bench starts over every 4000.
    chunk = 4000
    n = steps // chunk
    init = np.tile(state, (n, 1))
    ctrl = u[: n * chunk].reshape(n, chunk, 6)
    rollout.rollout(model, data, init[:1], ctrl[:1])  # warm-up
    t0 = time.perf_counter()
    rollout.rollout(model, data, init, ctrl)
    return (time.perf_counter() - t0) / (n * chunk) * 1e9


def t3_ns_per_step(steps):
    exe = ROOT / "target" / "release" / "t3-sim"
    out = subprocess.run([str(exe), "bench", "--steps", str(steps), "--json"], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)["ns_per_step"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=400_000)
    ap.add_argument("--runs", type=int, default=5)
    a = ap.parse_args()
    try:
        import mujoco
    except ImportError:
        sys.exit("MuJoCo is not installed: pip install mujoco (optional; not a test dependency)")
    exe = ROOT / "target" / "release" / "t3-sim"
    if not exe.exists():
        sys.exit("build it first: cargo build --release -p t3-sim")
    v = tomllib.loads((ROOT / "config" / "src" / "default_vehicle.toml").read_text())
    model = mujoco.MjModel.from_xml_string(mjcf(v))
    t3, mj = [], []
    for _ in range(a.runs):
        t3.append(t3_ns_per_step(a.steps))
        mj.append(mujoco_ns_per_step(model, a.steps))
    t3m, mjm = statistics.median(t3), statistics.median(mj)
    print(f"| engine | ns per RK4 step (median of {a.runs}, {a.steps} steps each) |")
    print("|---|---|")
    print(f"| t3-sim (U-K, Cardan joint) | {t3m:.0f} (runs {min(t3):.0f}-{max(t3):.0f}) |")
    print(f"| MuJoCo {mujoco.__version__} (free body + 2 hinges) | {mjm:.0f} (runs {min(mj):.0f}-{max(mj):.0f}) |")
    print(f"| ratio | t3-sim {mjm / t3m:.1f}x faster |")
    print(json.dumps({"t3_sim_ns": t3m, "mujoco_ns": mjm, "mujoco_version": mujoco.__version__,
                      "ratio": mjm / t3m, "steps": a.steps, "runs": a.runs}))


if __name__ == "__main__":
    main()
