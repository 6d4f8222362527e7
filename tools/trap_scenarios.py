#!/usr/bin/env python3
"""Writes the trap family of the flux-against-potential study into config/scenarios/traps/.

    python3 tools/trap_scenarios.py [--out config/scenarios/traps]

Every scenario is the same short flight: the five UAVs start at rest in the paper's square
pyramid (already gathered), the scripted hand hovers for 2 s, then pushes the leader straight
ahead (+x) at 0.5 m/s from 6 s on and keeps pushing to the end. One obstacle, named `trap`, stands
in the way, its near side at x = 11.8 m, 20 m tall (z in [-9, 11], the swarm flies at z in [0, 2]:
going over or under it is a longer way than around its sides), so that
`--set obstacles.list[0].flux=W` sets the flux field's one parameter. The geometries
(docs/experiments.md, "Flux against potential: a trap study"):

- corner-<angle>: a 10 m wall across the path (y in [-4, 6]) and a 4 m wing that closes its -y
  end at the given interior angle, built of overlapping vertical cylinders (cuboids cannot turn);
- gap-<w>: two 5 m walls across the path with a gap of w m between them, centred on the path;
- u-trap: a 6 m wide, 4 m deep pocket facing the approach;
- passage-<w>: a corridor w m wide and 6 m long through a wall 16 m wide.

The files are checked in; this tool is how they were made (tests/traps.rs loads each one).
Standard library only.
"""

import argparse
import math
import os

HEADER = """\
# {title}
#
# Written by tools/trap_scenarios.py (do not edit by hand: change the tool and run it again).
# The flux-against-potential trap study, docs/experiments.md "Flux against potential: a trap study".
# The swarm starts gathered and is pushed straight ahead (+x) at 0.5 m/s from 6 s on; it succeeds
# when every UAV gets beyond the obstacle (passed_obstacles, docs/summary.md) before the end.
# Everything not written here takes its default (docs/scenario.md), so the graph is `full`; the gains
# and links below are the default scenario's (paper.toml gives the reasons).

name = "{name}"
description = "{description}"
seed = 1
duration_s = {duration}

"""

SWARM = """\
# The paper's square pyramid (ERRATA), already gathered: each UAV starts at its template position.
[[uavs]]
id = 1
initial_position_m = [0.0, 0.0, 2.0]

[[uavs]]
id = 2
initial_position_m = [-1.0, -1.0, 0.0]

[[uavs]]
id = 3
initial_position_m = [1.0, 1.0, 0.0]

[[uavs]]
id = 4
initial_position_m = [-1.0, 1.0, 0.0]

[[uavs]]
id = 5
initial_position_m = [1.0, -1.0, 0.0]

[formation]
leader = 1
law = "displacement"
variant = "default"
template_m = [[0.0, 0.0, 2.0], [-1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [1.0, -1.0, 0.0]]

[obstacles]
field = "flux"

"""

SCRIPT = """\
[operator.script]
waypoints = [
  {{ t_s = 0.0, position_m = [0.0, 0.0, 0.0] }},
  {{ t_s = 2.0, position_m = [0.0, 0.0, 0.0] }},
  {{ t_s = 6.0, position_m = [0.05, 0.0, 0.0] }},   # 0.5 m/s ahead, and keep pushing
]

# The default scenario's gains, stability parameters and links.
[gains]
k_n = 10.0
k_s = 1.0
k_m = 0.5
k_v = 0.25
k_c = 0.08
k_d = 0.05
alpha_m = 4.0
alpha_s = 0.6
beta = 1.3
max_feedback_force_n = 3.3

[stability]
p = 0.05
q = 2.0
delta = 4.24
epsilon = 0.1

[network.master_to_leader]
delay = {{ process = "uniform", min_s = 0.0, max_s = 0.3, hold_s = 0.01 }}
delay_bound_s = 0.7

[network.leader_to_master]
delay = {{ process = "uniform", min_s = 0.0, max_s = 0.8, hold_s = 0.01 }}
delay_bound_s = 1.2

[network.uav_to_uav]
delay = {{ process = "uniform", min_s = 0.0, max_s = 0.8, hold_s = 0.01 }}
delay_bound_s = 1.2

[metrics]
pass_axis = [1.0, 0.0, 0.0]
final_hover_s = 10.0
"""

# The obstacle's near side and its height.
FRONT_X = 11.8
THICK = 0.4
Z_CENTER, Z_HALF = 1.0, 10.0
# The pickets of an oblique wall: radius and spacing along the wall, m.
PICKET_R = 0.2
PICKET_STEP = 0.2
FLUX = 6.0
DURATION = 90.0


def fmt(x):
    """A float as TOML, short and exact enough (mm)."""
    s = f"{x:.3f}".rstrip("0")
    return s + "0" if s.endswith(".") else s


def cuboid(x0, x1, y0, y1, why):
    c = [(x0 + x1) / 2, (y0 + y1) / 2, Z_CENTER]
    h = [(x1 - x0) / 2, (y1 - y0) / 2, Z_HALF]
    return (
        f'  {{ shape = "cuboid", center_m = [{", ".join(map(fmt, c))}], '
        f'half_extents_m = [{", ".join(map(fmt, h))}] }},   # {why}'
    )


def pickets(start, direction_deg, length, why):
    """Overlapping cylinders from `start` along `direction_deg` (from +x, counter-clockwise)."""
    n = int(round(length / PICKET_STEP))
    dx, dy = math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg))
    out = []
    for k in range(n + 1):
        x, y = start[0] + k * PICKET_STEP * dx, start[1] + k * PICKET_STEP * dy
        out.append(
            f'  {{ shape = "cylinder", center_m = [{fmt(x)}, {fmt(y)}, {fmt(Z_CENTER)}], '
            f"radius_m = {fmt(PICKET_R)}, half_height_m = {fmt(Z_HALF)} }},"
        )
    out[0] += f"   # {why}: {n + 1} pickets"
    return out


def obstacle(parts):
    return "[[obstacles.list]]\nname = \"trap\"\nflux = {}\nparts = [\n{}\n]\n\n".format(fmt(FLUX), "\n".join(parts))


def corner(angle):
    # Wall A across the path, its back at x = FRONT_X + THICK; the wing leaves A's -y end at the
    # interior angle `angle` between the wing and A (A runs along +y from the vertex).
    vx, vy = FRONT_X + THICK / 2, -4.0
    parts = [cuboid(FRONT_X, FRONT_X + THICK, vy, 6.0, "across the path, y in [-4, 6]")]
    parts += pickets((vx, vy), 90.0 + angle, 4.0, f"the wing, {angle} degrees from the wall")
    return (
        f"corner-{angle}",
        f"A concave corner of {angle} degrees across the path",
        f"A corner trap of {angle} degrees: a 10 m wall across the path and a 4 m wing closing its -y end.",
        obstacle(parts),
    )


def gap(width):
    w = width / 2
    parts = [
        cuboid(FRONT_X, FRONT_X + THICK, w, w + 5.0, "the +y wall"),
        cuboid(FRONT_X, FRONT_X + THICK, -w - 5.0, -w, "the -y wall"),
    ]
    tag = fmt(width).replace(".", "p")
    return (
        f"gap-{tag}",
        f"A gap of {fmt(width)} m between two walls across the path",
        f"A gap of {fmt(width)} m between two 5 m walls across the path (the formation is 2 m wide).",
        obstacle(parts),
    )


def u_trap():
    back = FRONT_X + 4.0
    parts = [
        cuboid(back, back + THICK, -3.4, 3.4, "the back of the pocket, y in [-3.4, 3.4]"),
        cuboid(FRONT_X, back, 3.0, 3.4, "the +y side, 4 m deep"),
        cuboid(FRONT_X, back, -3.4, -3.0, "the -y side"),
    ]
    return (
        "u-trap",
        "A U-shaped pocket, 6 m wide and 4 m deep, facing the approach",
        "A U-trap: a pocket 6 m wide (inside) and 4 m deep, open toward the approaching formation.",
        obstacle(parts),
    )


def passage(width):
    w = width / 2
    parts = [
        cuboid(FRONT_X, FRONT_X + 6.0, w, 8.0, "the +y block"),
        cuboid(FRONT_X, FRONT_X + 6.0, -8.0, -w, "the -y block"),
    ]
    tag = fmt(width).replace(".", "p")
    return (
        f"passage-{tag}",
        f"A corridor {fmt(width)} m wide and 6 m long through a wall",
        f"A narrow passage: a corridor {fmt(width)} m wide and 6 m long through a 16 m wall.",
        obstacle(parts),
    )


def family():
    return [corner(60), corner(90), corner(120), gap(1.5), gap(3.0), gap(5.0), u_trap(), passage(3.0)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "config", "scenarios", "traps"))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for name, description, title, obstacles in family():
        text = HEADER.format(title=title, name=name, description=description, duration=fmt(DURATION))
        text += SWARM + obstacles + SCRIPT.format()
        with open(os.path.join(args.out, name + ".toml"), "w") as f:
            f.write(text)
        print(os.path.join(args.out, name + ".toml"))


if __name__ == "__main__":
    main()
