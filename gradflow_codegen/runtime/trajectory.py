"""What a simulation returns: :class:`Trajectory` and :class:`TrajectoryBatch`, and the
package's BASIS table."""

from __future__ import annotations

import html

import numpy as np


class BasisTable(dict):
    """The package's BASIS: a dict (fields, brackets, kappa) that notebooks show as a table."""

    def _repr_html_(self) -> str:
        rows = "".join(f"<tr><th>{html.escape(key)}</th><td>{html.escape(str(value))}</td></tr>"
                       for key, value in self.items())
        return f"<table>{rows}</table>"


class Trajectory:
    """A simulated solution: ``t`` (N,), ``x`` (N, n), ``u`` (N, m), in mode ``mode``.

    ``u[i]`` is the control applied at ``t[i]`` (the last row continues the last interval);
    in mode ``"gradient"`` there is no control system and ``u`` is NaN. ``t_samples`` (J + 1,)
    are the sampling instants used (the last one is where the run ends) and ``stretch`` (J,)
    each interval's factor c_j (all 1 without limits; under limits interval j lasts
    c_j eps_j and every control is divided by c_j: the local time scaling that keeps each
    ``|u_k|`` within its limit); :attr:`lengths` are the nominal intervals eps_j (all eps
    unless adaptive sampling chose longer ones). In pi_eps runs ``u_end`` (J, m) is the control at the end of
    each interval (just before the next sampling instant; None in other modes): the jump at
    t_(j+1) is ``u[(j + 1) * substeps] - u_end[j]``, see :meth:`jumps`.
    """

    #: The names of the columns (set by the package that made the trajectory).
    states: tuple = ()
    controls: tuple = ()

    def __init__(self, t, x, u, mode: str, t_samples=None, stretch=None, u_end=None,
                 epsilon=None, substeps=None):
        self.t, self.x, self.u, self.mode = t, x, u, mode
        self.t_samples, self.stretch, self.u_end = t_samples, stretch, u_end
        self.epsilon, self.substeps = epsilon, substeps

    @property
    def lengths(self) -> np.ndarray | None:
        """Each interval's nominal length eps_j, (J,) (or (B, J) padded with NaN for a
        batch): its duration divided by its stretch. None where there is no schedule."""
        if self.t_samples is None or self.stretch is None:
            return None
        return np.diff(self.t_samples, axis=-1) / self.stretch

    def jumps(self) -> np.ndarray:
        """The jump of every control at the sampling instants between intervals, t_1 ...
        t_(J-1): the control that starts interval j + 1 minus the one that ended interval j,
        an array (J - 1, m). Empty in continuous modes (their controls do not jump); NaN
        where the run did not keep every step."""
        if self.u is None:
            raise ValueError("jumps() needs the controls: run with controls=True")
        if self.u_end is None:
            return np.zeros((0, self.u.shape[-1]))
        intervals = len(self.u_end)
        if len(self.t) != intervals * self.substeps + 1:
            return np.full((max(intervals - 1, 0), self.u.shape[-1]), np.nan)
        starts = self.u[self.substeps:intervals * self.substeps:self.substeps]
        return starts - self.u_end[:intervals - 1]

    def __repr__(self) -> str:
        return (f"Trajectory(mode={self.mode!r}, N={len(self.t)}, "
                f"t=[{self.t[0]:g}, {self.t[-1]:g}], x_final={np.array2string(self.x[-1], precision=6)})")

    def _repr_html_(self) -> str:
        return f"<code>{html.escape(repr(self))}</code>"

    def columns(self) -> list[str]:
        """The column names of :meth:`to_numpy`: t, the states, u_<control>; when a state's
        name would repeat another column (a state named t, or u_v beside control v), every
        state is x_<name>."""
        states = list(self.states) or [f"x{k}" for k in range(self.x.shape[-1])]
        controls = [] if self.u is None else [
            f"u_{name}" for name in (list(self.controls) or [str(k) for k in range(self.u.shape[-1])])]
        if len({"t", *states, *controls}) < 1 + len(states) + len(controls):
            states = [f"x_{name}" for name in states]
        return ["t", *states, *controls]

    def to_numpy(self) -> np.ndarray:
        """One row per time: t, x, u (an array (N, 1 + n + m); without u when the run kept
        no controls)."""
        return np.column_stack([self.t, self.x] + ([] if self.u is None else [self.u]))

    def to_pandas(self):
        """A pandas DataFrame of :meth:`to_numpy` with :meth:`columns` (needs pandas)."""
        try:
            import pandas
        except ModuleNotFoundError:
            raise ModuleNotFoundError("to_pandas() needs pandas: pip install pandas (or "
                                      "'gradflow-codegen[studies]')") from None

        frame = pandas.DataFrame(self.to_numpy(), columns=self.columns())
        frame.attrs["mode"] = self.mode
        return frame

    def plot(self, ax=None):
        """The states against time on ``ax`` (a new figure's axes when None); returns ax."""
        if ax is None:
            try:
                import matplotlib.pyplot as plt
            except ModuleNotFoundError:
                raise ModuleNotFoundError("plot() needs matplotlib: pip install matplotlib (or "
                                          "'gradflow-codegen[plots]')") from None

            _, ax = plt.subplots(figsize=(7, 4))
        for k, name in enumerate(self.columns()[1:1 + self.x.shape[-1]]):
            ax.plot(self.t, self.x[:, k], linewidth=1.0, label=name)
        ax.set_xlabel("t")
        ax.set_title(f"{self.mode} run")
        ax.legend(fontsize=8, loc="best")
        ax.grid(alpha=0.3)
        return ax


class TrajectoryBatch(Trajectory):
    """Solutions from B initial states: ``t`` (N,), ``x`` (B, N, n), ``u`` (B, N, m) or None.

    Under limits in mode ``"pi"`` every member keeps its own clock: ``t`` is (B, N), members
    that needed fewer intervals are padded with NaN, and ``intervals`` (B,) says how many
    each ran. ``t_samples`` is (B, J + 1) and ``stretch`` (B, J), padded alike.

    Per member, whatever ``keep`` was: ``status`` (B,) its code (0 ok, see
    :data:`~.constants.STATUS`), ``failure_time`` (B,) when it failed (NaN for ok),
    ``max_abs_u`` (B, m) the largest ``|u_k|`` over every RK4 step (NaN in mode ``"gradient"``)
    and ``control_energy`` (B,) the integral of ``|u|^2`` (rectangle rule on the RK4 grid).
    """

    def __init__(self, t, x, u, mode: str, t_samples=None, stretch=None, intervals=None, *,
                 status=None, failure_time=None, max_abs_u=None, control_energy=None):
        super().__init__(t, x, u, mode, t_samples, stretch)
        self.intervals = intervals
        self.status = status
        self.failure_time = failure_time
        self.max_abs_u = max_abs_u
        self.control_energy = control_energy

    def __repr__(self) -> str:
        return (f"TrajectoryBatch(mode={self.mode!r}, B={self.x.shape[0]}, N={self.x.shape[1]}, "
                f"t=[{np.nanmin(self.t):g}, {np.nanmax(self.t):g}])")


