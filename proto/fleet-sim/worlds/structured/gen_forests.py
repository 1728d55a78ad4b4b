#!/usr/bin/env python3
"""Writes the cylinder forests of the structured suite, next to this script:
forest_00.toml .. forest_23.toml (a TurtleBot3 Burger) and disc_forest_025.toml (a disc robot
of radius 0.25 m, sparser).

Each forest is laid out in its own frame: the start at the origin facing +x, a field of
cylinders (radius 0.0375 m, 7.5 cm posts: table legs, stands, bollards) filling x 1.5 to 4.5 m,
y -1.5 to 1.5 m, open space past it, and the goal 6 to 7 m ahead on the x axis. The scene is
then turned as a whole by a yaw that differs from file to file.

Cylinders are drawn by dart throwing with a minimum surface-to-surface gap (the forest's
narrowest gap, drawn from NARROWEST_GAP_M), after one tight pair is planted at exactly that gap
near the straight line, so that every forest holds a gap that narrow where the robot will
meet it. Densities differ from file to file, so some forests are tight and some loose.

Every forest is verified passable before it is written: on a 2 cm grid over the field's band
(|y| <= 1.5 m, so that the path goes through the field, not round it), the widest path from
start to goal is searched for (the path whose narrowest point is widest), and a forest is
redrawn unless that path clears a disc of the planner's keep-out radius plus 2 cm for the grid:
0.1054 + 0.03 + 0.02 m for the Burger (its disc and the planner's margin), 0.25 + 0.03 + 0.02 m
for the disc robot. The check runs on the coordinates as written (rounded, turned back).

Deterministic: every forest has its own seeded generator, so a rerun writes the same files.
Standard library only. Run: python3 proto/fleet-sim/worlds/structured/gen_forests.py
"""

import heapq
import math
import os
import random
import textwrap

TREE_RADIUS_M = 0.0375
# The planner keeps a disc of 0.1054 m (the Burger's smallest enclosing disc) plus a 0.03 m
# margin clear; the grid search adds one more cell's worth.
BURGER_KEEPOUT_RADIUS_M = 0.1054
PLANNER_MARGIN_M = 0.03
GRID_SLACK_M = 0.02
CELL_M = 0.02
# Clearances are computed up to this, m: a path that keeps more is reported as keeping this.
WIDTH_CAP_M = 0.6

FIELD_X_M = (1.5, 4.5)
FIELD_Y_M = (-1.5, 1.5)
NARROWEST_GAP_M = (0.30, 0.35)
FOREST_COUNT = 24
# Cylinders aimed for, per forest, cycling from loose to as dense as dart throwing allows
# (about 45 in the field); None is a jittered lattice, denser still.
TARGET_TREES = (22, 28, 34, 40, 60, None)

HERE = os.path.dirname(os.path.abspath(__file__))


def rotate(x, y, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * x - s * y, s * x + c * y)


def narrowest_gap_m(trees):
    """The smallest surface-to-surface gap between two cylinders, m."""
    best = math.inf
    for i, (xa, ya) in enumerate(trees):
        for xb, yb in trees[i + 1:]:
            best = min(best, math.hypot(xa - xb, ya - yb) - 2 * TREE_RADIUS_M)
    return best


def clear_of_all(trees, x, y, gap_m):
    reach = gap_m + 2 * TREE_RADIUS_M
    return all(math.hypot(x - tx, y - ty) >= reach for tx, ty in trees)


def tight_pair(rng, gap_m, field_x):
    """Two cylinders exactly `gap_m` apart, straddling a point close to the line at a random
    angle: the forest's narrowest gap, where the robot will meet it."""
    cx = rng.uniform(field_x[0] + 0.5, field_x[1] - 0.5)
    cy = rng.uniform(-0.4, 0.4)
    angle = rng.uniform(0.0, math.pi)
    half = 0.5 * (gap_m + 2 * TREE_RADIUS_M)
    return [(cx + sign * half * math.cos(angle), cy + sign * half * math.sin(angle))
            for sign in (1.0, -1.0)]


def draw_lattice(rng, gap_m, field_x, field_y):
    """A dense forest: the tight pair, then a triangular lattice (an orchard, a hall of
    columns) whose spacing leaves gaps of up to 0.05 m above `gap_m`, at a random angle and
    offset, each post moved at random by up to half that extra (so that lattice neighbours
    keep `gap_m`), and dropped where it would come nearer than `gap_m` to the tight pair. The ways through are then only a
    little wider than the keep-out disc and some draws have none: those the check refuses."""
    trees = tight_pair(rng, gap_m, field_x)
    extra_m = rng.uniform(0.0, 0.05)
    spacing_m = gap_m + 2 * TREE_RADIUS_M + extra_m
    jitter_m = 0.5 * extra_m
    row_m = spacing_m * math.sqrt(3.0) / 2.0
    angle = rng.uniform(0.0, math.pi / 3.0)
    ox, oy = rng.uniform(0.0, spacing_m), rng.uniform(0.0, row_m)
    cx, cy = 0.5 * (field_x[0] + field_x[1]), 0.5 * (field_y[0] + field_y[1])
    reach = 3.0
    rows = int(reach / row_m) + 1
    cols = int(reach / spacing_m) + 1
    points = []
    for j in range(-rows, rows + 1):
        for i in range(-cols, cols + 1):
            u = ox + i * spacing_m + (0.5 * spacing_m if j % 2 else 0.0)
            v = oy + j * row_m
            x, y = rotate(u, v, angle)
            r, a = rng.uniform(0.0, jitter_m), rng.uniform(0.0, 2 * math.pi)
            x, y = cx + x + r * math.cos(a), cy + y + r * math.sin(a)
            if field_x[0] <= x <= field_x[1] and field_y[0] <= y <= field_y[1]:
                points.append((x, y))
    for x, y in points:
        if clear_of_all(trees, x, y, gap_m):
            trees.append((x, y))
    return trees


def draw_forest(rng, gap_m, target, field_x, field_y):
    """Cylinder centres in the forest's own frame: the tight pair, then darts thrown until
    `target` cylinders stand or the field is full; `target` None draws a lattice instead."""
    if target is None:
        return draw_lattice(rng, gap_m, field_x, field_y)
    trees = tight_pair(rng, gap_m, field_x)
    misses = 0
    while len(trees) < target and misses < 30000:
        x = rng.uniform(*field_x)
        y = rng.uniform(*field_y)
        if clear_of_all(trees, x, y, gap_m):
            trees.append((x, y))
            misses = 0
        else:
            misses += 1
    return trees


def widest_path_clearance_m(trees, start, goal, band_y):
    """The largest clearance (distance from the path to the nearest cylinder's surface) any
    8-connected path of grid cells from `start` to `goal` keeps, with the path inside the band
    |y| in `band_y` and x between the start and the goal (0.5 m beyond each). Found by a
    widest-path search (Dijkstra on the bottleneck)."""
    x0, x1 = min(start[0], goal[0]) - 0.5, max(start[0], goal[0]) + 0.5
    y0, y1 = band_y
    nx = int(round((x1 - x0) / CELL_M)) + 1
    ny = int(round((y1 - y0) / CELL_M)) + 1
    # Cylinders by bucket, so that a cell looks only at the 3 x 3 buckets around its own:
    # that sees every cylinder within one bucket's size, so clearances are capped there
    # (WIDTH_CAP_M; wider does not matter to a check).
    cap_m = WIDTH_CAP_M
    bucket_m = WIDTH_CAP_M
    buckets = {}
    for tx, ty in trees:
        buckets.setdefault((int(math.floor(tx / bucket_m)), int(math.floor(ty / bucket_m))), []).append((tx, ty))

    def clearance(ix, iy):
        x, y = x0 + ix * CELL_M, y0 + iy * CELL_M
        bx, by = int(math.floor(x / bucket_m)), int(math.floor(y / bucket_m))
        best = cap_m
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for tx, ty in buckets.get((bx + dx, by + dy), ()):
                    best = min(best, math.hypot(x - tx, y - ty) - TREE_RADIUS_M)
        return best

    def cell(p):
        return (int(round((p[0] - x0) / CELL_M)), int(round((p[1] - y0) / CELL_M)))

    start_cell, goal_cell = cell(start), cell(goal)
    cache = {}

    def c(ix, iy):
        key = (ix, iy)
        if key not in cache:
            cache[key] = clearance(ix, iy)
        return cache[key]

    best = {start_cell: c(*start_cell)}
    heap = [(-best[start_cell], start_cell)]
    while heap:
        neg, (ix, iy) = heapq.heappop(heap)
        width = -neg
        if (ix, iy) == goal_cell:
            return width
        if width < best.get((ix, iy), -math.inf):
            continue
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                jx, jy = ix + dx, iy + dy
                if (dx, dy) == (0, 0) or not (0 <= jx < nx and 0 <= jy < ny):
                    continue
                w = min(width, c(jx, jy))
                if w > best.get((jx, jy), -math.inf):
                    best[(jx, jy)] = w
                    heapq.heappush(heap, (-w, (jx, jy)))
    return 0.0


def comment_header(paragraphs):
    """TOML comment lines, each paragraph wrapped to 96 columns."""
    lines = []
    for p in paragraphs:
        lines.extend(textwrap.wrap(p, width=96, initial_indent="# ", subsequent_indent="# "))
    return "\n".join(lines) + "\n"


def passes(width_m):
    """How wide a disc the widest way through passes, in words."""
    if width_m >= WIDTH_CAP_M:
        return f"a disc over {2 * WIDTH_CAP_M:.2f} m across passes"
    return f"a disc up to {2 * width_m:.3f} m across passes"


def r4(v):
    return round(v, 4)


def scene(rng, gap_m, target, yaw, goal_x, field_x, field_y, needed_radius_m):
    """Draws until the forest passes `needed_radius_m`; returns the world-frame trees (rounded),
    the goal, the widest path's clearance, the narrowest gap and the redraws it took."""
    redraws = 0
    while True:
        local = draw_forest(rng, gap_m, target, field_x, field_y)
        world = [tuple(r4(v) for v in rotate(x, y, yaw)) for x, y in local]
        goal = tuple(r4(v) for v in rotate(goal_x, 0.0, yaw))
        # Check what is written: the rounded coordinates, turned back into the forest's frame.
        back = [rotate(x, y, -yaw) for x, y in world]
        goal_back = rotate(goal[0], goal[1], -yaw)
        width_m = widest_path_clearance_m(back, (0.0, 0.0), goal_back, field_y)
        if width_m >= needed_radius_m:
            return world, goal, width_m, narrowest_gap_m(world), redraws
        redraws += 1


def circles_toml(trees):
    out = []
    for x, y in trees:
        out.append("[[obstacles]]\nkind = \"circle\"\ncenter = [%.4f, %.4f]\nradius = %.4f\n" % (x, y, TREE_RADIUS_M))
    return "\n".join(out)


LIDAR_LDS01 = """[lidar]                # TurtleBot3 LDS-01
model = "lds-01"
beams = 360
range_min = 0.12
range_max = 3.5
rate_hz = 5.0
noise_std = 0.01
"""


def write(name, text):
    with open(os.path.join(HERE, name + ".toml"), "w") as f:
        f.write(text)


def burger_forests():
    keepout_m = BURGER_KEEPOUT_RADIUS_M + PLANNER_MARGIN_M
    needed_m = keepout_m + GRID_SLACK_M
    for i in range(FOREST_COUNT):
        rng = random.Random(20261215 + i)
        gap_m = round(rng.uniform(*NARROWEST_GAP_M), 3)
        target = TARGET_TREES[i % len(TARGET_TREES)]
        # Yaws spread over the turn, in an order that does not follow the density cycle.
        yaw = round(-math.pi + ((i * 7) % FOREST_COUNT + 0.5) * 2 * math.pi / FOREST_COUNT, 3)
        goal_x = round(rng.uniform(6.0, 7.0), 2)
        trees, goal, width_m, narrowest_m, redraws = scene(
            rng, gap_m, target, yaw, goal_x, FIELD_X_M, FIELD_Y_M, needed_m)
        name = "forest_%02d" % i
        past_m = goal_x - FIELD_X_M[1]
        if target is None:
            layout = ("the rest stand in a jittered triangular lattice (an orchard, a hall of "
                      "columns), so most gaps are only a little wider.")
        else:
            layout = "the others, placed at random, are at least that, many much wider."
        header = comment_header([
            f"{name}: a forest of {len(trees)} posts 7.5 cm across (table and chair legs, "
            f"stands, bollards: cylinders of radius {TREE_RADIUS_M} m) fills a 3 x 3 m field "
            f"between the start and the goal, which lies {goal_x} m straight ahead, "
            f"{past_m:.2f} m past the field's far edge, in open space. The narrowest gap "
            f"between two posts is {narrowest_m:.3f} m (a pair planted near the straight "
            f"line); {layout} The planner's keep-out disc for the Burger (0.1054 m plus its "
            f"0.03 m margin) is {2 * keepout_m:.3f} m across; through the field, "
            f"{passes(width_m)} (gen_forests.py checks this on a 2 cm grid).",
            "A good planner must see posts one or two beams wide at range (1 degree per beam "
            "is 5 cm at 3 m), thread a way through the field, or round it, without touching a "
            "post, not stall in front of gaps that are narrow but wide enough, and go on "
            f"across the open space to the goal. Route about {goal_x} to {goal_x + 1.5:.1f} m.",
            f"Laid out in its own frame, then turned as a whole by {yaw} rad.",
            "Written by gen_forests.py (seeded): change the script and rerun it, not this file.",
        ])
        text = header + f"""name = "{name}"
robot_radius = 0.105   # TurtleBot3 Burger

{LIDAR_LDS01}
{circles_toml(trees)}
[[robots]]
id = "tb3_0"
start = [0.0, 0.0, {yaw}]
goal = [{goal[0]:.4f}, {goal[1]:.4f}]
"""
        write(name, text)
        print(f"{name}.toml: {len(trees)} cylinders, narrowest gap {narrowest_m:.3f} m, "
              f"{passes(width_m)}, yaw {yaw} rad, goal {goal_x} m, "
              f"{redraws} redraws")


def disc_forest():
    robot_radius_m = 0.25
    keepout_m = robot_radius_m + PLANNER_MARGIN_M
    needed_m = keepout_m + GRID_SLACK_M
    rng = random.Random(20261216)
    # Gaps from 0.62 m: the disc's keep-out is 0.56 m across, the check's disc 0.60 m.
    gap_m = round(rng.uniform(0.62, 0.66), 3)
    yaw = 0.9
    goal_x = 6.5
    trees, goal, width_m, narrowest_m, redraws = scene(
        rng, gap_m, 14, yaw, goal_x, FIELD_X_M, FIELD_Y_M, needed_m)
    name = "disc_forest_025"
    past_m = goal_x - FIELD_X_M[1]
    header = comment_header([
        f"{name}: a big round robot (a disc of radius 0.25 m about the wheel axis, 0.5 m "
        f"across) crosses a sparse forest of {len(trees)} posts 7.5 cm across (cylinders of "
        f"radius {TREE_RADIUS_M} m) in a 3 x 3 m field; the goal lies {goal_x} m straight "
        f"ahead, {past_m:.2f} m past the field, in open space. The narrowest gap between two "
        f"posts is {narrowest_m:.3f} m; the planner's keep-out disc for this robot (0.25 m "
        f"plus its 0.03 m margin) is {2 * keepout_m:.2f} m across, and through the field "
        f"{passes(width_m)} (gen_forests.py checks this on a 2 cm grid).",
        "A good planner must plan for the robot it drives, not for a Burger: gaps a Burger "
        "would take easily are too narrow here. It must find a way through (or round) that "
        "the 0.5 m disc fits, without touching a post, and go on to the goal. Route about "
        f"{goal_x} to {goal_x + 1.5:.1f} m.",
        f"Laid out in its own frame, then turned as a whole by {yaw} rad.",
        "Written by gen_forests.py (seeded): change the script and rerun it, not this file.",
    ])
    text = header + f"""name = "{name}"
footprint = "disc"
robot_radius = 0.25    # a disc robot 0.5 m across

{LIDAR_LDS01}
{circles_toml(trees)}
[[robots]]
id = "tb3_0"
start = [0.0, 0.0, {yaw}]
goal = [{goal[0]:.4f}, {goal[1]:.4f}]
"""
    write(name, text)
    print(f"{name}.toml: {len(trees)} cylinders, narrowest gap {narrowest_m:.3f} m, "
          f"{passes(width_m)}, yaw {yaw} rad, goal {goal_x} m, "
          f"{redraws} redraws")


def main():
    burger_forests()
    disc_forest()
    print(f"{FOREST_COUNT + 1} forests written ({FOREST_COUNT} for the Burger, 1 for the disc robot)")


if __name__ == "__main__":
    main()
