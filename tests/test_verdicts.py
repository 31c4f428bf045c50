"""Verdicts that see the actuator (issue 30, section 2): "saturated x %" and "chattering" in compare, realism
and robust, with thresholds set in [metrics]; and ``compare --metrics``."""

import csv
import math
import re
import warnings

import numpy as np
import pandas as pd
import pytest

import adaptcomp as ac
from _helpers import encoder_runs, encoder_text
from adaptcomp.cli import main
from adaptcomp.errors import InputError
from adaptcomp.files.scenario import load, loads, packaged
from adaptcomp.studies import verdicts

U = np.array([1.0, 5.0, 1.0, 5.0, 5.0, 1.0, 1.0])


def synthetic(u):
    n = u.size
    e = np.zeros((n, 2))
    return ac.Result(time=np.arange(n, dtype=float), x=e, z=np.zeros((n, 0)), xd=e, e=e, s=np.zeros(n),
                     phi=np.ones((n, 1)), theta_hat=np.ones((n, 1)), u=u, V=None, theta=np.array([1.0]))  # fmt: skip


# -- the encoder loop of the issue: a bang-bang loop, measured and rated ----------------------------------


@pytest.fixture(scope="module")
def encoder():
    return encoder_runs()


def test_the_encoder_loop_is_rated_saturated_and_chattering_and_the_thresholds_decide(encoder):
    sc, results = encoder
    m = {label: res.metrics(**sc.metrics) for label, res in results.items()}
    assert verdicts.verdict(m["Huang"]) == "saturated 51.7 %, chattering"
    assert verdicts.verdict(m["uncompensated"]) == "saturated 2.64 %, chattering"
    # the thresholds are [metrics] options: 60 % at the limit is needed here, 2000 reversals per second
    strict = {**sc.metrics, "saturated_warn": 0.6, "chatter_warn": 2000.0}
    assert verdicts.verdict(results["Huang"].metrics(**strict)) == "ok"
    assert verdicts.verdict(m["Huang"], strict) == "ok"


def test_compare_rates_the_encoder_loop_saturated_and_the_paper_s_ok(tmp_path, capsys):
    path = tmp_path / "encoder.toml"
    path.write_text(encoder_text())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ac.SaturationWarning)
        assert main(["compare", str(path), "--out", str(tmp_path / "enc")]) == 0
    out = capsys.readouterr().out
    assert "verdict" in out.splitlines()[0] and "saturated 51.7 %, chattering" in out
    rows = {r["label"]: r for r in csv.DictReader(open(tmp_path / "enc" / "comparison.csv"))}
    assert rows["Huang"]["verdict"] == "saturated 51.7 %, chattering"
    assert float(rows["Huang"]["saturated_fraction_window"]) == pytest.approx(0.517, abs=0.01)
    assert main(["compare", "yoo-yang-2005", "--out", str(tmp_path / "paper")]) == 0
    rows = list(csv.DictReader(open(tmp_path / "paper" / "comparison.csv")))
    assert [r["verdict"] for r in rows] == ["ok"] * 3
    assert all(float(r["saturated_fraction_window"]) == 0.0 for r in rows)
    assert all(float(r["chatter_rate_window"]) < 2.0 for r in rows)  # the sign changes of x2: ~1 per 3 s
    assert "| verdict |" in (tmp_path / "paper" / "comparison.md").read_text().splitlines()[0]


def test_compare_metrics_chooses_the_columns_and_refuses_unknown_names(tmp_path, capsys):
    out = tmp_path / "cmp"
    cols = "rms_du_window,chatter_rate_window,iae_e1"
    assert main(["compare", "yoo-yang-2005", "--out", str(out), "--metrics", cols]) == 0
    head = capsys.readouterr().out.splitlines()[0].split()
    assert head == ["rank", "label", "law", "verdict", "estimate", "rms_du_window", "chatter_rate_window", "iae_e1",
                    "xn_sign_changes_in_window"]  # fmt: skip
    md = (out / "comparison.md").read_text().splitlines()[0]
    assert "rms_du_window" in md and "control_effort" not in md
    assert main(["compare", "yoo-yang-2005", "--out", str(out), "--metrics", "iae_e1,speed"]) == 2
    err = capsys.readouterr().err
    assert "--metrics: unknown metric 'speed'" in err and "saturated_fraction_window" in err and "iae_e3" not in err
    assert main(["compare", "yoo-yang-2005", "--out", str(out), "--metrics", "iae_e1", "--by", "rms_e1"]) == 2
    assert "--by must be one of iae_e1, got 'rms_e1'" in capsys.readouterr().err
    assert main(["compare", "yoo-yang-2005", "--out", str(out), "--metrics", " , "]) == 2
    assert "--metrics must name metrics" in capsys.readouterr().err


# -- the thresholds: [metrics] options, documented and checked --------------------------------------------


@pytest.mark.parametrize("key, value, words", [
    ("saturated_warn", 1.5, "saturated_warn = 1.5 is too large: a fraction in (0, 1]"),
    ("saturated_warn", 0.0, "saturated_warn must be > 0, got 0.0"),
    ("chatter_warn", -1.0, "chatter_warn must be > 0, got -1.0"),
    ("chatter_du", "big", "chatter_du must be a real number, got 'big'"),
])  # fmt: skip
def test_a_bad_threshold_is_refused_naming_the_field_the_value_and_what_is_allowed(key, value, words, tmp_path):
    with pytest.raises(InputError, match=re.escape(words)) as err:
        synthetic(U).metrics(**{key: value})
    assert err.value.field == key
    path = tmp_path / "bad.toml"
    path.write_text(packaged("yoo-yang-2005").read_text().replace("[metrics]\n", f"[metrics]\n{key} = {value!r}\n"))
    with pytest.raises(InputError, match=key) as err:
        load(path)
    assert "metrics." + key in str(err.value) or err.value.field.endswith(key)


def test_the_thresholds_of_a_scenario_decide_its_verdicts():
    sc = loads(encoder_text(extra="saturated_warn = 0.9\nchatter_warn = 900.0\n"))
    assert verdicts.thresholds(sc.metrics) == {"saturated_warn": 0.9, "chatter_warn": 900.0, "chatter_du": 0.1}
    assert verdicts.thresholds({}) == {"saturated_warn": 0.01, "chatter_warn": 20.0, "chatter_du": 0.1}
    row = {"saturated_fraction_window": 0.45, "chatter_rate_window": 800.0, "rms_du_window": 3.5,
           "max_abs_u_window": 5.0}  # fmt: skip
    assert verdicts.verdict(row, {}) == "saturated 45 %, chattering"
    assert verdicts.verdict(row, sc.metrics) == "ok"
    assert verdicts.verdict({**row, "rms_du_window": 0.4}, {}) == "saturated 45 %"  # small steps: noise, not chatter
    assert verdicts.verdict({**row, "saturated_fraction_window": math.nan}, {}) == "chattering"
    assert verdicts.verdict(row, {}, status="diverged") == "diverged"


def test_the_realism_and_robust_tables_carry_the_verdict():
    from adaptcomp.studies import realism_study, robust_study

    assert set(verdicts.METRICS) <= set(realism_study.METRICS) and set(verdicts.METRICS) <= set(robust_study.METRICS)
    bang = {"saturated_fraction_window": 0.45, "chatter_rate_window": 800.0, "rms_du_window": 3.5,
            "max_abs_u_window": 5.0}  # fmt: skip
    calm = {**bang, "saturated_fraction_window": 0.0, "chatter_rate_window": 0.3}
    df = pd.DataFrame([{"law": "sg", "status": "ok", **bang}, {"law": "sg", "status": "diverged at t = 3 (x1)", **bang},
                       {"law": "none", "status": "ok", **calm}])  # fmt: skip
    for c in realism_study.METRICS:
        df[c] = df.get(c, 0.1)
    assert verdicts.group_verdict(df[df["law"] == "sg"]) == "saturated 45 %, chattering (1 of 2 diverged)"
    cond = realism_study.conditions(1)[0]
    lines = realism_study._table(cond, df)
    assert "| verdict |" in lines[0] and "| saturated 45 %, chattering (1 of 2 diverged) |" in lines[2]
    assert "| 0/1 | ok |" in lines[3]
    row = robust_study._row("sg", df[df["law"] == "none"].assign(theta_hat_final1=0.3, max_abs_u_tail=1.0), seeds=False)
    assert row.startswith("| sg | 0/1 | ok |") and robust_study.HEAD[0].count("|") == robust_study.HEAD[1].count("|")


# -- the edges of a verdict (written in the mutation run of verdicts.py) ----------------------------------


def test_a_verdict_holds_at_its_thresholds_exactly_and_a_u_of_zero_never_chatters():
    edge = {"saturated_fraction_window": 0.01, "chatter_rate_window": 20.0, "rms_du_window": 0.5,
            "max_abs_u_window": 5.0}  # fmt: skip
    # 1 % at the limit, 20 reversals per second, steps of 0.5 = 0.1 x 5: each at its default threshold
    assert verdicts.verdict(edge, {}) == "saturated 1 %, chattering"
    below = {"saturated_fraction_window": 0.0099, "chatter_rate_window": 19.9}
    assert verdicts.verdict({**edge, **below}, {}) == "ok"
    assert verdicts.verdict({**edge, "rms_du_window": 0.499}, {}) == "saturated 1 %"
    # no steps and no u: 0 >= 0.1 x 0, but a u that never moves does not chatter
    assert verdicts.verdict({**edge, "rms_du_window": 0.0, "max_abs_u_window": 0.0}, {}) == "saturated 1 %"


def test_a_group_s_verdict_uses_the_thresholds_given_and_a_missing_metric_decides_nothing():
    bang = {"saturated_fraction_window": 0.45, "chatter_rate_window": 800.0, "rms_du_window": 3.5,
            "max_abs_u_window": 5.0}  # fmt: skip
    df = pd.DataFrame([{"status": "ok", **bang}, {"status": "ok", **bang}])
    assert verdicts.group_verdict(df) == verdicts.group_verdict(df, {}) == "saturated 45 %, chattering"
    assert verdicts.group_verdict(df, {"saturated_warn": 0.5, "chatter_warn": 900.0}) == "ok"
    assert verdicts.group_verdict(df, {"saturated_warn": 0.5}) == "chattering"
    # without max |u| the steps cannot be weighed: no chatter is called
    assert verdicts.group_verdict(df.drop(columns=["max_abs_u_window"])) == "saturated 45 %"
