"""Batches in lanes (issue 29): L runs in lockstep give every run's numbers bit for bit.

The lane library (:mod:`adaptcomp.kernel.clanes`, :mod:`adaptcomp.kernel.lanes`) runs the scalar kernel's
operations in its order for each lane.  These tests hold, with ``==``: every metric and every status of a lane
batch against the scalar batch (``ADAPTCOMP_LANES=off``), for every law, continuous and sampled (LuGre
substeps, noise per seed and run, quantization, each velocity estimator, saturation and rate limits, sample
periods that differ in one batch); the trace of a lane against ``simulate()`` of its run; runs that stop at
different steps while their neighbours go on; chunks that are not full.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp.errors import NotApplicable, SetupError
from adaptcomp.kernel import batch as batch_mod
from adaptcomp.kernel import cbackend, clanes, engine
from adaptcomp.kernel import lanes as lanes_mod
from adaptcomp.kernel.batch import run_batch
from adaptcomp.kernel.loop import assemble_with_values
from adaptcomp.laws import REGISTRY
from adaptcomp.parts.realism import Realism
from adaptcomp.simulate import settings_for

pytestmark = pytest.mark.skipif(cbackend.compiler() is None, reason="no C compiler: batches run on numba, not lanes")

CASE = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])
COULOMB = ac.Plant(2, ["sign(x2)"], [0.3])
GAINS = ac.LinearizingControl(gains=[10.0, 5.0])
COS = ac.Reference("cos(t)")


def _both(monkeypatch, loop, X0, params, sim, lanes=(8,), **kw):
    """The scalar batch and the lane batches of the same rows."""
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "c")
    monkeypatch.setenv("ADAPTCOMP_LANES", "off")
    ref = run_batch(loop, X0, params, sim=sim, **kw)
    outs = []
    for n in lanes:
        monkeypatch.setenv("ADAPTCOMP_LANES", str(n))
        assert engine.lanes_for(loop, sim.method) is not None, "the lane library was not built"
        outs.append(run_batch(loop, X0, params, sim=sim, **kw))
    return ref, outs


def _same(ref, out):
    assert np.array_equal(ref.status, out.status)
    assert sorted(ref.metrics) == sorted(out.metrics)
    for name in ref.metrics:
        a, b = ref.metrics[name], out.metrics[name]
        assert np.array_equal(a, b, equal_nan=True), (name, a[a != b][:3], b[a != b][:3])
    if ref.trace is not None:
        assert np.array_equal(ref.trace, out.trace)


def _applies(cls, plant):
    try:
        cls().check_plant(plant)
    except NotApplicable:
        return False
    return True


def _rows(loop, values, n, seed=3, scale=1.0):
    rng = np.random.default_rng(seed)
    params = np.tile(loop.pack(values), (n, 1))
    params[:, : loop.r] *= rng.uniform(0.5, 1.5, (n, loop.r))
    return rng.uniform(-scale, scale, (n, loop.n)), params


@pytest.mark.parametrize("name", list(REGISTRY))
def test_every_law_in_lanes_gives_the_scalar_batchs_every_metric_bit_for_bit(monkeypatch, name):
    cls = REGISTRY[name]
    plant = CASE if _applies(cls, CASE) else COULOMB
    loop, values = assemble_with_values(plant, GAINS, cls(), COS)
    X0, params = _rows(loop, values, 21)  # 21: the last chunk of 8 is not full
    X0[4] = [np.inf, 0.0]  # refused at t0, in a lane of its own
    sim = ac.SimulationSettings(t_end=2.0, dt=1e-3)
    ref, (out,) = _both(monkeypatch, loop, X0, params, sim, options={"after": 1.0})
    assert ref.status[4, 0] != 0 and (np.delete(ref.status[:, 0], 4) == 0).all()
    _same(ref, out)


@pytest.mark.parametrize("name", list(REGISTRY))
def test_every_law_in_lanes_records_simulate_s_states_bit_for_bit(monkeypatch, name):
    cls = REGISTRY[name]
    plant = CASE if _applies(cls, CASE) else COULOMB
    loop, values = assemble_with_values(plant, GAINS, cls(), COS)
    X0 = np.random.default_rng(11).uniform(-1, 1, (40, 2))
    params = np.tile(loop.pack(values), (40, 1))
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "c")
    monkeypatch.setenv("ADAPTCOMP_LANES", "16")
    monkeypatch.setattr(batch_mod, "threads", lambda: 2)  # the split of 2 threads: 16 + 16 wide, 4 + 4 narrow
    out = run_batch(loop, X0, params, sim=ac.SimulationSettings(t_end=1.0, dt=1e-3), trace_every=25)
    for j in (0, 39):  # a lane of a wide chunk (16 lanes) and one of a narrow one (8 lanes)
        res = ac.simulate(plant, GAINS, cls(), COS, x0=X0[j].tolist(), t_end=1.0, dt=1e-3, record_every=25)
        assert np.array_equal(out.trace[j, :, : loop.n], res.x), name


def test_runs_that_diverge_at_different_steps_stop_there_and_their_lanes_neighbours_go_on(monkeypatch):
    loop, values = assemble_with_values(ac.Plant(2, ["x1**2"], [5.0]), GAINS, ac.laws.NoCompensation(), COS)
    sim = ac.SimulationSettings(t_end=3.0, dt=1e-3, bound=1e3)
    X0 = np.array([[x, 0.0] for x in (0.1, 20.0, 0.2, 3.0, 0.3, 8.0, 0.4, 50.0, 0.5, 2.5, 0.6)])
    params = np.tile(loop.pack(values), (len(X0), 1))
    ref, outs = _both(monkeypatch, loop, X0, params, sim, lanes=(4, 8, 16, 32))
    stops = ref.status[ref.status[:, 0] != 0, 1]
    assert len(set(stops.tolist())) >= 3, stops  # at different steps
    assert (ref.status[::2, 0] == 0).all()  # the small ones run to the end beside them
    for out in outs:
        _same(ref, out)


def test_a_lane_s_trace_is_simulate_s_run_bit_for_bit(monkeypatch):
    law = ac.laws.SpeedGradient(gamma=120)
    loop, values = assemble_with_values(CASE, GAINS, law, COS)
    X0 = np.random.default_rng(5).uniform(-1, 1, (10, 2))
    params = np.tile(loop.pack(values), (10, 1))
    sim = ac.SimulationSettings(t_end=1.0, dt=1e-3)
    ref, (out,) = _both(monkeypatch, loop, X0, params, sim, trace_every=1)
    _same(ref, out)
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "c")
    for j in (0, 7, 9):
        res = ac.simulate(CASE, GAINS, law, COS, x0=X0[j].tolist(), t_end=1.0, dt=1e-3)
        assert np.array_equal(out.trace[j, :, :2], res.x)
        assert np.array_equal(out.trace[j, :, loop.n_y + loop.output_names.index("u")], res.u)


def _sampled(velocity, **sensors):
    plant = ac.Plant(2, friction=ac.friction.LuGre(sigma0=1e3, sigma1=30.0, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.1),
                     forces=["0.1*x1"])  # fmt: skip
    law = ac.laws.SpeedGradient(gamma=120, sigma=0.01, projection=([-1, -1, -1], [1, 1, 1]))
    realism = Realism(model=ac.Model(["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]),
                      controller=ac.Sampled(ts=1e-3, substeps=4, delay=velocity == "difference"),
                      sensors=ac.Sensors(velocity=velocity, seed=1, **sensors),
                      actuator=ac.Actuator(u_max=3.0, rate_max=400.0))  # fmt: skip
    return plant, law, realism


@pytest.mark.parametrize(("velocity", "sensors"), [
    ("measured", {"noise": [1e-3, 1e-2], "quantize": {"x1": 1e-4}}),
    ("difference", {"noise": [1e-3, 0.0], "quantize": {"x1": 1e-4}}),
    ("filtered", {"noise": [1e-4, 0.0], "tau": 5e-3}),
    ("alpha-beta", {"quantize": {"x1": 2e-4}, "alpha": 0.5, "beta": 0.1}),
])  # fmt: skip
def test_a_sampled_batch_in_lanes_is_the_scalar_one_with_noise_per_run_and_two_sample_periods(monkeypatch, velocity,
                                                                                             sensors):  # fmt: skip
    plant, law, realism = _sampled(velocity, **sensors)
    loop, values = assemble_with_values(plant, GAINS, law, COS, realism)
    X0, params = _rows(loop, values, 19)
    ts, seed = loop.offsets()["ctl_ts"][0], loop.offsets()["sens_seed"][0]
    params[:, seed + 1] = np.arange(19)  # the noise of each run its own
    params[1::3, ts] = 2e-3  # a third of the runs at another sample period,
    params[2::3, ts + 1] = 8  # a third with other substeps: each chunk is of one kind
    params[0, ts] = 5e-3  # and one of its own: it runs alone, on the scalar kernel
    sim = settings_for(realism, t_end=1.0, dt=1e-3)
    ref, (out,) = _both(monkeypatch, loop, X0, params, sim, options={"after": 0.5}, trace_every=50)
    assert (ref.status[:, 0] == 0).all()
    assert len(set(ref.metrics["iae_e1"].tolist())) == 19
    _same(ref, out)


def test_the_chunks_hold_one_sample_period_each_and_cover_every_row_once():
    rng = np.random.default_rng(0)
    groups = np.array([[1e-3, 4], [2e-3, 4], [1e-3, 8]])[rng.integers(0, 3, 300)]
    groups[:7] = [5e-3, 4]  # a group of 7 (and one more below): narrow chunks only
    for wide in (8, 16, 32):
        order, big, small, alone = lanes_mod.split(len(groups), groups, wide)
        assert len(alone) == 0
        assert sorted(order.tolist()) == list(range(300))
        covered = []
        for chunks, most in ((big, wide), (small, lanes_mod.NARROW)):
            for start, count in chunks:
                rows = order[start : start + count]
                assert 1 <= count <= most and len({tuple(groups[r]) for r in rows}) == 1
                covered += rows.tolist()
        assert sorted(covered) == list(range(300))
        assert (small[:, 1] <= lanes_mod.NARROW).all()
    order, big, small, _ = lanes_mod.split(70, None, 32)
    assert order.tolist() == list(range(70)) and big.tolist() == [[0, 32], [32, 32]]
    assert small.tolist() == [[64, 6]]  # the 6 left in a narrow chunk
    order, big, small, _ = lanes_mod.split(90, None, 32)  # 26 left: one more wide chunk, not 4 narrow ones
    assert big.tolist() == [[0, 32], [32, 32], [64, 26]] and len(small) == 0
    order, big, small, _ = lanes_mod.split(84, None, 32)  # 20 left: narrow chunks, 7 and 7 and 6
    assert big[:, 1].tolist() == [32, 32] and small[:, 1].tolist() == [7, 7, 6]
    order, big, small, alone = lanes_mod.split(3, None, 32, alone=2)  # a small batch: narrow chunks
    assert len(big) == 0 and small.tolist() == [[0, 2], [2, 1]] and len(alone) == 0
    order, big, small, alone = lanes_mod.split(5, groups[:5], 32, alone=2)
    assert alone.tolist() == [] and small.tolist() == [[0, 3], [3, 2]]  # as many runs for each thread as can be
    order, big, small, alone = lanes_mod.split(20, None, 32, alone=2)
    assert small[:, 1].tolist() == [5, 5, 5, 5] and len(big) == 0
    order, big, small, alone = lanes_mod.split(44, None, 16, alone=2)  # 12 left: three quarters, one more
    assert big[:, 1].tolist() == [16, 16, 12] and len(small) == 0
    order, big, small, alone = lanes_mod.split(9, groups[5:14], 32, alone=2)
    kinds = {tuple(g): int((groups[5:14] == g).all(axis=1).sum()) for g in groups[5:14]}
    assert len(alone) == sum(n for n in kinds.values() if n <= 2)


def test_the_lanes_choice_is_checked(monkeypatch):
    monkeypatch.setenv("ADAPTCOMP_LANES", "off")
    assert lanes_mod.lanes() == 0
    monkeypatch.setenv("ADAPTCOMP_LANES", "auto")
    assert lanes_mod.lanes() == lanes_mod.default_lanes() in (16, 32)
    monkeypatch.setenv("ADAPTCOMP_LANES", "7")
    with pytest.raises(SetupError, match=r"ADAPTCOMP_LANES = '7' is not a lane count; allowed: auto, off, 1, 2, 4"):
        lanes_mod.lanes()


def test_time_only_terms_are_computed_once_for_all_lanes_and_branches_are_selects():
    plant = ac.Plant(2, ["sign(x2)", "x1"], [0.3, 0.1], forces=["0.2*sin(3*t)"])
    loop, _ = assemble_with_values(plant, GAINS, ac.laws.SpeedGradient(gamma=120), COS)
    from dataclasses import replace

    blocks = engine.blocks_of(loop, "rk4", replace(engine.default_options(), metrics=("max_abs_e1_after",)))
    src = clanes.lane_source(blocks, 8)

    def body(name):
        text = src[re.search(rf"static void {name}\(.*\{{$", src, re.M).start() :]
        return text[: text.index("\n}\n")]

    head, lanes_part = body("lane_rhs").split("for (int l = 0; l < L; l++)", 1)
    assert "const double tu1 = (0.2 * sin((3 * t)));" in head  # before the lanes: once per stage for all
    assert "sin(" not in lanes_part
    assert clanes.refs_shared(blocks) and "rb[(0) * L + l]" not in src and "rb[0] = " in src  # one for all lanes
    metrics = body("lane_metrics_step")
    assert " ? " in metrics and "if (" not in metrics  # the running maximum is a select


def test_a_bad_lanes_choice_stops_a_sweep_before_its_store_is_made(tmp_path, monkeypatch):
    monkeypatch.setenv("ADAPTCOMP_LANES", "sixteen")
    with pytest.raises(SetupError, match="ADAPTCOMP_LANES = 'sixteen' is not a lane count") as info:
        ac.sweep("coulomb-servo", {"plant.theta[0]": [0.3]}, laws=["Huang"], out=tmp_path / "o")
    assert info.value.field == "ADAPTCOMP_LANES" and not (tmp_path / "o").exists()


def test_a_sliding_lugre_batch_skips_only_exponentials_that_are_zero_and_keeps_every_bit(monkeypatch):
    """Below -1024 libm's exp is +0 (its underflow branch): the lanes skip the call there, nothing else."""
    import math

    assert math.exp(-1024.0) == 0.0 and math.copysign(1.0, math.exp(-1024.0)) == 1.0
    assert math.exp(-1023.9) == 0.0  # and just above it too: the guard is on the safe side
    plant = ac.Plant(2, friction=ac.friction.LuGre(sigma0=1e4, sigma1=100.0, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.01))
    realism = Realism(model=ac.Model(["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]),
                      controller=ac.Sampled(ts=1e-3, substeps=20))  # fmt: skip
    loop, values = assemble_with_values(plant, GAINS, ac.laws.SpeedGradient(gamma=120), COS, realism)
    src = clanes.lane_source(engine.blocks_of(loop, "rk4"), 8)
    assert "arg <= -1024.0 ? 0.0 : exp(arg)" in src
    X0, params = _rows(loop, values, 20, scale=1.5)  # sliding at 0.3 and more: -(v / vs)^2 far below -1024
    sim = settings_for(realism, t_end=2.0, dt=1e-3)
    ref, (out,) = _both(monkeypatch, loop, X0, params, sim, trace_every=100)
    assert (ref.status[:, 0] == 0).all() and np.abs(ref.trace[:, :, 1]).max() > 0.5
    _same(ref, out)


def _contiguous(order, chunks, n):
    """The chunks tile their rows: each starts where the one before ended, integers, every row once."""
    pos = 0
    for start, count in chunks:
        assert isinstance(int(start), int) and start == pos and count >= 1
        pos += count
    assert pos == n and sorted(order.tolist()) == list(range(len(order)))


@pytest.mark.parametrize(("N", "wide", "alone"), [(84, 32, 0), (20, 32, 2), (64, 32, 2), (63, 32, 2), (40, 32, 0),
                                                  (33, 32, 0), (47, 16, 3), (5, 8, 2)])  # fmt: skip
def test_the_chunks_of_a_split_tile_the_rows_at_integer_starts(N, wide, alone):
    order, big, small, single = lanes_mod.split(N, None, wide, alone=alone)
    chunks = np.concatenate([big, small]) if len(big) and len(small) else (big if len(big) else small)
    _contiguous(order, chunks, N - len(single))
    assert big.dtype == small.dtype == np.int64
    if N >= max(1, alone) * wide:  # a group of the threads' wide chunks fills wide chunks
        assert len(big) >= N // wide - 0 and (big[:, 1] <= wide).all()
    else:
        assert len(big) == 0
    assert (small[:, 1] <= lanes_mod.NARROW).all()


def test_the_machine_s_lanes_by_default_and_unset(monkeypatch):
    monkeypatch.delenv("ADAPTCOMP_LANES", raising=False)
    assert lanes_mod.lanes() == lanes_mod.default_lanes()
    monkeypatch.setattr(lanes_mod, "avx2", lambda: False)
    assert lanes_mod.default_lanes() == 16 == lanes_mod.DEFAULT_LANES
    monkeypatch.setattr(lanes_mod, "avx2", lambda: True)
    assert lanes_mod.default_lanes() == 32


def test_a_lane_library_is_reused_from_disk_refused_when_damaged_and_built_portable_where_native_fails(
        tmp_path, monkeypatch):  # fmt: skip
    loop, _ = assemble_with_values(CASE, GAINS, ac.laws.SpeedGradient(gamma=120), COS)
    src = clanes.lane_source(engine.blocks_of(loop, "rk4"), 8)
    first = lanes_mod.load(src, tmp_path, 8)
    assert first.compiled and first.lanes == 8 and first.path.parent == tmp_path
    again = lanes_mod.load(src, tmp_path, 8)  # found intact: no compiler run
    assert not again.compiled and again.lanes == 8 and again.digest == first.digest
    assert lanes_mod.loaded(first.digest, tmp_path, 4).lanes == 4
    assert lanes_mod.loaded("not-a-digest", tmp_path, 8) is None
    bad = tmp_path / "bad.so"  # a new file in its place (the loaded one is mapped: not written in place)
    bad.write_bytes(first.path.read_bytes()[:-8] + b"damaged!")
    bad.replace(first.path)  # its checksum no longer holds
    assert lanes_mod.loaded(first.digest, tmp_path, 8) is None
    healed = lanes_mod.load(src, tmp_path, 8)
    assert healed.compiled
    seen = []

    def refuse_native(cc, source, folder, so, sums, flags):
        seen.append(flags)
        if "-march=native" in flags:
            raise cbackend.CompileError("cc: unknown -march=native")
        return real(cc, source, folder, so, sums, flags)

    real = lanes_mod._compile
    monkeypatch.setattr(lanes_mod, "_compile", refuse_native)
    other = tmp_path / "other"
    other.mkdir()
    k = lanes_mod.load(src, other, 8)
    assert seen == [lanes_mod.FLAGS, lanes_mod.PORTABLE] and k.compiled and k.path.parent == other
    assert "-march=native" not in lanes_mod.PORTABLE and "-ffp-contract=off" in lanes_mod.PORTABLE


def test_chunks_run_on_every_thread_and_refuse_what_they_cannot_hold(monkeypatch):
    import threading

    loop, values = assemble_with_values(CASE, GAINS, ac.laws.SpeedGradient(gamma=120), COS)
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "c")
    lk = engine.lanes_for(loop, "rk4", None, 8)
    started = []
    real = threading.Thread.start
    monkeypatch.setattr(threading.Thread, "start", lambda self: (started.append(self), real(self))[1])
    monkeypatch.setattr(lanes_mod, "threads", lambda: 2)
    X0, params = _rows(loop, values, 32)
    sim = ac.SimulationSettings(t_end=0.1, dt=1e-3)
    monkeypatch.setattr(batch_mod, "threads", lambda: 2)
    monkeypatch.setenv("ADAPTCOMP_LANES", "8")
    out = run_batch(loop, X0, params, sim=sim)
    assert len(started) == 2 and (out.status[:, 0] == 0).all()  # four chunks of 8 over two threads
    raw = np.zeros((32, 40))
    status = np.zeros((32, 3), dtype=np.int64)
    args = (0.0, 1e-3, 10, 1e6, -1, np.zeros(8), X0, params, raw, status, np.zeros((32, 0, 0)), 0)
    with pytest.raises(ValueError, match="a chunk of 9 rows for 8 lanes"):
        lk.run_chunks(np.arange(32), np.array([[0, 9]]), *args)
    with pytest.raises(TypeError, match="STATUS must be C-contiguous int64"):
        lk.run_chunks(np.arange(32), np.array([[0, 8]]), *args[:9], status.astype(float), *args[10:])
