"""What the actuator sees (issue 30, section 2): the fraction of the time u is at its limit, the RMS of its
steps and its reversals per second, each over the window and the tail, declared once
(:data:`adaptcomp.kernel.metrics.METRICS`) and the same in a run and in a sweep, on both backends."""

import math
import warnings

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import encoder_runs, encoder_text
from adaptcomp.files.scenario import loads
from adaptcomp.kernel import cbackend
from adaptcomp.kernel.accumulators import SATURATED, FractionAtLeast, ReversalRate, StepRMS
from adaptcomp.kernel.metrics import OPTIONS, metric_names

NEW = ["saturated_fraction_window", "saturated_fraction_tail", "rms_du_window", "rms_du_tail",
       "chatter_rate_window", "chatter_rate_tail"]  # fmt: skip


# -- each new accumulator on a hand-computed u, both ways ------------------------------------------------


def on_the_fly(acc, t, s, opts):
    """An accumulator's kernel lines run as plain Python over (t, s), one sample at a time, as the batch does:
    its slots NaN until its start lines set them, at an offset of 8 among other accumulators' slots, which it
    must leave alone."""
    k = 8  # more than any slot index an accumulator writes past its own: k - j must not wrap round
    raw = [math.nan] * (acc.slots + 2 * k)
    env = {"math": math, "raw": raw, "opts": [opts[k] for k in OPTIONS]}
    for i in range(t.size):
        ti = float(t[i])
        env.update(s=float(s[i]), t=ti, h=float(t[i] - t[i - 1]) if i else 0.0, late=ti >= opts["after"] - 1e-12,
                   inwin=opts["window_start"] - 1e-12 <= ti <= opts["window_end"] + 1e-12,
                   intail=ti >= opts["tail_start"] - 1e-12)  # fmt: skip
        exec("\n".join(acc.start_code(k) if i == 0 else acc.step_code(k)) or "pass", env)
    assert all(math.isnan(v) for v in raw[:k] + raw[k + acc.slots :]), raw  # the other accumulators' slots
    return float(acc.finish(np.array([raw[k : k + acc.slots]]), opts)[0])


# u over t = 0..6 s; its steps are +4, -4, +4, 0, -4, 0: the step of 0 at t = 4 neither reverses nor forgets
# that the last nonzero step rose, so the fall at t = 5 is a reversal.  The window [1, 5] holds the samples
# t = 1..5 and the steps t = 2..5 (-4, 4, 0, -4: three reversals over 4 s); the tail t >= 3 holds the
# steps t = 4..6 (0, -4, 0: one reversal, against the rise at t = 3 before the tail, over 3 s).
U = np.array([1.0, 5.0, 1.0, 5.0, 5.0, 1.0, 1.0])
T7 = np.arange(7.0)
OPTS = {**{k: o.default for k, o in OPTIONS.items()}, "after": 1.0, "window_start": 1.0, "window_end": 5.0,
        "tail_start": 3.0}  # fmt: skip
HAND = [  # accumulator, signal, the exact value
    (FractionAtLeast(where="window"), np.abs(U) / 5.0, 3 / 5),  # |u| = u_max at t = 1, 3, 4 of t = 1..5
    (FractionAtLeast(where="tail"), np.abs(U) / 5.0, 2 / 4),  # at t = 3, 4 of t = 3..6
    (FractionAtLeast(where="window"), np.full(7, SATURATED * (1 - 1e-12)), 0.0),  # just below the level
    (StepRMS(where="window"), U, math.sqrt((16 + 16 + 0 + 16) / 4)),
    (StepRMS(where="tail"), U, math.sqrt((0 + 16 + 0) / 3)),
    (ReversalRate(where="window"), U, 3 / 4),
    (ReversalRate(where="tail"), U, 1 / 3),
    (ReversalRate(where="window"), np.array([0.0, 1.0, 2.0, 2.0, 3.0, 4.0, 5.0]), 0.0),  # a ramp with a pause
]


@pytest.mark.parametrize("acc, s, expected", HAND, ids=[f"{type(c[0]).__name__}-{i}" for i, c in enumerate(HAND)])
def test_each_new_accumulator_on_a_hand_computed_u_both_ways(acc, s, expected):
    for value in (acc.series(T7, s, OPTS), on_the_fly(acc, T7, s, OPTS)):
        assert value == expected, (value, expected)


def test_a_range_with_one_sample_has_no_steps_and_its_step_metrics_are_nan():
    one = {**OPTS, "window_start": 2.0, "window_end": 2.0}
    for acc in (StepRMS(), ReversalRate()):
        assert math.isnan(acc.series(T7, U, one)) and math.isnan(on_the_fly(acc, T7, U, one))
    assert FractionAtLeast().series(T7, np.abs(U) / 5.0, one) == 0.0  # u = 1 at t = 2: defined, not at its limit
    with pytest.raises(ValueError, match="where must be one of"):
        StepRMS(where="after")


def test_an_empty_range_is_nan_and_the_shortest_ranges_are_numbers_both_ways():
    empty = {**OPTS, "window_start": 10.0, "window_end": 11.0}  # no sample of t = 0..6 in it
    for acc, s in ((FractionAtLeast(), np.abs(U) / 5.0), (StepRMS(), U), (ReversalRate(), U)):
        for value in (acc.series(T7, s, empty), on_the_fly(acc, T7, s, empty)):
            assert isinstance(value, float) and math.isnan(value), (acc, value)
    one = {**OPTS, "window_start": 1.0, "window_end": 1.0}  # t = 1 alone, where u = 5 = u_max
    acc = FractionAtLeast()
    assert acc.series(T7, np.abs(U) / 5.0, one) == on_the_fly(acc, T7, np.abs(U) / 5.0, one) == 1.0
    two = {**OPTS, "window_start": 1.0, "window_end": 2.0}  # t = 1, 2: one step, -4, against the rise before it
    for acc, expected in ((StepRMS(), 4.0), (ReversalRate(), 1.0)):
        assert acc.series(T7, U, two) == on_the_fly(acc, T7, U, two) == expected, acc


def synthetic(u, u_max=None, **info):
    n = u.size
    e = np.zeros((n, 2))
    return ac.Result(time=np.arange(n, dtype=float), x=e, z=np.zeros((n, 0)), xd=e, e=e, s=np.zeros(n),
                     phi=np.ones((n, 1)), theta_hat=np.ones((n, 1)), u=u, V=None, theta=np.array([1.0]),
                     u_max=u_max, info=info)  # fmt: skip


def test_a_result_measures_u_against_its_u_max_and_a_decimated_one_has_no_steps(tmp_path):
    opts = {"after": 1.0, "window_end": 5.0, "tail_start": 3.0}
    m = synthetic(U, u_max=5.0).metrics(**opts)
    assert (m["saturated_fraction_window"], m["saturated_fraction_tail"]) == (0.6, 0.5)
    assert (m["rms_du_window"], m["chatter_rate_window"], m["chatter_rate_tail"]) == (math.sqrt(12.0), 0.75, 1 / 3)
    assert synthetic(U).metrics(**opts)["saturated_fraction_window"] == 0.0  # no u_max: never saturated
    # every 2nd sample recorded: its differences are not the run's steps, so the step metrics are NaN
    d = synthetic(U, u_max=5.0, record_every=2).metrics(**opts)
    assert math.isnan(d["rms_du_window"]) and math.isnan(d["chatter_rate_tail"]) and d["saturated_fraction_tail"] == 0.5
    path = synthetic(U, u_max=5.0).save(tmp_path / "r.npz")
    assert ac.Result.load(path).u_max == 5.0 and ac.Result.load(path).metrics(**opts)["saturated_fraction_tail"] == 0.5


# -- the encoder loop of the issue: a bang-bang loop, measured and rated ----------------------------------


@pytest.fixture(scope="module")
def encoder():
    return encoder_runs()


def test_the_4096_count_encoder_loop_is_at_its_limit_half_the_time_and_chatters(encoder):
    sc, results = encoder
    m = {label: res.metrics(**sc.metrics) for label, res in results.items()}
    for label in m:
        assert m[label]["max_abs_u_window"] == 5.0  # what the table showed: every row at the limit
    # window [1.5, 4] s, 2501 samples: the adaptive laws at their limit about half of the time
    assert m["Huang"]["saturated_fraction_window"] == pytest.approx(0.517, abs=0.01)
    assert m["proposed"]["saturated_fraction_window"] == pytest.approx(0.594, abs=0.01)
    assert m["uncompensated"]["saturated_fraction_window"] == pytest.approx(0.026, abs=0.005)
    for label, rms, rate in (("Huang", 7.53, 752), ("proposed", 8.02, 768), ("uncompensated", 4.61, 592)):
        assert m[label]["rms_du_window"] == pytest.approx(rms, rel=0.01), label  # u jumps by ~u_max per sample
        assert m[label]["chatter_rate_window"] == pytest.approx(rate, rel=0.01), label  # of at most 1000 /s


@pytest.mark.parametrize("backend", ["c", "numba"])
def test_a_sweep_gives_the_new_metrics_of_simulate_on_both_backends(backend, monkeypatch):
    if backend == "c" and cbackend.compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("ADAPTCOMP_BACKEND", backend)
    sc = loads(encoder_text(t_end=2.0))
    laws = None if backend == "c" else ["Huang"]  # numba compiles for seconds a law: one law there
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ac.SaturationWarning)
        df = ac.sweep(sc, {"sensors.seed": [0]}, laws=laws, metrics=NEW, progress=False)
        assert len(df) == (3 if laws is None else 1)
        for _, row in df.iterrows():
            res = sc.run(next(spec for spec in sc.laws if spec.label == row["law"]))
            assert res.info["backend"] == backend
            m = res.metrics(**sc.metrics)
            for key in NEW:
                assert row[key] == m[key], (row["law"], key, row[key], m[key])  # bit for bit
            assert m["chatter_rate_window"] > 100
        assert df["saturated_fraction_window"].max() > 0.3


def test_a_sweep_of_u_max_measures_each_run_against_its_own_limit():
    sc = loads(encoder_text(t_end=2.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ac.SaturationWarning)
        df = ac.sweep(sc, {"actuator.u_max": [5.0, 50.0]}, laws=["Huang"], metrics=NEW + ["max_abs_u"],
                      progress=False)  # fmt: skip
    wide = df[df["actuator.u_max"] == 50.0].iloc[0]
    assert df[df["actuator.u_max"] == 5.0].iloc[0]["saturated_fraction_window"] > 0.3
    assert wide["max_abs_u"] < 50.0 and wide["saturated_fraction_window"] == 0.0


def test_the_new_metrics_are_declared_once_for_every_loop():
    names = metric_names(2, 3)
    assert [n for n in names if n in NEW] == NEW
    assert set(NEW) <= set(metric_names(3, 1))


# -- the level itself, and reversals at the start of a run (written in the mutation run of the accumulators) --


def test_a_sample_exactly_at_the_level_counts_as_at_the_limit_both_ways():
    acc = FractionAtLeast()
    at = np.full(7, SATURATED)
    assert acc.series(T7, at, OPTS) == on_the_fly(acc, T7, at, OPTS) == 1.0


ALL = {**OPTS, "window_start": 0.0, "window_end": 6.0}  # t = 0..6, every step in the window
START = [  # signal, its reversals over the 6 s
    # a fall first (nothing before it to reverse), a pause, then a rise: one reversal, across the pause
    (np.array([1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0]), 1 / 6),
    # a pause first (no direction yet), a fall (not a reversal), a pause, a rise, a pause, a fall: two
    (np.array([1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0]), 2 / 6),
]


@pytest.mark.parametrize("s, expected", START, ids=["fall-first", "pause-first"])
def test_the_first_steps_of_a_run_reverse_only_a_direction_already_taken_both_ways(s, expected):
    acc = ReversalRate()
    assert acc.series(T7, s, ALL) == on_the_fly(acc, T7, s, ALL) == expected


@pytest.mark.parametrize("acc, s, expected", [
    (FractionAtLeast(), np.abs(U) / 5.0, 3 / 7),  # at the limit at t = 1, 3, 4 of t = 0..6
    (StepRMS(), U, math.sqrt(4 * 16 / 6)),  # the steps +4, -4, +4, 0, -4, 0
    (ReversalRate(), U, 3 / 6),  # reversals at t = 2, 3 and 5
], ids=["FractionAtLeast", "StepRMS", "ReversalRate"])  # fmt: skip
def test_a_range_that_holds_the_run_s_first_sample_counts_it_both_ways(acc, s, expected):
    assert acc.series(T7, s, ALL) == on_the_fly(acc, T7, s, ALL) == expected
