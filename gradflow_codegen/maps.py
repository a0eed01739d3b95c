"""Random disk maps for studies, benchmarks and tests, and the unicycle model file of a map.

    disks = random_disks(seed=3, count=50, workspace_radius=10)
    starts = free_starts(seed=3, disks=disks, count=20, workspace_radius=10)
    text = unicycle_map_model("map50", disks, workspace_radius=10, potential="barrier")
    scene = narrow_gap_map(seed=7)   # 50 disks, gaps down to 0.3, a target anywhere free

The generator keeps every gap between two disks, and between a disk and the workspace's
edge, at least ``gap`` wide (so that the barrier's ranges do not merge into pockets with
local minima), keeps ``target_clearance`` around the target free, and redraws until the
disks cover at most ``max_cover`` of the workspace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: A drawn disk: its centre and radius as numbers (the model file's obstacles.Disk holds expressions).
DiskValues = tuple[tuple[float, float], float]


def random_disks(seed: int, count: int, workspace_radius: float = 10.0,
                 radii: tuple[float, float] = (0.2, 0.7), gap: float = 0.6,
                 target: tuple[float, float] = (0.0, 0.0), target_clearance: float = 1.0,
                 max_cover: float = 0.15, attempts: int = 200_000) -> list[DiskValues]:
    """``count`` disks ((x, y), r) drawn uniformly in the workspace disk of the given radius."""
    rng = np.random.default_rng(seed)
    for _ in range(100):
        disks: list[DiskValues] = []
        for _ in range(attempts):
            if len(disks) == count:
                break
            radius = float(rng.uniform(*radii))
            center = rng.uniform(-workspace_radius, workspace_radius, 2)
            if (math.hypot(*center) > workspace_radius - radius - gap
                    or math.hypot(*(center - target)) < radius + target_clearance
                    or any(math.hypot(*(center - np.asarray(c))) < radius + r + gap
                           for c, r in disks)):
                continue
            disks.append(((float(center[0]), float(center[1])), radius))
        cover = sum(r * r for _, r in disks) / workspace_radius ** 2
        if len(disks) == count and cover <= max_cover:
            return disks
    raise ValueError(f"cannot place {count} disks in a workspace of radius {workspace_radius} "
                     f"with gaps of {gap} covering at most {max_cover:.0%}")


#: How many random points free_starts draws per start before it gives up (a workspace with
#: no free room would otherwise be searched forever).
MAX_DRAWS_PER_START = 10_000


def free_starts(seed: int, disks: list[DiskValues], count: int, workspace_radius: float = 10.0,
                margin: float = 0.5) -> np.ndarray:
    """``count`` unicycle states (x, y, theta) at least ``margin`` from every disk and from
    the workspace's edge, headings uniform in (-pi, pi]."""
    if not workspace_radius > margin:
        raise ValueError(f"a workspace of radius {workspace_radius} has no point {margin} "
                         "from its edge")
    rng = np.random.default_rng(seed)
    starts = []
    for _ in range(MAX_DRAWS_PER_START * max(count, 1)):
        if len(starts) == count:
            break
        p = rng.uniform(-workspace_radius, workspace_radius, 2)
        if math.hypot(*p) > workspace_radius - margin or any(
                math.hypot(*(p - np.asarray(c))) < r + margin for c, r in disks):
            continue
        starts.append((p[0], p[1], rng.uniform(-math.pi, math.pi)))
    if len(starts) < count:
        raise ValueError(f"found {len(starts)} of {count} starts {margin} clear of the disks "
                         f"and the edge in {MAX_DRAWS_PER_START * count} draws: the free part "
                         "of the workspace is too small")
    return np.array(starts)


def map_parameters(disks: list[DiskValues]) -> dict[str, float]:
    """The parameter values of a map in a model made with ``parameterized=True``."""
    values = {}
    for i, ((x, y), r) in enumerate(disks):
        values.update({f"cx{i}": x, f"cy{i}": y, f"r{i}": r})
    return values


def unicycle_map_model(name: str, disks: list[DiskValues], workspace_radius: float = 10.0,
                       potential: str = "barrier", target=(0, 0, 0), x0=None,
                       gamma: float = 0.1, epsilon: float = 0.05, t_final: float = 200,
                       substeps: int = 10, K: int | str = 5, parameterized: bool = False,
                       flow: str = "gradient") -> str:
    """A model file (YAML text) of the unicycle in this map. ``potential`` is ``barrier``
    (the defaults in docs/method.md, obstacles) or ``navigation`` (with K, a whole number or
    ``"auto"``); ``flow`` is the controller's reference flow (``gradient`` or
    ``normalized``). With ``parameterized``, the disks' centres and radii are parameters
    (``cx3, cy3, r3``) with this map as their defaults: one package then serves every map of
    as many disks (``params=map_parameters(other)``)."""
    x0 = list(free_starts(0, disks, 1, workspace_radius)[0]) if x0 is None else list(x0)
    target = [float(value) for value in target]
    kind = "{barrier: {target: %s}}" % target if potential == "barrier" \
        else "{navigation: {target: %s, K: %s}}" % (target, K)
    lines = [f"name: {name}", "states: [x1, x2, x3]", "angles: [x3]"]
    if parameterized:
        lines += ["parameters:"] + [f"  {key}: {value!r}"
                                    for key, value in map_parameters(disks).items()]
    lines += ["vector_fields:", "  f1: [cos(x3), sin(x3), 0]", "  f2: [0, 0, 1]",
              "obstacles:", "  coordinates: [x1, x2]",
              f"  workspace: {{center: [0, 0], radius: {workspace_radius!r}}}", "  disks:"]
    lines += [f"    - {{center: [cx{i}, cy{i}], radius: r{i}}}" if parameterized
              else f"    - {{center: [{c[0]!r}, {c[1]!r}], radius: {r!r}}}"
              for i, (c, r) in enumerate(disks)]
    lines += [f"potential: {kind}", "basis: {fields: [f1, f2], brackets: [[f1, f2]]}",
              f"controller: {{gamma: {gamma!r}, epsilon: {epsilon!r}, flow: {flow}}}",
              f"simulation: {{x0: {[float(v) for v in x0]}, t0: 0, t_final: {t_final!r}, "
              f"substeps: {substeps}}}"]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class Scene:
    """A map with a target anywhere free and starts to drive from."""

    disks: list
    target: tuple[float, float, float]
    starts: np.ndarray
    workspace_radius: float


def narrow_gap_map(seed: int, count: int = 50, workspace_radius: float = 10.0,
                   gap: float = 0.3, max_cover: float = 0.15, starts: int = 20) -> Scene:
    """The seeded narrow-gap family: ``count`` disks covering at most ``max_cover`` of the
    workspace with gaps down to ``gap`` (the barrier's ranges overlap there: pockets with
    local minima), a target anywhere free (at least 0.5 from every disk and the edge, any
    heading) and ``starts`` free unicycle states."""
    disks = random_disks(seed, count, workspace_radius, gap=gap, target_clearance=0.0,
                         max_cover=max_cover)
    target = free_starts(seed + 10_000, disks, 1, workspace_radius)[0]
    return Scene(disks, tuple(float(v) for v in target),
                 free_starts(seed + 20_000, disks, starts, workspace_radius), workspace_radius)
