"""Hostile sweep files: (name, the file's text or a table of changes to a valid spec, the key named).

The valid spec varies theta[0] of ``base.toml`` (the corpus' base scenario, beside the spec).
"""

from __future__ import annotations

DROP = object()

SPEC = {
    "base": "base.toml",
    "runs": 4,
    "axes": {"plant.theta[0]": {"distribution": "uniform", "low": 0.2, "high": 0.4}},
}
BIG_GRID = {f"plant.theta[{i}]": [0.1 + 0.001 * k for k in range(400)] for i in range(3)}
BIG_GRID["laws.proposed.gamma"] = [1.0 + k for k in range(400)]

SWEEPS: dict[str, tuple[dict | str | bytes, str]] = {
    "binary spec": (b"\x00\x01\x02\xff\xfe binary", ""),
    "not utf-8 spec": (b"base = '\xff\xfe'", ""),
    "empty spec": ("", "base"),
    "malformed spec": ("base = ", ""),
    "deeply nested spec": ("a = " + "[" * 50_000, ""),
    "unknown key": ({"set": {"run": 3}}, "run"),
    "base missing": ({"set": {"base": DROP}}, "base"),
    "base a number": ({"set": {"base": 3}}, "base"),
    "base does not exist": ({"set": {"base": "nowhere.toml"}}, "base"),
    "base /dev/zero": ({"set": {"base": "/dev/zero"}}, "base"),
    "base a folder": ({"set": {"base": "."}}, "base"),
    "base a bad scenario": ({"set": {"base": "bad.toml"}}, "base"),
    "axes missing": ({"set": {"axes": DROP}}, "axes"),
    "axes empty": ({"set": {"axes": {}}}, "axes"),
    "axes a list": ({"set": {"axes": [1, 2]}}, "axes"),
    "axis unknown path": ({"set": {"axes": {"plant.mass": [1.0, 2.0]}}}, "plant.mass"),
    "axis index out of range": ({"set": {"axes": {"plant.theta[7]": [1.0]}}}, "plant.theta[7]"),
    "axis empty grid": ({"set": {"axes": {"plant.theta[0]": []}}}, "plant.theta[0]"),
    "axis text values": ({"set": {"axes": {"plant.theta[0]": ["a", "b"]}}}, "plant.theta[0]"),
    "axis boolean values": ({"set": {"axes": {"plant.theta[0]": [True, False]}}}, "plant.theta[0]"),
    "axis infinite value": ({"set": {"axes": {"plant.theta[0]": [float("inf")]}}}, "plant.theta[0]"),
    "axis unknown distribution": ({"set": {"axes": {"plant.theta[0]": {"distribution": "cauchy"}}}}, "plant.theta[0]"),
    "axis low above high": (
        {"set": {"axes": {"plant.theta[0]": {"distribution": "uniform", "low": 1.0, "high": 0.0}}}},
        "plant.theta[0]",
    ),
    "axis text bound": (
        {"set": {"axes": {"plant.theta[0]": {"distribution": "uniform", "low": "0", "high": 1.0}}}},
        "plant.theta[0]",
    ),
    "axis unknown law setting": ({"set": {"axes": {"laws.proposed.gama": [1.0]}}}, "laws.proposed.gama"),
    "axis unknown law label": ({"set": {"axes": {"laws.nobody.gamma": [1.0]}}}, "laws.nobody.gamma"),
    "runs 1e15": ({"set": {"runs": 10**15}}, "runs"),
    "runs negative": ({"set": {"runs": -1}}, "runs"),
    "runs text": ({"set": {"runs": "a"}}, "runs"),
    "runs boolean": ({"set": {"runs": True}}, "runs"),
    "runs float": ({"set": {"runs": 4.0}}, "runs"),
    "runs beyond 64 bits": ({"set": {"runs": 2**70}}, "runs"),
    "runs missing with a distribution": ({"set": {"runs": DROP}}, "runs"),
    "grid of 2.6e10 points": ({"set": {"runs": DROP, "axes": BIG_GRID}}, "runs"),
    "seed text": ({"set": {"seed": "a"}}, "seed"),
    "seed negative": ({"set": {"seed": -5}}, "seed"),
    "trace_every beyond 64 bits": ({"set": {"trace_every": 2**70}}, "trace_every"),
    "trace_every negative": ({"set": {"trace_every": -1}}, "trace_every"),
    "trace of every step of many runs": ({"set": {"trace_every": 1, "runs": 100_000}}, "trace_every"),
    "chunk_size zero": ({"set": {"chunk_size": 0}}, "chunk_size"),
    "chunk_size text": ({"set": {"chunk_size": "big"}}, "chunk_size"),
    "metrics unknown": ({"set": {"metrics": ["iae_e9"]}}, "metrics"),
    "metrics a text": ({"set": {"metrics": "iae_e1"}}, "metrics"),
    "metrics empty": ({"set": {"metrics": []}}, "metrics"),
    "laws unknown label": ({"set": {"laws": ["nobody"]}}, "laws"),
    "laws empty": ({"set": {"laws": []}}, "laws"),
    "laws a text": ({"set": {"laws": "proposed"}}, "laws"),
    "figures text": ({"set": {"figures": "yes"}}, "figures"),
}
