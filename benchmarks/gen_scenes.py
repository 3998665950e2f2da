"""Seeded planning scenes for the planning benchmark (``bench_plan.py --generated``).

The set is fixed (the kinds, counts and seeds below) and is not tuned to the planner: 42
scenes of straight slots, L and S corridors, random fields of discs and boxes, zigzags of
thin walls and grid mazes, with rectangles, triangles, L-shaped and thin bodies, planar and
spatial (slots, windows and pillar fields for boxes).  Every scene is a ``ratmotion-scene/1``
TOML document with a ``[plan]`` section (RRTConnect, a seed per scene) whose start and goal
are free for the body.

Run ``.venv/bin/python benchmarks/gen_scenes.py OUTDIR`` to write the documents, or call
:func:`generate` for ``(name, text)`` pairs.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

__all__ = ["BODIES", "generate", "write", "main"]

#: Planar bodies (polygons in the body frame, reference point inside).
BODIES = {
    "rect": [[-0.3, -0.15], [0.3, -0.15], [0.3, 0.15], [-0.3, 0.15]],
    "square": [[-0.15, -0.15], [0.15, -0.15], [0.15, 0.15], [-0.15, 0.15]],
    "tri": [[-0.25, -0.2], [0.3, 0.0], [-0.25, 0.2]],
    "ell": [[-0.25, -0.15], [0.25, -0.15], [0.25, 0.0], [0.0, 0.0], [0.0, 0.25], [-0.25, 0.25]],
    "rod": [[-0.4, -0.05], [0.4, -0.05], [0.4, 0.05], [-0.4, 0.05]],
}
_HALF_WIDTH = {"rect": 0.15, "square": 0.15, "tri": 0.2, "ell": 0.25, "rod": 0.05}


def _f(x: float) -> str:
    return repr(round(float(x), 12))


def _vec(v) -> str:
    return "[" + ", ".join(_f(x) for x in v) + "]"


def _box(x0: float, y0: float, x1: float, y1: float) -> list:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def _planar(name: str, desc: str, bounds, body: str, obstacles: list, start, goal,
            seed: int) -> tuple[str, str]:
    lines = ['format = "ratmotion-scene/1"', f'name = "{name}"', 'space = "planar"',
             f'description = "{desc}"', "", "[workspace]",
             f"bounds = [{_vec(bounds[0])}, {_vec(bounds[1])}]", "", "[body]",
             "polygon = [" + ", ".join(_vec(p) for p in BODIES[body]) + "]"]
    for ob in obstacles:
        lines += ["", "[[obstacles]]"]
        if ob[0] == "circle":
            lines.append(f"circle = {{ center = {_vec(ob[1])}, radius = {_f(ob[2])} }}")
        else:
            lines.append("polygon = [" + ", ".join(_vec(p) for p in ob[1]) + "]")
    lines += ["", "[plan]", f"start = {_vec(start)}", f"goal = {_vec(goal)}",
              'planner = "RRTConnect"', "time_limit = 20.0", f"seed = {seed}", ""]
    return name, "\n".join(lines)


def _slot(i: int, rng: np.random.Generator) -> tuple[str, str]:
    body = ["rect", "square", "tri", "rod", "rect", "ell"][i]
    hw = _HALF_WIDTH[body] + rng.uniform(0.06, 0.15)
    L = rng.uniform(3.0, 6.0)
    obs = [("poly", _box(2.0, 0.0, 2.0 + L, 2.0 - hw)), ("poly", _box(2.0, 2.0 + hw, 2.0 + L, 4.0))]
    return _planar(f"slot-{i}", f"straight slot, {body}", ([0, 0], [4.0 + L, 4.0]), body, obs,
                   [1.0, 2.0, 0.0], [3.0 + L, 2.0, 0.0], 100 + i)


def _l_corridor(i: int, rng: np.random.Generator) -> tuple[str, str]:
    body = ["rect", "square", "tri", "ell", "rect", "rod"][i]
    w = 2 * _HALF_WIDTH[body] + rng.uniform(0.5, 0.9)
    # an L: along y = 1 then up x = 5; the walls are the complement of the corridor
    obs = [("poly", _box(0.0, 1.0 + w / 2, 5.0 - w / 2, 7.0)),
           ("poly", _box(5.0 + w / 2, 0.0, 7.0, 7.0)),
           ("poly", _box(0.0, 0.0, 5.0 + w / 2, 1.0 - w / 2))]
    return _planar(f"l-corridor-{i}", f"L corridor, {body}", ([0, 0], [7.0, 7.0]), body, obs,
                   [0.8, 1.0, 0.0], [5.0, 6.3, math.pi / 2 * (i % 2)], 200 + i)


def _s_corridor(i: int, rng: np.random.Generator) -> tuple[str, str]:
    body = ["rect", "tri", "square", "ell", "rect", "rod"][i]
    gap = 2 * _HALF_WIDTH[body] + rng.uniform(0.45, 0.8)
    # two walls from opposite sides: the free path is an S
    y1, y2 = rng.uniform(3.8, 4.6), rng.uniform(1.4, 2.2)
    obs = [("poly", _box(2.4, 0.0, 2.8, y1)), ("poly", _box(5.2, 6.0 - y1, 5.6, 6.0)),
           ("poly", _box(2.4, y1 + gap, 2.8, 6.0)), ("poly", _box(5.2, 0.0, 5.6, 6.0 - y1 - gap))]
    del y2
    return _planar(f"s-corridor-{i}", f"S corridor, {body}", ([0, 0], [8.0, 6.0]), body, obs,
                   [1.0, 1.0, 0.0], [7.0, 5.0, 0.0], 300 + i)


def _field(i: int, rng: np.random.Generator) -> tuple[str, str]:
    body = ["rect", "tri", "ell", "square", "rod", "rect", "tri", "ell"][i]
    start, goal = np.array([0.7, 0.7]), np.array([9.3, 5.3])
    obs: list = []
    tries = 0
    while len(obs) < 18 and tries < 2000:
        tries += 1
        c = rng.uniform([1.5, 0.3], [8.5, 5.7])
        r = rng.uniform(0.2, 0.5)
        if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) < r + 0.8:
            continue
        if any(np.linalg.norm(c - np.array(o[1])) < r + o[2] + 0.55 for o in obs):
            continue
        obs.append(("circle", list(c), r))
    shapes = []
    for k, o in enumerate(obs):
        if k % 3 == 2:  # every third a box of the same extent
            (cx, cy), r = o[1], o[2] * 0.8
            shapes.append(("poly", _box(cx - r, cy - r, cx + r, cy + r)))
        else:
            shapes.append(o)
    return _planar(f"field-{i}", f"random field, {body}", ([0, 0], [10.0, 6.0]), body, shapes,
                   [*start, 0.0], [*goal, rng.uniform(-1.5, 1.5)], 400 + i)


def _zigzag(i: int, rng: np.random.Generator) -> tuple[str, str]:
    body = ["rect", "square", "tri", "rod", "ell", "rect"][i]
    n = 3 + i % 3
    gap = 2 * _HALF_WIDTH[body] + rng.uniform(0.5, 0.8)
    X = np.linspace(2.0, 2.0 + 1.6 * (n - 1), n)
    obs = []
    for k, x in enumerate(X):  # thin walls leaving a gap alternately at the top and bottom
        if k % 2 == 0:
            obs.append(("poly", _box(x - 0.05, 0.0, x + 0.05, 5.0 - gap)))
        else:
            obs.append(("poly", _box(x - 0.05, gap, x + 0.05, 5.0)))
    W = X[-1] + 2.0
    return _planar(f"zigzag-{i}", f"{n} thin walls in a zigzag, {body}", ([0, 0], [W, 5.0]),
                   body, obs, [1.0, 2.5, 0.0], [W - 1.0, 2.5, 0.0], 500 + i)


def _maze(i: int, rng: np.random.Generator) -> tuple[str, str]:
    body = ["square", "rect", "tri", "square"][i]
    n, cell = 5, 1.4
    # depth-first spanning tree of an n x n grid; walls where the tree has no edge
    seen = {(0, 0)}
    stack = [(0, 0)]
    open_: set = set()
    while stack:
        c = stack[-1]
        nb = [(c[0] + dx, c[1] + dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))]
        nb = [q for q in nb if 0 <= q[0] < n and 0 <= q[1] < n and q not in seen]
        if not nb:
            stack.pop()
            continue
        q = nb[int(rng.integers(len(nb)))]
        open_.add(frozenset((c, q)))
        seen.add(q)
        stack.append(q)
    t = 0.06
    obs = []
    for x in range(n):
        for y in range(n):
            if x + 1 < n and frozenset(((x, y), (x + 1, y))) not in open_:
                X = (x + 1) * cell
                obs.append(("poly", _box(X - t, y * cell - t, X + t, (y + 1) * cell + t)))
            if y + 1 < n and frozenset(((x, y), (x, y + 1))) not in open_:
                Y = (y + 1) * cell
                obs.append(("poly", _box(x * cell - t, Y - t, (x + 1) * cell + t, Y + t)))
    s = n * cell
    return _planar(f"maze-{i}", f"5 x 5 grid maze, {body}", ([0, 0], [s, s]), body, obs,
                   [cell / 2, cell / 2, 0.0], [s - cell / 2, s - cell / 2, 0.0], 600 + i)


def _spatial(i: int, rng: np.random.Generator) -> tuple[str, str]:
    kind = ["slot", "window", "pillars", "window", "slot", "pillars"][i]
    body = [[0.4, 0.2, 0.2], [0.6, 0.4, 0.1], [0.3, 0.3, 0.3], [0.5, 0.3, 0.2], [0.3, 0.3, 0.3],
            [0.6, 0.2, 0.2]][i]
    ident = [0.0, 0.0, 0.0, 1.0]
    obs = []
    if kind == "slot":  # a square tube along x
        a = max(body[1], body[2]) / 2 + rng.uniform(0.08, 0.15)
        for cy, cz, sy, sz in ((0, a + 0.5, 2 * a + 2.0, 1.0), (0, -a - 0.5, 2 * a + 2.0, 1.0),
                               (a + 0.5, 0, 1.0, 2 * a), (-a - 0.5, 0, 1.0, 2 * a)):
            obs.append(([3.0, sy, sz], [0.0, cy, cz, *ident]))
        start, goal = [-2.4, 0.0, 0.0, *ident], [2.4, 0.0, 0.0, *ident]
    elif kind == "window":
        w = max(body) + rng.uniform(0.25, 0.5)
        obs += [([0.2, 4.0, 1.5], [0.0, 0.0, -(w / 2 + 0.75), *ident]),
                ([0.2, 4.0, 1.5], [0.0, 0.0, w / 2 + 0.75, *ident]),
                ([0.2, 1.5, w], [0.0, -(w / 2 + 0.75), 0.0, *ident]),
                ([0.2, 1.5, w], [0.0, w / 2 + 0.75, 0.0, *ident])]
        start = [-2.0, rng.uniform(-1.2, 1.2), rng.uniform(-1.0, 1.0), *ident]
        h = rng.uniform(-0.6, 0.6)
        goal = [2.0, rng.uniform(-1.2, 1.2), rng.uniform(-1.0, 1.0), 0.0, 0.0, math.sin(h / 2),
                math.cos(h / 2)]
    else:
        for _ in range(10):
            c = rng.uniform([-1.5, -1.5], [1.5, 1.5])
            obs.append(([0.3, 0.3, 4.0], [c[0], c[1], 0.0, *ident]))
        start, goal = [-2.5, -1.8, 0.0, *ident], [2.5, 1.8, 0.0, *ident]
    lines = ['format = "ratmotion-scene/1"', f'name = "spatial-{kind}-{i}"', 'space = "spatial"',
             f'description = "spatial {kind}, box {body}"', "", "[workspace]",
             "bounds = [[-3.0, -2.0, -2.0], [3.0, 2.0, 2.0]]", "", "[body]", f"box = {_vec(body)}"]
    for size, pose in obs:
        lines += ["", "[[obstacles]]", f"box = {_vec(size)}", f"pose = {_vec(pose)}"]
    lines += ["", "[plan]", f"start = {_vec(start)}", f"goal = {_vec(goal)}",
              'planner = "RRTConnect"', "time_limit = 20.0", f"seed = {700 + i}", ""]
    return f"spatial-{kind}-{i}", "\n".join(lines)


_KINDS = [(_slot, 6), (_l_corridor, 6), (_s_corridor, 6), (_field, 8), (_zigzag, 6),
          (_maze, 4), (_spatial, 6)]


def generate(seed: int = 2026) -> list[tuple[str, str]]:
    """``(name, TOML text)`` of every scene, from one seed (each kind its own stream)."""
    out = []
    for k, (fn, count) in enumerate(_KINDS):
        rng = np.random.default_rng([seed, k])
        out += [fn(i, rng) for i in range(count)]
    return out


def write(outdir: str | Path, seed: int = 2026) -> list[Path]:
    """Write every scene as ``OUTDIR/<name>.toml``; returns the paths."""
    d = Path(outdir)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in generate(seed):
        p = d / f"{name}.toml"
        p.write_text(text)
        paths.append(p)
    return paths


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: gen_scenes.py OUTDIR", file=sys.stderr)
        return 2
    for p in write(args[0]):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
