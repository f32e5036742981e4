"""The compiled-function cache and the evaluation tiers: a compiled Function gives the virtual machine's
numbers, and a tier switches to it only once the evaluation count reaches its threshold."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from workbench.core import compiled
from workbench.core.compiled import TieredFunction, compile_function, compiler_available

needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler")


def _sample_function() -> ca.Function:
    """A small nonlinear map with the operations of the models (trigonometry, sqrt, branches)."""
    x = ca.SX.sym("x", 3)
    y = ca.vertcat(
        ca.sin(x[0]) * ca.exp(-(x[1] ** 2)), ca.sqrt(1 + x[2] ** 2), ca.if_else(x[0] > 0, x[1], -x[2])
    )
    return ca.Function("sample", [x], [y / ca.norm_2(y + 1)])


@needs_cc
def test_compiled_function_gives_the_virtual_machine_numbers(tmp_path, monkeypatch, rng):
    monkeypatch.setenv("MAGLEV_WORKBENCH_CACHE", str(tmp_path))
    f = _sample_function()
    X = rng.normal(size=(3, 200))
    vm = np.array(f.map(200)(X))
    for flags in (compiled.DEFAULT_FLAGS, compiled.TIER_UP_FLAGS):
        c = compile_function(f, flags)
        np.testing.assert_array_equal(np.array(c.map(200)(X)), vm)
    assert len(list(tmp_path.glob("sample_*.so"))) == 2  # one library per flag set


@needs_cc
def test_tier_switches_at_the_threshold(tmp_path, monkeypatch):
    monkeypatch.setenv("MAGLEV_WORKBENCH_CACHE", str(tmp_path))
    f = _sample_function()
    tier = TieredFunction(f, threshold=100)
    assert tier.for_evaluations(60) is f and tier.vm_evaluations == 60
    assert tier.for_evaluations(39) is f and tier.vm_evaluations == 99
    c = tier.for_evaluations(1)  # the 100th evaluation: compiled
    assert c is not f and tier.compiled is c
    assert tier.for_evaluations(10**6) is c and tier.vm_evaluations == 99


def test_tier_stays_on_the_virtual_machine_without_a_compiler(monkeypatch):
    monkeypatch.setattr(compiled, "compiler_available", lambda: False)
    f = _sample_function()
    tier = TieredFunction(f, threshold=1)
    assert tier.for_evaluations(5) is f and tier.compiled is None


def test_default_threshold_is_read_when_the_tier_is_made(monkeypatch):
    monkeypatch.setattr(compiled, "TIER_UP_EVALUATIONS", 7)
    assert TieredFunction(_sample_function()).threshold == 7
