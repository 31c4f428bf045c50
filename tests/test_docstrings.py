"""Every public name has a numpydoc docstring whose Parameters match its signature.

The public names are ``adaptcomp.__all__`` and ``adaptcomp.laws.__all__`` (python-control's
docstrings_test does the same with numpydoc.docscrape).  For a class the signature is its
``__init__``'s; ``a, b : float`` documents both a and b; ``*args`` and ``**kwargs`` are written so.
"""

import inspect

import pytest
from numpydoc.docscrape import NumpyDocString

import adaptcomp as ac


def public():
    for module, names in ((ac, ac.__all__), (ac.laws, ac.laws.__all__)):
        for name in names:
            obj = getattr(module, name)
            if inspect.isclass(obj) or inspect.isfunction(obj):
                yield f"{module.__name__}.{name}", obj


def documented(doc: NumpyDocString) -> list[str]:
    out = []
    for p in doc["Parameters"]:
        out += [n.strip() for n in p.name.split(",")]
    return out


def signature_names(obj) -> list[str]:
    fn = obj.__init__ if inspect.isclass(obj) else obj
    names = []
    for p in inspect.signature(fn).parameters.values():
        if p.name == "self":
            continue
        prefix = {p.VAR_POSITIONAL: "*", p.VAR_KEYWORD: "**"}.get(p.kind, "")
        names.append(prefix + p.name)
    return names


@pytest.mark.parametrize("name, obj", list(public()), ids=[n for n, _ in public()])
def test_public_name_has_a_numpydoc_docstring_matching_its_signature(name, obj):
    assert obj.__doc__ and obj.__doc__.strip(), f"{name} has no docstring"
    doc = NumpyDocString(inspect.getdoc(obj))
    assert doc["Summary"], f"{name}: the docstring has no summary line"
    expected = signature_names(obj)
    if inspect.isclass(obj) and obj.__init__ is object.__init__:
        expected = []
    assert documented(doc) == expected, f"{name}: Parameters {documented(doc)} != signature {expected}"
