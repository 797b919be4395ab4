"""Contact figures of the cart_pendulum twin, as quoted in mjcf/cart_pendulum/README.md: wheel
load and tyre penetration at rest, the effective rolling radius, and the sideways slip when
driving and turning at once. Prints JSON.

    python benchmarks/twin_cart_pendulum.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.systems import cart_pendulum as cp


def settled():
    m = mujoco.MjModel.from_xml_path(str(cp.MJCF))
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=2000)
    return m, d


def main() -> None:
    model = cp.Model("quat")
    m, d = settled()
    f = np.zeros(6)
    loads = []
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, f)
        loads.append(float(f[0]))
    out = {"wheel_load_at_rest_N": loads, "tyre_penetration_m": float(-d.contact.dist.min())}
    d.ctrl[:] = model.wheel_torques(10.0, 0.0)  # 10 N ahead for 2 s
    mujoco.mj_step(m, d, nstep=2000)
    out["rolling_radius_m"] = float(d.qvel[0] / d.qvel[m.jnt_dofadr[m.joint("spin_left").id]])
    m, d = settled()
    d.qvel[:] = 0
    d.ctrl[:] = model.wheel_torques(8.0, -1.5)  # drive and turn for 0.3 s
    mujoco.mj_step(m, d, nstep=300)
    yaw = d.qpos[2]
    speed = d.qvel[0] * np.cos(yaw) + d.qvel[1] * np.sin(yaw)
    lateral = -d.qvel[0] * np.sin(yaw) + d.qvel[1] * np.cos(yaw)
    out.update({"turning_speed_m_s": float(speed), "turning_lateral_m_s": float(lateral),
                "slip_fraction": float(abs(lateral / speed)), "mujoco": mujoco.__version__})
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
