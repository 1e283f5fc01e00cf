"""The float32 rollout kernel that mppidock.control.kernel32 derives from kernel.py."""

from __future__ import annotations

import ast
import os

import numba
import numpy as np
import pytest

from mppidock.control import kernel as K
from mppidock.control import kernel32

F32 = numba.types.float32


def _is_f32_call(node) -> bool:
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr == "float32" and isinstance(node.func.value, ast.Name)
            and node.func.value.id == "np")


def test_every_float_literal_of_the_generated_source_is_cast_to_float32():
    tree = ast.parse(kernel32.source())
    wrapped = {id(n.args[0]) for n in ast.walk(tree) if _is_f32_call(n) and n.args}
    floats = [n for n in ast.walk(tree)
              if isinstance(n, ast.Constant) and type(n.value) is float]
    assert floats and all(id(n) in wrapped for n in floats)
    names = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    assert "float64" not in names
    # the dynamics are the generated module's own copy, not the float64 import
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                for a in n.names}
    assert "fossen_rhs_jit" not in imported


def test_the_rewrite_keeps_the_kernels_statements():
    # the same functions, in the same order, as kernel.py (fossen_rhs added)
    ours = [n.name for n in ast.parse(kernel32.source()).body if isinstance(n, ast.FunctionDef)]
    with open(K.__file__) as f:
        theirs = [n.name for n in ast.parse(f.read()).body if isinstance(n, ast.FunctionDef)]
    assert ours == ["fossen_rhs", *theirs]


def test_load_writes_the_source_once_under_the_cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("MPPIDOCK_CACHE_DIR", str(tmp_path))
    assert kernel32.cache_dir() == tmp_path
    path = tmp_path / "kernel32_test.py"
    kernel32._write(path, "x = 1\n")
    stamp = os.stat(path).st_mtime_ns
    kernel32._write(path, "x = 1\n")  # the same text: left as it is (numba's cache key)
    assert os.stat(path).st_mtime_ns == stamp
    kernel32._write(path, "x = 2\n")
    assert path.read_text() == "x = 2\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kernel32_test.py"]  # no temp left


def test_a_failed_write_leaves_nothing(tmp_path, monkeypatch):
    def fail(*args):
        raise OSError("disk full")

    monkeypatch.setattr(kernel32.os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        kernel32._write(tmp_path / "kernel32_x.py", "x = 1\n")
    assert list(tmp_path.iterdir()) == []


def test_load_imports_the_generated_file_once():
    mod = kernel32.load()
    assert kernel32.load() is mod
    with open(mod.__file__) as f:
        assert f.read() == kernel32.source()
    assert isinstance(mod.FLAT_GRADIENT, np.float32)  # float globals rebound


@pytest.mark.parametrize("name, args", [
    ("ctg_descent", "grid, x, x, x, x, x"),
    ("stage_geodesic", "k, x, x, x, x, x, x, x, dock, grid, meta, W, Q, grid, B"),
    ("stage_paper", "k, x, x, x, x, x, x, x, dock, grid, meta, W, Q, grid, B"),
    ("terminal_cost", "k, x, x, x, x, dock, grid, meta, W, Q, grid"),
    ("_increment", "x, x, x, x, x, x, x, x, x, vec, vec, x, x, x, 0"),
    ("_hull_clearance_near", "x, x, x, x, grid, B, x"),
    ("_obs_read", "grid, x, x, x, x, x"),
    ("_clearance_level", "x, Q"),
])
def test_the_cost_and_model_pieces_compute_in_float32(name, args):
    """Called on float32 inputs, each piece returns float32 numbers only: no float64
    literal, global or int -> float conversion left to promote its arithmetic."""
    m = kernel32.load()
    f = np.float32
    env = {"k": 0, "x": f(0.5), "grid": np.ones((8, 8), f), "vec": np.ones(11, f),
           "W": tuple(f(1) for _ in range(m.N_TERMS)), "Q": tuple(f(1) for _ in range(m.N_Q)),
           "B": tuple(f(1) for _ in range(12)), "dock": tuple(f(1) for _ in range(5)),
           "meta": (f(0), f(0), f(1))}
    fn = getattr(m, name)
    fn(*eval(f"({args},)", {}, env))  # noqa: S307  (the fixed strings above)
    ret = fn.nopython_signatures[-1].return_type
    kinds = list(ret.types) if isinstance(ret, numba.types.BaseTuple) else [ret]
    floats = [t for t in kinds if isinstance(t, numba.types.Float)]
    assert floats and all(t == F32 for t in floats), (name, ret)


def test_perturb_computes_in_float32():
    """The generated perturb (the noise interpolated between knots, clamped) takes and
    gives float32 numbers."""
    m = kernel32.load()
    f = np.float32
    U = np.ones((5, 4), f)
    eps = np.ones((4, 3, 8), f)
    applied = np.empty((4, 5, 8), f)
    ctrl = np.empty(8, f)
    m.perturb(U, eps, f(0.5), f(-6), f(6), True, True, applied, ctrl, np.zeros(4, f),
              f(np.inf))
    np.testing.assert_allclose(applied[:, :, 2:], 1.5)
    args = m._perturb_free.nopython_signatures[-1].args  # sigma and the bounds
    floats = [t for t in args if isinstance(t, numba.types.Float)]
    assert len(floats) == 3 and all(t == F32 for t in floats), args
