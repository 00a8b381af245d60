"""The building blocks inlined into the kernels (``inline="always"``) keep their exact IEEE arithmetic.

Why it matters: Numba inlines such a function into its caller's IR, where the caller's flags apply. The motor's d-q
chain and the rollout's helpers are inlined for speed (a call passing the constants, which hold an array, cost
~60 ns per ratio of the free-ratio search: 4.4x the whole inlined evaluation); inlined into a ``fastmath`` kernel
they could be reassociated or contracted, and the tables would no longer be the NumPy twins' numbers bit for bit.
So no ``fastmath`` function may call an inlined one directly (a separately compiled callee in between keeps its own
flags). Helpers written as parts of a ``fastmath`` loop are inlined there on purpose and carry no ``JIT``.
"""

import ast
from pathlib import Path

import dp_hev

PACKAGE = Path(dp_hev.__file__).resolve().parent


def _decorator_keywords(fn: ast.FunctionDef) -> set[str]:
    out = set()
    for d in fn.decorator_list:
        if isinstance(d, ast.Call) and getattr(d.func, "id", getattr(d.func, "attr", None)) == "njit":
            for kw in d.keywords:
                if kw.arg == "inline" and isinstance(kw.value, ast.Constant) and kw.value.value == "always":
                    out.add("inline")
                elif kw.arg is None and getattr(kw.value, "id", None) == "JIT":
                    out.add("exact")
                elif kw.arg == "fastmath":
                    out.add("fastmath")
    return out


def fastmath_calls_to_inlined(sources: dict[str, str]) -> list[str]:
    """``"module.caller -> callee"`` for every ``fastmath`` function calling, by name, an exact building block
    (``**JIT``) that is inlined (``inline="always"``). Helpers written as parts of a ``fastmath`` loop (inlined,
    without ``JIT``: :func:`dp_hev.dp.bellman._successor_value`) are their callers' code and not counted."""
    inlined, fast = set(), []
    for name, text in sources.items():
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef):
                kws = _decorator_keywords(node)
                if {"inline", "exact"} <= kws:
                    inlined.add(node.name)
                if "fastmath" in kws:
                    fast.append((name, node))
    found = []
    for name, fn in fast:
        for call in ast.walk(fn):
            if isinstance(call, ast.Call):
                callee = getattr(call.func, "id", getattr(call.func, "attr", None))
                if callee in inlined:
                    found.append(f"{name}.{fn.name} -> {callee}")
    return found


def test_no_fastmath_kernel_calls_an_inlined_building_block():
    sources = {str(p.relative_to(PACKAGE)): p.read_text() for p in PACKAGE.rglob("*.py")}
    assert fastmath_calls_to_inlined(sources) == []
    # and the inlining this guards is there (the d-q chain, the rollout's helpers)
    text = (PACKAGE / "model" / "powertrain.py").read_text()
    assert '@njit(inline="always", **JIT)\ndef dc_power_interval(' in text


def test_the_check_finds_a_fastmath_caller():
    bad = {"m.py": ('@njit(inline="always", **JIT)\ndef blend(a, b):\n    return a * b + 1.0\n\n'
                    '@njit(inline="always")\ndef part(a, b):\n    return a * b + 1.0\n\n'
                    '@njit(cache=True, fastmath=FASTMATH)\ndef kernel(x):\n    return blend(x, x) + part(x, x)\n')}
    assert fastmath_calls_to_inlined(bad) == ["m.py.kernel -> blend"]
