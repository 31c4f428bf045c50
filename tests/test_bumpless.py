"""A bumpless start and a state that survives a power cycle (issue 27, item 2), in the Python controller.

reset(y0, theta_hat=..., u_prev=...) seats the law's state where its estimate at y0 is theta_hat (Huang's
z = theta_hat + g(y0), sg's integral from theta_hat and the proportional part at y0, ...) and starts the
rate limit and the delay at u_prev; state_bytes()/from_state_bytes() save and restore the whole state."""

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import compile_export, drive_export
from adaptcomp.errors import InputError, NotApplicable

CASE, THETA = ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]
PLANT = ac.Plant(2, CASE, THETA)
K = ac.LinearizingControl(gains=[10.0, 5.0])
COS = ac.Reference("cos(t)")
LAWS = {
    "sg": lambda: ac.laws.SpeedGradient(gamma=120.0),
    "huang": lambda: ac.laws.Huang(q="1"),
    "gradient": lambda: ac.laws.Gradient(gamma=[50.0, 20.0, 10.0]),
    "sg full Gamma": lambda: ac.laws.SpeedGradient(gamma=[[120.0, 30.0, 0.0], [30.0, 120.0, 0.0], [0.0, 0.0, 90.0]]),
    "friedland_park": lambda: ac.laws.FriedlandPark(alpha=1.0, mu=2.0),
}
ACT = ac.Actuator(u_max=3.0, rate_max=300.0)


def _run(law, plant=PLANT, **kw):
    res = ac.simulate(plant, K, law, COS, x0=[0.5, 0.0], t_end=3.0, controller=ac.Sampled(ts=1e-3), actuator=ACT,
                      **kw)  # fmt: skip
    return res, np.column_stack([res.extra["y1"], res.extra["y2"]])


def _plant(name):
    return ac.Plant(2, ["sign(x2)"], [0.3]) if name == "friedland_park" else PLANT


@pytest.mark.parametrize("name", LAWS)
def test_a_restart_from_the_estimate_alone_gives_the_running_controller_s_u(name):
    """Stopped after sample k - 1, a new controller reset at (t_k, y_k) from theta_hat_k and u_{k-1} gives u_k of
    the running one (to rounding: the seated state is solved for, 1e-13), and goes on as it does."""
    res, Y = _run(LAWS[name](), _plant(name))
    for k in (1, 1234, 2500):
        ctl = ac.Controller(K, LAWS[name](), COS, model=_plant(name), ts=1e-3, actuator=ACT)
        ctl.reset(Y[k], res.time[k], theta_hat=res.theta_hat[k], u_prev=res.u[k - 1])
        U, TH = ctl.run(res.time[k : k + 200], Y[k : k + 200])
        scale = max(1.0, np.abs(res.u).max())
        assert abs(U[0] - res.u[k]) <= 1e-12 * scale, (k, U[0], res.u[k])
        assert np.abs(TH[0] - res.theta_hat[k]).max() <= 1e-12 * max(1.0, np.abs(res.theta_hat).max())
        assert np.abs(U - res.u[k : k + 200]).max() <= 1e-9 * scale  # and it goes on as the running one


@pytest.mark.parametrize("name", ["sg", "huang"])
def test_a_controller_stopped_and_restarted_from_its_saved_state_continues_bit_for_bit(name):
    sens = ac.Sensors(velocity="filtered", tau=5e-3)
    res = ac.simulate(PLANT, K, LAWS[name](), COS, x0=[0.5, 0.0], t_end=3.0, sensors=sens, actuator=ACT,
                      controller=ac.Sampled(ts=1e-3, delay=True))  # fmt: skip
    Y = np.column_stack([res.extra["y1"], res.extra["y2"]])
    kw = dict(model=PLANT, ts=1e-3, actuator=ACT, sensors=sens, delay=True)
    first = ac.Controller(K, LAWS[name](), COS, **kw)
    first.run(res.time[:1500], Y[:1500])
    image = first.state_bytes()
    assert image[:4] == b"ACST" and len(image) == 4 + 4 + 4 + 16 + 16 + 8 * first._y.size + 4
    after = ac.Controller(K, LAWS[name](), COS, **kw).from_state_bytes(image)  # a power cycle: a new controller
    U, TH = after.run(res.time[1500:], Y[1500:])
    assert np.array_equal(U, res.u[1500:]) and np.array_equal(TH, res.theta_hat[1500:])
    assert after.samples == res.time.size


def test_a_bad_image_is_refused_naming_what_is_wrong_and_changes_nothing():
    ctl = ac.Controller(K, LAWS["sg"](), COS, model=PLANT, ts=1e-3)
    ctl.step(0.0, [0.5, 0.0])
    image = bytearray(ctl.state_bytes())
    other = ac.Controller(K, LAWS["huang"](), COS, model=PLANT, ts=1e-3)
    before = other.state_bytes()
    damaged = bytearray(image)
    damaged[40] ^= 1
    newer = bytearray(image)
    newer[4] = 9
    for data, says in ((image, "another structure"), (bytes(damaged), "damaged: its CRC-32"),
                       (bytes(image[:-3]), "cut short"), (b"nonsense", "not a controller state image"),
                       (bytes(newer), "version 9"), ("text", "must be the bytes")):  # fmt: skip
        with pytest.raises(InputError, match=says) as err:
            other.from_state_bytes(data)
        assert err.value.field == "state"
        assert other.state_bytes() == before
    again = ac.Controller(K, LAWS["sg"](), COS, model=PLANT, ts=1e-3).from_state_bytes(bytes(image))
    assert again.state_bytes() == bytes(image)


def test_a_bumpless_start_is_refused_where_it_cannot_hold_and_changes_nothing():
    law = ac.laws.Gradient(gamma=120.0, projection=([0, 0, 0], [1, 1, 1]))
    ctl = ac.Controller(K, law, COS, model=PLANT, ts=1e-3)
    ctl.reset([0.5, 0.0], 0.0)
    ctl.step(0.0, [0.5, 0.0])
    before = ctl.state_bytes()
    with pytest.raises(InputError, match="outside the law's projection box") as err:
        ctl.reset([0.5, 0.0], 1.0, theta_hat=[2.0, 0.1, 0.3])
    assert err.value.field == "theta_hat" and ctl.state_bytes() == before
    for bad, field in (([0.1, 0.2], "theta_hat"), ([0.1, float("nan"), 0.3], "theta_hat")):
        with pytest.raises(InputError) as err:
            ctl.reset([0.5, 0.0], 1.0, theta_hat=bad)
        assert err.value.field == field and ctl.state_bytes() == before
    with pytest.raises(InputError) as err:
        ctl.reset([0.5, 0.0], 1.0, u_prev="x")
    assert err.value.field == "u_prev" and ctl.state_bytes() == before


def test_u_prev_starts_the_rate_limit_and_the_delay():
    act = ac.Actuator(u_max=3.0, rate_max=100.0)  # 0.1 per sample at 1 ms
    ctl = ac.Controller(K, LAWS["sg"](), COS, model=PLANT, ts=1e-3, actuator=act)
    ctl.reset([0.5, 0.0], 0.0, u_prev=2.0)
    assert ctl.step(0.0, [0.5, 0.0]) == pytest.approx(2.0 + 0.1)  # the command is 4.0 (saturated 3): one step up
    late = ac.Controller(K, LAWS["sg"](), COS, model=PLANT, ts=1e-3, delay=True)
    late.reset([0.5, 0.0], 0.0, u_prev=-1.5)
    assert late.step(0.0, [0.5, 0.0]) == -1.5  # the delay's first applied u is the previous controller's


def test_a_bad_image_s_refusal_names_its_length_and_its_start_or_what_its_header_says():
    ctl = ac.Controller(K, LAWS["sg"](), COS, model=PLANT, ts=1e-3)
    ctl.step(0.0, [0.5, 0.0])
    # 28 bytes of header, 16 + 8 x 9 of payload (2 measured, 3 law states, the gate's 3 held and its flag), 4 of CRC
    image = ctl.state_bytes()
    assert len(image) == 120 and ctl._y.size == 9
    other = ac.Controller(K, LAWS["sg"](), COS, model=PLANT, ts=1e-3)
    before = other.state_bytes()
    for data, says in ((image[:-3], "cut short or too long: 117 bytes where its header says 120"),
                       (image + b"\0", "cut short or too long: 121 bytes where its header says 120"),
                       (b"nonsense", r"it has 8 bytes and starts b'nons', not b'ACST'"),
                       (image[:24], r"it has 24 bytes and starts b'ACST'"),  # a magic, then less than a header
                       (image[:31], r"it has 31 bytes and starts b'ACST'"),  # a header, then less than a CRC
                       (b"XCST" + image[4:], r"it has 120 bytes and starts b'XCST'"),
                       ("text", "must be the bytes of Controller.state_bytes\\(\\), got 'text'")):  # fmt: skip
        with pytest.raises(InputError, match=says) as err:
            other.from_state_bytes(data)
        assert err.value.field == "state" and other.state_bytes() == before


def test_an_image_of_this_structure_with_no_payload_is_refused_as_another_number_of_states():
    """The smallest image (a header and a CRC, 32 bytes) is one: it is its payload of 0 bytes that is refused."""
    import struct
    import zlib

    ctl = ac.Controller(K, LAWS["sg"](), COS, model=PLANT, ts=1e-3)
    before = ctl.state_bytes()
    head = before[:8] + struct.pack("<I", 0) + before[12:28]  # the magic, the version, a length of 0, the digest
    empty = head + struct.pack("<I", zlib.crc32(head))
    assert len(empty) == 32
    with pytest.raises(InputError, match="holds another number of states than this controller") as err:
        ctl.from_state_bytes(empty)
    assert err.value.field == "state" and ctl.state_bytes() == before


def test_a_bumpless_start_s_refusals_name_the_estimate_s_size_and_why_no_state_gives_it():
    ctl = ac.Controller(K, LAWS["sg"](), COS, model=PLANT, ts=1e-3)
    with pytest.raises(InputError, match=r"theta_hat has 2 values but 3 are needed \(the estimate, 3 values\)"):
        ctl.reset([0.5, 0.0], 0.0, theta_hat=[0.1, 0.2])
    none = ac.Controller(K, ac.laws.NoCompensation(), COS, model=PLANT, ts=1e-3)
    with pytest.raises(NotApplicable, match="the law none has 0 states for 3 estimates; a start from an estimate "
                       "needs one state per estimate") as err:  # fmt: skip
        none.reset([0.5, 0.0], 0.0, theta_hat=[0.1, 0.2, 0.3])
    assert err.value.field == "theta_hat"
    # started at the box's upper corner the state cannot move up (a step up is clipped back), but it can move
    # down: the slope is taken on the side the box allows, and an estimate inside a narrow box is seated
    for box, start, target in ((([0, 0, 0], [1, 1, 1]), [1.0, 1.0, 1.0], [0.5, 0.5, 0.5]),
                               ((-0.5, 0.5), [0.0, 0.0, 0.0], [0.2, 0.1, 0.3])):  # fmt: skip
        law = ac.laws.Gradient(gamma=1.0, theta_hat0=start, projection=box)
        boxed = ac.Controller(K, law, COS, model=PLANT, ts=1e-3)
        boxed.reset([0.5, 0.0], 0.0, theta_hat=target)
        _, TH = boxed.run(np.array([0.0]), np.array([[0.5, 0.0]]))
        assert np.abs(TH[0] - target).max() <= 1e-12


def test_a_large_estimate_is_seated_to_the_rounding_of_its_size():
    """Huang's z = theta_hat + g(y0) at |theta_hat| ~ 1e5 seats the estimate to 7e-12, within 1e-9 of its size
    (the tolerance is relative: an absolute 1e-9 / |theta_hat| would refuse it)."""
    target = [123456.789, -98765.4321, 55555.5]
    ctl = ac.Controller(K, LAWS["huang"](), COS, model=PLANT, ts=1e-3)
    ctl.reset([0.7, -0.3], 0.0, theta_hat=target)
    _, TH = ctl.run(np.array([0.0]), np.array([[0.7, -0.3]]))
    assert np.abs(TH[0] - target).max() <= 1e-9 * 123456.789


# -- the exported C: fc_reset_bumpless, fc_state_save and fc_state_load -----------------------------------


def _c(tmp_path, law, **kw):
    import shutil

    from adaptcomp.deploy.export import export_c

    if shutil.which("cc") is None:
        pytest.skip("no C compiler (cc) on this machine: the exported C is not built")
    c, p, State, _ = compile_export(tmp_path, export_c(K, law, COS, model=PLANT, ts=1e-3, **kw))
    return c, p, State


def _drive(c, p, s, T, Y):
    import ctypes

    return drive_export(c, p, s, T, Y, ctypes.c_double)


@pytest.mark.parametrize("name", ["sg", "huang"])
def test_the_c_state_image_survives_a_power_cycle_and_refuses_a_damaged_one(tmp_path, name):
    import ctypes
    import zlib

    sens = ac.Sensors(velocity="filtered", tau=5e-3)
    res = ac.simulate(PLANT, K, LAWS[name](), COS, x0=[0.5, 0.0], t_end=2.0, sensors=sens, actuator=ACT,
                      controller=ac.Sampled(ts=1e-3, delay=True))  # fmt: skip
    Y = np.column_stack([res.extra["y1"], res.extra["y2"]])
    c, p, State = _c(tmp_path, LAWS[name](), sensors=sens, actuator=ACT, delay=True)
    s, y = State(), (ctypes.c_double * 2)(*Y[0].tolist())
    assert c.fc_reset(ctypes.byref(s), ctypes.byref(p), 0.0, y, None) == 0
    U1 = _drive(c, p, s, res.time[:1000], Y[:1000])
    size = 20 + ctypes.sizeof(State)
    buf = (ctypes.c_ubyte * size)()
    assert c.fc_state_save(ctypes.byref(s), buf, size - 1) == 0  # too small: nothing written
    assert c.fc_state_save(ctypes.byref(s), buf, size) == size
    image = bytes(buf)
    assert image[:4] == b"FCST" and zlib.crc32(image[:-4]) == int.from_bytes(image[-4:], "little")
    fresh = State()  # after the power cycle
    assert c.fc_state_load(ctypes.byref(fresh), buf, size) == 0
    U2 = _drive(c, p, fresh, res.time[1000:], Y[1000:])
    assert np.array_equal(np.concatenate([U1, U2]), res.u)  # the run, bit for bit, across the power cycle
    blank = bytes(State())
    for i in (3, 9, 40, size - 1):  # the magic, the layout, the payload, the CRC
        bad = bytearray(image)
        bad[i] ^= 0x10
        other = State()
        assert c.fc_state_load(ctypes.byref(other), (ctypes.c_ubyte * size)(*bad), size) == 5  # FC_ERR_IMAGE
        assert bytes(other) == blank  # unchanged
    assert c.fc_state_load(ctypes.byref(State()), buf, size - 1) == 5


@pytest.mark.parametrize("name", ["sg", "huang", "gradient"])
def test_the_c_bumpless_start_gives_the_running_controller_s_u(tmp_path, name):
    import ctypes

    res, Y = _run(LAWS[name]())
    c, p, State = _c(tmp_path, LAWS[name](), actuator=ACT)
    k = 1234
    s, y = State(), (ctypes.c_double * 2)(*Y[k].tolist())
    th, up = (ctypes.c_double * 3)(*res.theta_hat[k].tolist()), ctypes.c_double(res.u[k - 1])
    assert c.fc_reset_bumpless(ctypes.byref(s), ctypes.byref(p), res.time[k], y, None, th, ctypes.byref(up)) == 0
    assert s.u_prev == res.u[k - 1]
    U = _drive(c, p, s, res.time[k : k + 100], Y[k : k + 100])
    assert abs(U[0] - res.u[k]) <= 1e-12 * np.abs(res.u).max()
    assert np.abs(U - res.u[k : k + 100]).max() <= 1e-9 * np.abs(res.u).max()
    far = (ctypes.c_double * 3)(1e3, 0.0, 0.0)  # with a projection's box it could not be seated; here it can
    assert c.fc_reset_bumpless(ctypes.byref(State()), ctypes.byref(p), 0.0, y, None, far, None) == 0


def test_a_refused_c_bumpless_start_leaves_the_state_as_it_was(tmp_path):
    import ctypes

    law = ac.laws.Gradient(gamma=120.0, projection=([0, 0, 0], [1, 1, 1]))
    c, p, State = _c(tmp_path, law)
    s, y = State(), (ctypes.c_double * 2)(0.5, 0.0)
    assert c.fc_reset(ctypes.byref(s), ctypes.byref(p), 0.0, y, None) == 0
    _drive(c, p, s, np.arange(10) * 1e-3, np.tile([0.5, 0.0], (10, 1)))
    before = bytes(s)
    far, inside = (ctypes.c_double * 3)(2.0, 0.1, 0.3), (ctypes.c_double * 3)(0.5, 0.1, 0.3)
    assert c.fc_reset_bumpless(ctypes.byref(s), ctypes.byref(p), 0.01, y, None, far, None) == 6  # FC_ERR_SEAT
    assert bytes(s) == before
    bad = (ctypes.c_double * 2)(float("nan"), 0.0)
    assert c.fc_reset_bumpless(ctypes.byref(s), ctypes.byref(p), 0.01, bad, None, inside, None) == 1
    assert bytes(s) == before
    assert c.fc_reset_bumpless(ctypes.byref(s), ctypes.byref(p), 0.01, y, None, inside, None) == 0
    # theta_hat = z for the gradient law; the adaptation gate holds the start's estimate, and adapts (1)
    assert list(s.z) == pytest.approx([0.5, 0.1, 0.3, 0.5, 0.1, 0.3, 1.0], abs=1e-12)


def test_the_c_bumpless_start_seats_an_estimate_inside_a_narrow_box(tmp_path):
    import ctypes

    c, p, State = _c(tmp_path, ac.laws.Gradient(gamma=120.0, projection=(-0.5, 0.5)))
    s, y, th = State(), (ctypes.c_double * 2)(0.5, 0.0), (ctypes.c_double * 3)(0.2, 0.1, 0.3)
    assert c.fc_reset_bumpless(ctypes.byref(s), ctypes.byref(p), 0.0, y, None, th, None) == 0
    assert list(s.z) == pytest.approx([0.2, 0.1, 0.3, 0.2, 0.1, 0.3, 1.0], abs=1e-12)


def test_a_refused_c_step_is_a_sample_period_of_the_clock_too(tmp_path):
    """An encoder glitch (three NaN measurements) does not put the controller's own clock, and so its reference,
    behind the drive's time: every call of fc_step is one sample period."""
    import ctypes

    c, p, State = _c(tmp_path, LAWS["sg"]())
    s, u = State(), ctypes.c_double()
    good, bad = (ctypes.c_double * 2)(0.5, 0.0), (ctypes.c_double * 2)(float("nan"), 0.0)
    assert c.fc_reset(ctypes.byref(s), ctypes.byref(p), 0.0, good, None) == 0
    assert c.fc_step(ctypes.byref(s), ctypes.byref(p), 0.0, good, None, ctypes.byref(u)) == 0
    for _ in range(3):
        assert c.fc_step(ctypes.byref(s), ctypes.byref(p), 0.0, bad, None, ctypes.byref(u)) == 1
    assert c.fc_time(ctypes.byref(s)) == 4 * 1e-3 and s.k == 4
