"""Degree 4 and the frequency screen (docs/method.md, degree 4): the car with a trailer and
the 5-state chained form, the screen's exact integrals and verdicts, and what the dynamics
say about them."""

from __future__ import annotations

import math
from fractions import Fraction
from unittest import mock

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp
from sympy.polys.domains import QQ_I

import gradflow_codegen.derivation.basis as basis_module
from gradflow_codegen.derivation import screen as screen_module
from gradflow_codegen.derivation.frequencies import default_frequencies, resonance
from gradflow_codegen.frontend.basis_entries import Bracket
from gradflow_codegen.derivation.screen import Integrals, Letter, letters, screen

from .conftest import ROOT, assert_close, slope
from .documented import assert_documented

MODELS = ROOT / "models"
TRAILER, CHAINED = MODELS / "car_trailer_park.yaml", MODELS / "chained_form_5.yaml"
PAIR, CUBE, QUAD = Bracket((0, 1)), Bracket((0, 0, 1)), Bracket((0, 0, 0, 1))


def orders(errors) -> list[float]:
    return [math.log2(errors[i] / errors[i + 1]) for i in range(len(errors) - 1)]


def value(polynomial: dict) -> float:
    """A screen value (a polynomial in 2 pi) as a number."""
    total = sum(complex(float(c.x), float(c.y)) * (2 * math.pi) ** p
                for p, c in polynomial.items())
    assert abs(total.imag) < 1e-12 * max(1.0, abs(total))
    return total.real


# -- the screen --------------------------------------------------------------------------

def test_the_iterated_integral_behind_the_degree_4_law_is_exact():
    """(cos, cos, cos, sin 3) over one period of W tau is exactly -pi/24 (DESIGN 1f)."""
    cos = letters([PAIR], [1])[0]
    sin3 = Letter(1, 1, 1, Fraction(1, 4), ((3, QQ_I(0, -1) / 2), (-3, QQ_I(0, 1) / 2)))
    integrals = Integrals([cos, sin3])
    assert integrals.value((0, 0, 0, 1)) == {1: QQ_I(-1, 0) / 48}  # -(2 pi) / 48 = -pi/24


@pytest.mark.parametrize("entry, k", [(PAIR, 3), (CUBE, 3), (QUAD, 5)], ids=["2", "3", "4"])
def test_the_laws_constants_give_eps_a_along_their_bracket(entry, k):
    """The log-signature of one interval along an entry's own bracket, times the law's
    amplitudes, is exactly eps a: the constants 4 pi k, 32 pi^2 k^2 and 384 pi^3 k^3."""
    eps, a = 0.1, 0.7
    degree = {PAIR: 2, CUBE: 3, QUAD: 4}[entry]
    coefficient = value(Integrals(letters([entry], [k])).logarithm((0,) * (degree - 1) + (1,)))
    constant = {2: 4 * math.pi * k, 3: 32 * math.pi**2 * k**2, 4: 384 * math.pi**3 * k**3}[degree]
    amplitude = (constant * a) ** (1 / degree) * eps ** (1 / degree - 1)
    second = amplitude if degree == 2 else -amplitude  # u_j -= sign(a) c ... at degrees 3, 4
    displacement = coefficient * amplitude ** (degree - 1) * second * (eps / (2 * math.pi)) ** degree
    assert displacement == pytest.approx(a * eps, rel=1e-12)


def test_the_screen_finds_the_design_verdicts():
    assert screen([PAIR, CUBE, QUAD], [1, 12, 5]) is None
    assert screen([PAIR, CUBE], [1, 3]) is None
    clash = screen([PAIR, CUBE], [1, 2])  # kappa + kappa = k3
    assert clash.size == Fraction(4, 3) and sorted(letter.entry for letter in clash.letters) \
        == [0, 0, 1]
    assert screen([PAIR, CUBE, QUAD], [1, 2, 3]).size == Fraction(13, 12)
    assert screen([PAIR, CUBE, QUAD], [1, 3, 2]).size == Fraction(5, 4)


def test_the_defaults_are_the_slowest_resonance_free_family():
    assert default_frequencies([PAIR, CUBE, QUAD]) == (1, 16, 3)   # fastest tone 32 (< 45)
    assert default_frequencies([PAIR, QUAD]) == (1, 3)
    assert default_frequencies([Bracket((1, 0)), Bracket((1, 1, 0)),
                                Bracket((1, 1, 1, 0))]) == (1, 16, 3)  # relabelled
    assert resonance([PAIR, CUBE, QUAD], default_frequencies([PAIR, CUBE, QUAD])) is None


def test_without_the_9w_tone_the_dithers_integral_has_a_mean():
    """The 9 W tone makes the mean of the degree-4 dither's integral zero; without it the
    screen reports the eps^(5/4) term (order 1/4)."""
    waveforms = {**screen_module.SECOND_WAVEFORMS, 4: ("sin", ((3, 1),))}
    with mock.patch.object(screen_module, "SECOND_WAVEFORMS", waveforms):
        clash = screen([QUAD], [5], cached=False)
    assert clash is not None and clash.mean and clash.size == Fraction(5, 4)
    assert screen([QUAD], [5], cached=False) is None


# -- the models ---------------------------------------------------------------------------

@pytest.mark.parametrize("path", [CHAINED, TRAILER], ids=["chained", "trailer"])
def test_the_models_choose_degree_4_and_resolve_the_fastest_tone(path, generated):
    package = generated(path)
    assert package.BASIS["brackets"][2][1][1] == [package.CONTROLS[0], package.CONTROLS[1]]
    assert package.BASIS["kappa"] == [1, 16, 3]
    assert package.SIMULATION["substeps"] == 16 * 32  # 16 RK4 steps per period of 32 w


@pytest.mark.parametrize("path", [CHAINED, TRAILER], ids=["chained", "trailer"])
def test_one_interval_moves_eps_F_a_up_to_eps_to_the_five_fourths(path, generated, rng):
    """x(t_j + eps) - x(t_j) - eps F a for random states and a (DOP853): slope >= 1.3."""
    package = generated(path)
    epsilons = [0.2, 0.1, 0.05]
    for _ in range(2):
        x0, a = rng.uniform(-0.4, 0.4, 5), rng.uniform(-1, 1, 5)
        errors = []
        for eps in epsilons:
            def rhs(t, x):
                return package.vector_fields(x, t) @ package.control_law(a, t, 0.0, eps)
            end = solve_ivp(rhs, (0, eps), x0, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]
            errors.append(np.linalg.norm(end - x0 - eps * package.F(x0) @ a))
        assert slope(epsilons, errors) >= 1.3, errors


def flow_errors(package, epsilons, t_final=4.0, t0=0.0):
    """Max distance at the sampling instants between pi_eps and the gradient flow."""
    x0 = np.asarray(package.SIMULATION["x0"], dtype=float)
    errors = []
    for eps in epsilons:
        sampled = package.simulate(x0, t0=t0, t_final=t0 + t_final, epsilon=eps, keep="samples")
        flow = package.simulate(x0, t0=t0, t_final=t0 + t_final, epsilon=eps, keep="samples",
                                mode="gradient", substeps=50)
        errors.append(float(np.max(np.linalg.norm(sampled.x - flow.x, axis=1))))
    return errors


@pytest.mark.parametrize("path", [CHAINED, TRAILER], ids=["chained", "trailer"])
def test_pi_eps_approaches_the_gradient_flow_at_order_one_half(path, generated):
    package = generated(path)
    errors = flow_errors(package, [0.2, 0.1, 0.05, 0.025])
    assert min(orders(errors)) >= 0.5, errors
    name = "chained5" if path == CHAINED else "trailer"
    for k, error in enumerate(errors, 1):
        assert_documented(f"{name}.error{k}", error, relative=0.03)  # docs/method.md
    for k, order in enumerate(orders(errors), 1):
        assert_documented(f"gallery.{name}.order{k}", order, absolute=0.006)
    # a schedule that does not start at a multiple of eps: the same (phase 0 at every t_j)
    assert_close(flow_errors(package, [0.1], t0=0.137), errors[1:2], 1e-9, "shifted t0")


@pytest.mark.parametrize("path, by", [(CHAINED, 10.0), (TRAILER, 4.0)], ids=["chained", "trailer"])
def test_the_state_settles_within_1e_3_of_the_target(path, by, generated):
    package = generated(path)
    run = package.simulate(t_final=by, keep="samples")
    distance = np.linalg.norm(run.x[-1] - np.asarray(package.TARGET))
    assert distance < 1e-3
    if path == TRAILER:
        assert_documented("gallery.trailer.settled", distance, absolute=0.5e-5)
        return
    final = package.simulate(keep="samples")  # the gallery's horizon, t = 12
    assert_documented("gallery.chained5.final", np.linalg.norm(final.x[-1]), absolute=0.5e-6)
    classical = package.simulate(mode="classical", keep="final")  # degree 4: no approximation
    assert_documented("gallery.chained5.classical", np.linalg.norm(classical.x[-1]),
                      relative=0.04)


def test_the_loop_runs_the_symbolic_degree_4_law_and_the_controller_matches_it(generated):
    package = generated(TRAILER)
    substeps, t0 = 512, 0.137
    run = package.simulate(t0=t0, t_final=t0 + 0.3, substeps=substeps, limits={})
    for j, t_j in enumerate(run.t_samples[:-1]):
        rows = slice(j * substeps, (j + 1) * substeps)
        a = package.coefficients(run.x[j * substeps], t_j)
        law = package.control_law(np.tile(a, (substeps, 1)), run.t[rows], np.full(substeps, t_j))
        assert_close(run.u[rows], law, 1e-10, f"controls of interval {j}")
    limits = {"drive": 40.0, "steer": 60.0}
    limited = package.simulate(t0=t0, t_final=t0 + 0.5, substeps=substeps, limits=limits)
    controller = package.SampledController(limits=limits, t0=t0)
    assert limited.stretch.max() > 1
    peak = np.max(np.abs(limited.u), axis=0)
    assert np.all(peak <= np.array([40.0, 60.0]) * (1 + 1e-9)) and np.any(peak > 20.0), peak
    for t, x, u in list(zip(limited.t, limited.x, limited.u))[:-1:7]:
        assert_close(controller(x, t), u, 1e-9, f"controller at t = {t}")


# -- the screen decides convergence --------------------------------------------------------

def unscreened(generated, tmp_path, data: dict, name: str):
    """A package generated from ``data`` with the screen switched off (to run a family it
    refuses)."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({**data, "name": name}, sort_keys=False))
    with mock.patch.object(basis_module, "resonance", lambda *args: None):
        return generated(path)


def test_a_refused_degree_4_family_does_not_converge(generated, tmp_path):
    data = yaml.safe_load(CHAINED.read_text())
    data["basis"] = {"fields": ["f1", "f2"], "kappa": [1, 2, 3],
                     "brackets": [["f1", "f2"], ["f1", ["f1", "f2"]], ["f1", ["f1", ["f1", "f2"]]]]}
    data["simulation"]["substeps"] = 512
    errors = flow_errors(unscreened(generated, tmp_path, data, "chained_123"), [0.1, 0.05, 0.025])
    assert max(orders(errors)) < 0.3 and errors[-1] > 0.2, errors  # eps^(13/12): order 1/12


GENERIC = {"states": ["x1", "x2", "x3", "x4"], "parameters": {"c": 3},
           "vector_fields": {"f1": [1, 0, 0, 0], "f2": [0, 1, "x1", "x1**2/2 + c*x1*x2"]},
           "potential": "(x1**2 + x2**2 + x3**2 + x4**2) / 2", "target": [0, 0, 0, 0],
           "controller": {"gamma": 1.0, "epsilon": 0.1},
           "simulation": {"x0": [0.5, -0.5, 0.3, 0.4], "t0": 0, "t_final": 4, "substeps": 200}}


def test_a_generic_degree_3_system_converges_with_the_new_default_and_not_with_1_2(
        generated, tmp_path):
    """[[f1, f2], f2] = -c e4 is not zero here: (1, 2) excites it at eps^(4/3) (order 1/3)."""
    basis = {"fields": ["f1", "f2"], "brackets": [["f1", "f2"], ["f1", ["f1", "f2"]]]}
    epsilons = [0.2, 0.1, 0.05, 0.025]
    default = unscreened(generated, tmp_path, {**GENERIC, "basis": basis}, "generic_13")
    assert default.BASIS["kappa"] == [1, 3]
    good = flow_errors(default, epsilons)
    resonant = flow_errors(unscreened(generated, tmp_path,
                                      {**GENERIC, "basis": {**basis, "kappa": [1, 2]}},
                                      "generic_12"), epsilons)
    assert min(orders(good)) >= 0.5, good
    assert orders(resonant)[-1] < 0.45 and resonant[-1] > 2 * good[-1], (resonant, good)
    assert_documented("resonant.order", orders(resonant)[-1], absolute=0.006)  # docs/method.md
    assert_documented("resonant.ratio", resonant[-1] / good[-1], relative=0.03)


def test_check_shows_the_screen_and_the_steps_the_fastest_tone_needs(tmp_path, capsys):
    from gradflow_codegen.cli import main

    data = yaml.safe_load(TRAILER.read_text())
    data["simulation"]["substeps"] = 200
    path = tmp_path / "trailer.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert main(["check", str(path), "-o", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "frequency screen: kappa = [1, 16, 3] passes" in out
    assert ("the fastest tone makes 32 periods per interval; RK4 needs about 16 steps per "
            "period, substeps >= 512: the model gives 200 (too few") in out


@pytest.mark.parametrize("plot, field, message", [
    ({"position": ["x", "y"], "trailers": [{"heading": "theta1", "hitch": 1}]},
     "plot.trailers", "give plot.heading"),
    ({"position": ["x", "y"], "heading": "theta0", "trailers": [{"heading": "theta1",
                                                                 "hitch": -1}]},
     "plot.trailers[0].hitch", "positive"),
    ({"position": ["x", "y"], "heading": "theta0", "trailers": [{"heading": "beta"}]},
     "plot.trailers[0]", "hitch"),
])
def test_bad_trailer_drawings_are_refused_naming_the_field(plot, field, message, tmp_path):
    from gradflow_codegen.errors import ModelError
    from gradflow_codegen.frontend.model import load_model

    data = {**yaml.safe_load(TRAILER.read_text()), "plot": plot}
    path = tmp_path / "trailer.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ModelError) as error:
        load_model(str(path))
    assert f": {field}:" in str(error.value) and message in str(error.value), str(error.value)


def test_safe_sampling_bounds_the_degree_4_dithers_reach(generated, tmp_path):
    """A disk above the parking spot that the potential ignores: every interval's reach,
    the degree-4 dithers' lambda^(1/4) swing included, is kept within half the clearance,
    so the intervals are scaled down (the run is slower than without the disk) and the path
    keeps off it."""
    data = yaml.safe_load(TRAILER.read_text())
    data["obstacles"] = {"coordinates": ["x", "y"],
                         "disks": [{"center": [0, 1.5], "radius": 0.5}]}
    path = tmp_path / "trailer_disk.yaml"
    path.write_text(yaml.safe_dump({**data, "name": "trailer_disk"}, sort_keys=False))
    package = generated(path)
    run = package.simulate(t_final=20)
    free = generated(TRAILER).simulate(t_final=20)
    clearance = np.hypot(run.x[:, 0], run.x[:, 1] - 1.5) - 0.5
    target = np.asarray(package.TARGET)
    assert clearance.min() > 0.25 and np.linalg.norm(run.x[-1] - target) < 0.02
    assert np.linalg.norm(run.x[-1] - target) > 1e3 * np.linalg.norm(free.x[-1] - target)


@pytest.mark.parametrize("smooth", [False, True])
def test_degree_4_under_limits_rate_limits_and_smoothing(generated, smooth):
    """The stretch and the warp bound the degree-4 waveform's peak (4) and rate (30 W): the
    limits hold at every RK4 step and the sampled path is the unlimited one."""
    package = generated(TRAILER)
    substeps, limits, rates = 1024, {"drive": 60.0, "steer": 90.0}, {"drive": 6e3, "steer": 1.2e4}
    run = package.simulate(t_final=6, substeps=substeps, limits=limits, rate_limits=rates,
                           smooth=smooth)
    free = package.simulate(t_final=6, substeps=substeps, limits={})
    assert np.all(np.abs(run.u) <= np.array([60.0, 90.0]) * (1 + 1e-9))
    steps = np.abs(np.diff(run.u, axis=0)) / np.diff(run.t)[:, None]
    inside = steps if smooth else steps[(np.arange(1, len(run.t)) % substeps) != 0]
    assert np.all(inside <= np.array([6e3, 1.2e4]) * (1 + 1e-2))
    intervals = len(run.stretch)
    assert run.stretch.max() > 3
    # the warp runs the nominal clock up to 1 / (1 - ramp) times faster in the middle of the
    # interval: fewer RK4 steps per period of the fastest tone, the RK4 error grows
    assert_close(run.x[::substeps][:intervals + 1], free.x[::substeps][:intervals + 1],
                 1e-4 if smooth else 1e-9, "sampled path")
    if smooth:
        assert np.all(run.u[::substeps] == 0)


def test_a_default_search_that_finds_nothing_stops_and_says_so(tmp_path, capsys,
                                                               monkeypatch):
    """Four degree-4 entries on a ring of four inputs: no family among the first
    MAX_DEFAULT_CANDIDATES passes; the search stops there (exit 2 naming basis.brackets)
    instead of running out of the derivation budget. The budget is wall-clock by design, so
    the test gives it room (a loaded machine must not fail it) and bounds the CPU time. (The
    search runs to 100 families here: the whole 400 take about 14 s of CPU, a fixed multiple
    of these.)"""
    import resource

    from gradflow_codegen.cli import main
    from gradflow_codegen.derivation import basis, frequencies

    monkeypatch.setattr(frequencies, "MAX_DEFAULT_CANDIDATES", 100)
    monkeypatch.setattr(basis, "MAX_DEFAULT_CANDIDATES", 100)
    frequencies._default_frequencies.cache_clear()
    monkeypatch.setenv("GRADFLOW_DERIVE_SECONDS", "1200")
    before = resource.getrusage(resource.RUSAGE_SELF).ru_utime
    assert main([str(ROOT / "tests" / "models" / "many_quads.yaml"), "-o",
                 str(tmp_path / "out")]) == 2
    assert resource.getrusage(resource.RUSAGE_SELF).ru_utime - before < 15  # 100 of 400
    frequencies._default_frequencies.cache_clear()
    err = capsys.readouterr().err
    assert "basis.brackets: none of the first 100 frequency families" in err and "give kappa" in err
    assert not (tmp_path / "out").exists()


def test_the_default_search_order_is_generated_not_sorted_from_the_whole_product():
    """search_order gives the candidates the full sort of every choice would (fastest tone,
    then sum, then the numbers), and four degree-3 entries (10^8 choices) cost kilobytes."""
    import itertools
    import tracemalloc

    from gradflow_codegen.derivation.frequencies import (MAX_DEFAULT_CANDIDATES,
                                                         MAX_DEFAULT_TONE, search_order)

    def by_sorting(factors):
        ranges = [range(1, MAX_DEFAULT_TONE // f + 1) for f in factors]
        return sorted(itertools.product(*ranges), key=lambda ks: (
            max(f * k for f, k in zip(factors, ks)), sum(ks), ks))[:MAX_DEFAULT_CANDIDATES]

    for factors in ([2], [9], [2, 2], [2, 9], [9, 2], [9, 9], [2, 2, 2], [9, 2, 9]):
        assert search_order(factors) == by_sorting(factors), factors
    tracemalloc.start()
    try:
        assert len(search_order([2, 2, 2, 2])) == MAX_DEFAULT_CANDIDATES
        assert len(search_order([9] * 6)) == MAX_DEFAULT_CANDIDATES
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 2 ** 20, peak
