"""n-link chains as MJCF text, for the dynamics' growth with the number of bodies.

Every number is chosen so that one task stays comparable as n grows: the chain is 1 m long and
weighs 1 kg whatever n (links of 1/n m and 1/n kg, thin capsules whose inertia MuJoCo computes
from the geom) and hangs from a fixed pivot 1.5 m above the floor. Each joint's motor is sized to
the load it carries: twice the torque that holds the chain beyond it out horizontally,
gear_i = 2 · 9.81 · m_i · l_i with m_i = (n − i)/n kg the mass beyond joint i and l_i = m_i/2 m
its lever (ctrl in [−1, 1]; 9.81 N m at the pivot), so that a control of one unit accelerates
every part of the chain alike. No damping, no contacts: the chain swings freely.
"""

from __future__ import annotations


def chain_xml(n: int, joint: str = "hinge") -> str:
    """An n-link chain whose links are joined by hinges about −y (planar, in the x–z plane)
    or by ball joints (3-D; each driven by three motors about the link's own axes)."""
    if joint not in ("hinge", "ball"):
        raise ValueError(f"joint must be 'hinge' or 'ball', not {joint!r}")
    length, mass = 1.0 / n, 1.0 / n
    radius = min(0.02, 0.2 * length)
    bodies, motors = [], []
    for i in range(n):
        pos = "0 0 1.5" if i == 0 else f"0 0 {-length:.17g}"
        attrs = 'axis="0 -1 0"' if joint == "hinge" else 'type="ball"'
        bodies.append(f'<body name="link{i}" pos="{pos}"><joint name="j{i}" {attrs}/>'
                      f'<geom name="link{i}" fromto="0 0 0 0 0 {-length:.17g}"/>')
        beyond = (n - i) / n
        gear = 2 * 9.81 * beyond * beyond / 2
        if joint == "hinge":
            motors.append(f'<motor name="m{i}" joint="j{i}" gear="{gear:.17g}" '
                          'ctrlrange="-1 1"/>')
        else:
            for k, axis in enumerate(("1 0 0", "0 1 0", "0 0 1")):
                g = " ".join(f"{gear * float(c):.17g}" for c in axis.split())
                motors.append(f'<motor name="m{i}_{"xyz"[k]}" joint="j{i}" gear="{g} 0 0 0" '
                              'ctrlrange="-1 1"/>')
    tip = f'<site name="tip" pos="0 0 {-length:.17g}"/>'
    tree = "".join(bodies) + tip + "</body>" * n
    return f"""<mujoco model="chain{n}_{joint}">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="RK4"><flag contact="disable"/></option>
  <default>
    <geom type="capsule" size="{radius:.17g}" mass="{mass:.17g}" contype="0" conaffinity="0"/>
  </default>
  <worldbody>{tree}</worldbody>
  <actuator>{"".join(motors)}</actuator>
</mujoco>
"""
