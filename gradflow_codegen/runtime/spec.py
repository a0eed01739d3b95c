"""What a generated package knows of its model, as one typed value: :class:`ControllerSpec`,
built once by the generator from the derivation and written into the package as
``spec.json``. The package's ``__init__`` (its constants), the runtime and the generated C
(sizes, tables, defaults) all come from it.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

#: The file of a package that holds its spec.
SPEC_FILE = "spec.json"


@dataclass(frozen=True)
class ControllerSpec:
    """One model's controller: names and dimensions, the basis, the defaults and bounds.

    Sequences are tuples, mappings dicts in the model's order (JSON keeps both); `spec.json`
    is its :meth:`to_json`.
    """

    name: str
    version: str                 # gradflow-codegen's, that generated it
    model_hash: str
    build_key: str               # what build.key must say (torn imports)
    library: str                 # the file name of the compiled library
    description: str
    states: tuple
    controls: tuple
    time: str
    parameters: dict             # name -> default value, in the order of the C's p
    gamma: float
    epsilon: float
    simulation: dict             # x0, t0, t_final, substeps (the package's own choice)
    basis: dict                  # BASIS: {"S1": [...], "S2": [[...], ...], "kappa": [...]}
    fields: tuple                # S1 as indices into the controls
    brackets: tuple              # per bracket entry: (first input, second input) of its dithers
    kappa: tuple
    degrees: tuple               # per bracket entry: 2, 3 or 4
    signs: tuple                 # per entry: -1 for [f_i, [f_j, f_i]]
    functions: tuple             # the short names of the CasADi functions Python calls
    constants: tuple             # the shared numbers the C was built with (constants.c_table)
    limits: dict = field(default_factory=dict)       # control or actuator name -> U
    rate_limits: dict = field(default_factory=dict)  # control or actuator name -> A
    actuators: tuple = ()        # the actuators' names (bound rows after the controls)
    hold: float | None = None    # the model's hold distance
    smooth: bool | None = None   # as declared (None: on when rates are bounded)
    sampling: str = "fixed"      # fixed or adaptive (constants.SAMPLING)
    max_epsilon: float | None = None  # adaptive sampling's longest interval (None: 64 eps)
    units: dict = field(default_factory=dict)        # {"states": {...}, "controls": {...}}
    angles: tuple = ()           # the 2 pi-periodic states, by name
    target: tuple | None = None  # x* at t0 and the default parameters, when declared
    moving_target: bool = False  # whether x* depends on time (it may on the parameters)
    feedforward: bool = False    # whether the model has a feedforward
    workspace: bool = False      # whether the obstacles have a workspace
    obstacles: int = 0           # obstacle rows of the C (the workspace's edge first)
    positions: tuple = ()        # the states the obstacles measure, as indices
    moving_obstacles: bool = False

    @property
    def n(self) -> int:
        return len(self.states)

    @property
    def m(self) -> int:
        return len(self.controls)

    @property
    def rows(self) -> tuple:
        """The bound rows of the options: the controls, then the actuators."""
        return tuple(self.controls) + tuple(self.actuators)

    @property
    def angle_indices(self) -> tuple:
        return tuple(self.states.index(name) for name in self.angles)

    @property
    def has_target(self) -> bool:
        return self.target is not None

    def to_json(self) -> str:
        """The spec as strict JSON (floats exact: Python writes the shortest repr)."""
        return json.dumps(dataclasses.asdict(self), indent=1, allow_nan=False) + "\n"

    @classmethod
    def from_json(cls, text: str) -> ControllerSpec:
        data = json.loads(text)
        names = {f.name for f in dataclasses.fields(cls)}
        if set(data) != names:
            raise ValueError(f"a spec with fields {sorted(set(data) ^ names)} is not this "
                             "runtime's")
        return cls(**{key: _tuples(value) if isinstance(value, list) else value
                      for key, value in data.items()})

    @classmethod
    def load(cls, folder: Path) -> ControllerSpec:
        return cls.from_json((Path(folder) / SPEC_FILE).read_text(encoding="utf-8"))


def _tuples(value):
    """JSON's lists as tuples, nested."""
    return tuple(_tuples(item) for item in value) if isinstance(value, list) else value
