"""The rollout kernel computed in 32-bit floats (``MPPIConfig.precision = "float32"``).

Not a second implementation: :func:`load` derives this module's code from
:mod:`mppidock.control.kernel`'s source (and :func:`mppidock.vessel.model.fossen_rhs`'s, the
dynamics it inlines) by a fixed rewrite of its syntax tree, so that numba types every value
of a call whose arrays are float32 as float32 (numba types a Python float literal, and a
module-level float, as float64, and float32 op float64 is float64, which would turn the
rewritten kernel back into float64 arithmetic at every literal):

- every float literal ``c`` becomes ``np.float32(c)``, as do ``math.inf`` and ``math.pi``;
- ``np.float64`` becomes ``np.float32`` (the kernel spells its int -> float conversions with
  it, e.g. ``np.float64(i)``: at float64 the same conversion as the implicit one);
- an int literal divided by or into (``x / 4``) becomes ``np.float32(4)``;
- ``np.empty(n)`` and ``np.zeros(n)`` (the kernel's scratch) become float32 arrays;
- the module's float globals (among them those it imports, e.g. ``FLAT_GRADIENT``) are
  rebound as float32 after its imports.

The operations, their order and the algorithm stay kernel.py's, statement for statement.
The generated source is written once, atomically
(temporary name, then rename), to ``kernel32_<hash>.py`` under :func:`cache_dir`, named by a
hash of its text, so that numba can cache its compiled code beside it like any module's and
every process of a campaign loads the same file. docs/mppi.md ("Precision") gives the
tolerance it keeps against float64 and what it gains.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import inspect
import os
import sys
import tempfile
from pathlib import Path
from types import ModuleType

_MODULE: ModuleType | None = None

# the rebinding of float globals, inserted after the generated module's imports
_REBIND = ("globals().update({_k: np.float32(_v) for _k, _v in list(globals().items()) "
           "if type(_v) is float})")


def _f32(node: ast.expr) -> ast.Call:
    call = ast.Call(ast.Attribute(ast.Name("np", ast.Load()), "float32", ast.Load()), [node], [])
    return ast.copy_location(call, node)


class _ToFloat32(ast.NodeTransformer):
    """The rewrite the module docstring lists."""

    def visit_Constant(self, node: ast.Constant) -> ast.expr:
        return _f32(node) if type(node.value) is float else node

    def visit_Attribute(self, node: ast.Attribute) -> ast.expr:
        self.generic_visit(node)
        if isinstance(node.value, ast.Name):
            if node.value.id == "math" and node.attr in ("inf", "pi"):
                return _f32(node)
            if node.value.id == "np" and node.attr == "float64":
                node.attr = "float32"
        return node

    def visit_BinOp(self, node: ast.BinOp) -> ast.expr:
        self.generic_visit(node)
        if isinstance(node.op, ast.Div):  # x / 4: a float result, whatever x is
            for side in ("left", "right"):
                c = getattr(node, side)
                if isinstance(c, ast.Constant) and type(c.value) is int:
                    setattr(node, side, _f32(c))
        return node

    def visit_Call(self, node: ast.Call) -> ast.expr:
        self.generic_visit(node)
        f = node.func
        if (isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "np"
                and f.attr in ("empty", "zeros") and len(node.args) == 1 and not node.keywords):
            node.keywords = [ast.keyword("dtype", ast.Attribute(ast.Name("np", ast.Load()),
                                                               "float32", ast.Load()))]
        return node


def source() -> str:
    """The generated module's source: kernel.py's, rewritten, with its own float32 copy of
    the dynamics in place of the import of ``fossen_rhs_jit``."""
    from mppidock.control import kernel
    from mppidock.vessel import model

    tree = ast.parse(inspect.getsource(kernel))
    rhs = ast.parse(inspect.getsource(model.fossen_rhs)).body[0]
    # the model's index constants the dynamics read (P_*, W_*), as plain ints
    names = sorted({n.id for n in ast.walk(rhs) if isinstance(n, ast.Name)
                    and type(getattr(model, n.id, None)) is int})
    body: list[ast.stmt] = []
    last_import = 0
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module == "mppidock.vessel.model":
            node = ast.ImportFrom("mppidock.vessel.model", [ast.alias(n) for n in names], 0)
        body.append(node)
        if isinstance(node, ast.Import | ast.ImportFrom):
            last_import = len(body)
    jit = ast.parse("fossen_rhs_jit = numba.njit(cache=True, error_model='numpy', "
                    "inline='always')(fossen_rhs)").body
    body[last_import:last_import] = [rhs, *jit, ast.parse(_REBIND).body[0]]
    tree.body = body
    tree = ast.fix_missing_locations(_ToFloat32().visit(tree))
    header = "# Generated by mppidock.control.kernel32 from mppidock/control/kernel.py.\n"
    return header + ast.unparse(tree) + "\n"


def cache_dir() -> Path:
    """Where the generated module is written: ``$MPPIDOCK_CACHE_DIR`` when set, else the
    package's own ``control/__pycache__`` when writable (where Python and numba cache this
    package's code), else ``$XDG_CACHE_HOME/mppidock`` (``~/.cache/mppidock``), else the
    temporary directory."""
    env = os.environ.get("MPPIDOCK_CACHE_DIR")
    candidates = [Path(env)] if env else []
    candidates.append(Path(__file__).parent / "__pycache__")
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    candidates += [Path(xdg) / "mppidock", Path(tempfile.gettempdir()) / "mppidock"]
    for d in candidates:
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(d, os.W_OK):
            return d
    raise OSError(f"no writable directory for the float32 kernel among {candidates}")


def _write(path: Path, text: str) -> None:
    """``text`` to ``path`` unless it holds it already (its modification time, numba's cache
    key, then stays), through a temporary name and a rename."""
    if path.exists() and path.read_text() == text:
        return
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load() -> ModuleType:
    """The float32 kernel module (generated and imported on first use, once per process)."""
    global _MODULE
    if _MODULE is None:
        text = source()
        digest = hashlib.sha256(text.encode()).hexdigest()[:16]
        name = f"kernel32_{digest}"
        path = cache_dir() / f"{name}.py"
        _write(path, text)
        spec = importlib.util.spec_from_file_location(f"mppidock.control._{name}", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[spec.name]
            raise
        _MODULE = module
    return _MODULE
