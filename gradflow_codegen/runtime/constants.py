"""The numbers that the generated C and the Python runtime share: one table.

Every number that both sides need is defined here once. The C headers are rendered from
:data:`C_CONSTANTS` (the code generator writes one ``#define`` per entry) and the compiled
library reports the values it was built with (``<name>_constants``), which a package
compares with its ``spec.json`` when it loads the library (and the suite with this table).
The runtime reads them from here.
"""

from __future__ import annotations

#: F counts as singular when a pivot of its LU factorisation (partial pivoting) is at most
#: this fraction of its largest entry (an estimate of 1 / condition number). The basis
#: choice, ``check``, the C loop and the C controller use this one number.
SINGULAR_TOL = 1e-12
#: How far before a sampling instant a call still samples, in units of eps: a controller
#: ticking at k * dt must not fall a tick late because k * dt is one ulp short. The loop
#: ends a limited run at the first sampling instant within the same margin of its end.
SAMPLE_TOLERANCE = 1e-9
#: The points (equally spaced over one interval, ends included) at which the controller
#: bounds a feedforward when it chooses the interval's stretch under limits.
FEEDFORWARD_POINTS = 33
#: The most threads one batch starts (the C loop's fixed table of workers).
MAX_THREADS = 256
#: The longest run in RK4 steps, and the most substeps per interval (the dither table
#: holds 2 substeps + 1 rows).
MAX_STEPS = 500_000_000
MAX_SUBSTEPS = 1_000_000
#: The most bytes of output (t, x, u of every kept row, every batch member) one call makes.
MAX_OUTPUT_BYTES = 4 * 2 ** 30
#: The smallest epsilon the controllers accept: below it the dithers' amplitudes
#: (eps^-1/2, eps^-2/3) and phases (t / eps) leave the range where a double keeps them
#: meaningful, and the controls come out NaN.
MIN_EPSILON = 1e-9
#: The smallest actuator limit U accepted: an interval's stretch c = bound / U must stay a
#: number (5e-324 gives c = inf and a clock of NaN).
MIN_LIMIT = 1e-12
#: Safe sampling: each interval is scaled down until the bound of how far it can carry the
#: position (the sampled step plus the dithers' excursion) is at most this share of the
#: clearance at its sampling instant (docs/method.md, obstacles).
SAFE_FRACTION = 0.5

#: The ramps tried when an interval is warped for smooth controls (docs/method.md, smooth
#: controls): the share of the interval over which s' rises from 0 to its plateau
#: 1 / (1 - ramp) (and falls back at the end). 0.5 is the sine warp s(r) = r -
#: sin(2 pi r) / (2 pi), the gentlest; without rate limits it is the one used. With rate
#: limits each interval takes the ramp that needs the smallest stretch (about 0.2 when the
#: dithers' rates dominate).
RAMPS = (0.5, 0.4, 0.3, 0.25, 0.2, 0.15, 0.1, 0.05)
#: How the sampling intervals are chosen (the options' ``sampling``, in C code order): every
#: interval eps long (the paper's), or, at each sampling instant, the nominal length among
#: eps 2^k (k = 0 .. up to max_epsilon) whose interval the model predicts to decrease log P
#: fastest per second (docs/method.md, adaptive sampling).
SAMPLING = ("fixed", "adaptive")
#: Adaptive sampling's doublings of eps when the options give no max_epsilon (0): the
#: longest nominal interval tried is 2^DEFAULT_DOUBLINGS eps; and the most doublings any
#: max_epsilon gets (the controller's fixed table of candidates).
DEFAULT_DOUBLINGS = 6
MAX_DOUBLINGS = 10
#: Tight bounds of the warped controls: each interval's controls are evaluated at this many
#: points per period of its fastest tone (and of its warp's ramp), and the interpolation
#: margin of that grid is added (docs/method.md, the whole budget).
BOUND_POINTS_PER_TURN = 12
#: A hold releases only after this many consecutive sampling instants beyond twice the
#: hold distance: one noisy measurement does not restart a manoeuvre.
HOLD_RELEASE_SAMPLES = 3
#: The options' ``smooth`` that warps the intervals when any rate limit is finite (the
#: default of a model that does not declare ``smooth``; 0 and 1 are off and on).
SMOOTH_AUTO = -1

#: The second dither waveform of a bracket entry of each degree, as (kind, ((harmonic,
#: coefficient), ...)) in W tau, W = 2 pi k / eps: sin(W tau) at degree 2, cos(2 W tau) at
#: degree 3, sin(3 W tau) - 3 sin(9 W tau) at degree 4 (the first is cos(W tau) at every
#: degree; docs/method.md). The symbolic law, the C controller and the screen read it here.
SECOND_WAVEFORMS = {2: ("sin", ((1, 1),)), 3: ("cos", ((2, 1),)), 4: ("sin", ((3, 1), (9, -3)))}
#: RK4 steps per period of the fastest dither tone: the default substeps give at least this
#: many, and a run with fewer than half as many is warned about.
STEPS_PER_TONE = 16
#: The substeps of a model that gives none: this, or STEPS_PER_TONE per period of the
#: fastest tone when that is more (:func:`default_substeps`).
DEFAULT_SUBSTEPS = 50


def fastest_tone(degrees, kappa) -> int:
    """The fastest dither tone of bracket entries of these degrees and frequency numbers, in
    periods per sampling interval (0 without brackets)."""
    return max((max(1, *(h for h, _ in SECOND_WAVEFORMS[d][1])) * k
                for d, k in zip(degrees, kappa)), default=0)


def bound_cells(tone: int) -> tuple[tuple[int, int], ...]:
    """The dense bounds' grid for a fastest tone (periods per interval), per ramp slot (no
    warp, then RAMPS): the cells of each ramp piece (of the whole interval without a warp)
    and of the plateau, each at most 1 / (BOUND_POINTS_PER_TURN (tone / (1 - ramp) + 1 /
    (2 ramp))) of the interval."""
    tone = max(1, tone)
    slots = [(BOUND_POINTS_PER_TURN * tone + 1, 0)]
    for ramp in RAMPS:
        per_unit = BOUND_POINTS_PER_TURN * (tone / (1 - ramp) + 1 / (2 * ramp))
        plateau = 1 - 2 * ramp
        slots.append((int(ramp * per_unit) + 1,
                      int(plateau * per_unit) + 1 if plateau > 1e-12 else 0))
    return tuple(slots)


def default_substeps(degrees, kappa) -> int:
    """The RK4 steps per interval of a model that does not give ``simulation.substeps``
    (at most MAX_SUBSTEPS)."""
    return min(MAX_SUBSTEPS, max(DEFAULT_SUBSTEPS, STEPS_PER_TONE * fastest_tone(degrees, kappa)))


#: The classical solution's error control: Dormand-Prince 5(4) sub-steps within each grid
#: step, accepted when the error estimate is at most ATOL + RTOL |y| (every component), or
#: when a sub-step is down to SMALLEST_SUBSTEP of the grid step. The next sub-step is the
#: last one times STEP_SAFETY error^(-1/5), clamped to [STEP_SHRINK, STEP_GROWTH].
CLASSICAL_RTOL = 1e-11
CLASSICAL_ATOL = 1e-13
SMALLEST_SUBSTEP = 1e-9
STEP_SAFETY = 0.9
STEP_SHRINK = 0.2
STEP_GROWTH = 5.0
#: The Dormand-Prince 5(4) tableau: nodes, stage weights (row i: stage i + 1), the 5th-order
#: weights and the error weights (5th minus 4th order).
DP_C = (0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0)
DP_A = ((0.2,),
        (3.0 / 40.0, 9.0 / 40.0),
        (44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0),
        (19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0),
        (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0))
DP_B = (35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0)
DP_E = (71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
        22.0 / 525.0, -1.0 / 40.0)

#: The status codes of the C functions, in code order: (C name, short name, message).
STATUS_CODES = (
    ("OK", "ok", "ok"),
    ("SINGULAR", "singular", "F is singular or ill-conditioned"),
    ("NONFINITE", "nonfinite", "a value became NaN or Inf"),
    ("NOMEM", "nomem", "out of memory"),
    ("BADARG", "badarg", "bad argument"),
    ("COLLISION", "collision", "entered an obstacle"),
)
OK, SINGULAR, NONFINITE, NOMEM, BADARG, COLLISION = range(len(STATUS_CODES))
#: code -> what went wrong, for messages.
STATUS = {code: message for code, (_, _, message) in enumerate(STATUS_CODES)}
#: code -> one word, for tables (a study's ``status`` column).
STATUS_NAMES = {code: short for code, (_, short, _) in enumerate(STATUS_CODES)}

#: The settings the C controller checks (``<name>_check_settings``), in its code order: what
#: a refused setting is, by name and description. Python names the argument from this.
SETTING_FIELDS = (
    ("none", "every setting is good"),
    ("epsilon", "eps not finite or below GRADFLOW_MIN_EPSILON"),
    ("gamma", "gamma not finite and positive"),
    ("t0", "t0 not finite"),
    ("parameters", "a parameter not finite"),
    ("limits", "a limit NaN or below GRADFLOW_MIN_LIMIT (INFINITY: none)"),
    ("rate_limits", "a rate limit NaN or below GRADFLOW_MIN_LIMIT (INFINITY: none)"),
    ("hold", "hold not finite and >= 0"),
    ("smooth", "smooth not 0, 1 or GRADFLOW_SMOOTH_AUTO (-1)"),
    ("sampling", "sampling not fixed (0) or adaptive (1), or max_epsilon not 0 (the "
                 "default) or a finite number >= eps"),
)

#: The kinds of run, in the C loop's mode order.
MODES = ("pi", "classical", "gradient")
#: Batch members the lane kernel steps together (8 doubles fill one AVX-512 register), and
#: what steps a batch's pi_eps members, in the C's GRADFLOW_LANES_* order: one at a time,
#: libm lane by lane, glibc's AVX2 or AVX-512 vector functions (runtime/c/gradflow_lanes.c).
LANES = 8
LANE_KINDS = ("none", "libm", "avx2", "avx512")
#: What ``keep=`` accepts, in the C loop's KEEP order: every RK4 step, the sampling
#: instants t_j only, or the final state.
KEEP = ("all", "samples", "final")


def _c_constants() -> tuple[tuple[str, float], ...]:
    scalars = [
        ("GRADFLOW_SINGULAR_TOL", SINGULAR_TOL),
        ("GRADFLOW_SAMPLE_TOLERANCE", SAMPLE_TOLERANCE),
        ("GRADFLOW_FEEDFORWARD_POINTS", FEEDFORWARD_POINTS),
        ("GRADFLOW_MAX_THREADS", MAX_THREADS),
        ("GRADFLOW_SAFE_FRACTION", SAFE_FRACTION),
        ("GRADFLOW_CLASSICAL_RTOL", CLASSICAL_RTOL),
        ("GRADFLOW_CLASSICAL_ATOL", CLASSICAL_ATOL),
        ("GRADFLOW_SMALLEST_SUBSTEP", SMALLEST_SUBSTEP),
        ("GRADFLOW_STEP_SAFETY", STEP_SAFETY),
        ("GRADFLOW_STEP_SHRINK", STEP_SHRINK),
        ("GRADFLOW_STEP_GROWTH", STEP_GROWTH),
        ("GRADFLOW_MIN_EPSILON", MIN_EPSILON),
        ("GRADFLOW_MIN_LIMIT", MIN_LIMIT),
        ("GRADFLOW_MAX_SUBSTEPS", MAX_SUBSTEPS),
        ("GRADFLOW_SMOOTH_AUTO", SMOOTH_AUTO),
        ("GRADFLOW_DEFAULT_DOUBLINGS", DEFAULT_DOUBLINGS),
        ("GRADFLOW_MAX_DOUBLINGS", MAX_DOUBLINGS),
        ("GRADFLOW_BOUND_POINTS_PER_TURN", BOUND_POINTS_PER_TURN),
        ("GRADFLOW_HOLD_RELEASE_SAMPLES", HOLD_RELEASE_SAMPLES),
    ]
    scalars += [(f"GRADFLOW_STATUS_{name}", code)
                for code, (name, _, _) in enumerate(STATUS_CODES)]
    scalars += [(f"GRADFLOW_FIELD_{name.upper()}", code)
                for code, (name, _) in enumerate(SETTING_FIELDS)]
    scalars += [(f"GRADFLOW_MODE_{mode.upper()}", code) for code, mode in enumerate(MODES)]
    scalars += [(f"GRADFLOW_KEEP_{keep.upper()}", code) for code, keep in enumerate(KEEP)]
    scalars += [(f"GRADFLOW_SAMPLING_{mode.upper()}", code) for code, mode in enumerate(SAMPLING)]
    scalars += [("GRADFLOW_LANES", LANES)]
    scalars += [(f"GRADFLOW_LANES_{kind.upper()}", code) for code, kind in enumerate(LANE_KINDS)]
    return tuple(scalars)


#: The scalars the C headers define, in the order ``<name>_constants`` reports them
#: (followed by the tableau: DP_C, DP_A row by row, DP_B, DP_E, then RAMPS; see
#: :func:`c_table`).
C_CONSTANTS = _c_constants()


def c_table() -> tuple[float, ...]:
    """Every shared number in the order the compiled library reports them."""
    tableau = [*DP_C, *(value for row in DP_A for value in row), *DP_B, *DP_E]
    return tuple(float(value) for _, value in C_CONSTANTS) + tuple(tableau) + RAMPS
