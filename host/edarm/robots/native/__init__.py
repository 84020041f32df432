"""Compiled kinematics: C sources shipped in this package, compiled at first use, loaded with ctypes.

Layout: one C file per solver (``lwa.c``, ``iik6.c``, ...) next to this loader, each including
``kin_chain.h`` (the shared serial-chain code: DH transforms, FK, geometric Jacobian, pose
errors, angle wrapping, a one-sided Jacobi SVD, solution evaluation).  ``chain.c`` exports the
chain code itself, for the tests that hold it to the numpy `SerialChain`.

Why C through ctypes (and not numba or a C extension): the project already compiles its
native code at first use with the system C compiler (the emulator's plant and the firmware
SIL library), so this adds no dependency and no build step to the wheel; a plain C ABI needs
no Python headers, so one shared library works for every Python version; and the per-call
cost that matters here (a few µs) is dominated by what the wrapper does, not by ctypes.

Build: ``load(name)`` compiles ``<name>.c`` with ``$CC`` (else cc, else gcc) into
``libedarm_kin_<name>-<hash>.so``, the hash covering every source and header here and the
flags, so an edited source rebuilds on the next load.  The library goes to ``native/build/``
in a checkout when that is writable, else (and always from an installed wheel) to a user
cache directory ($EDARM_KIN_CACHE, else $XDG_CACHE_HOME/edarm/kin, else ~/.cache/edarm/kin): an installed
wheel works the same way.  Written to a temporary file and renamed, so concurrent processes
never load a half-written library.  No compiler, or a failed compile: `NativeBuildError`
with a one-line message naming the problem.

Backends: solvers take ``backend="auto" | "native" | "numpy"``.  "auto" uses the compiled
code when it builds and the numpy code otherwise (``EDARM_KIN_NATIVE=0`` forces numpy);
"native" raises `NativeBuildError` instead of falling back.  `backend_note()` says which one
"auto" picks and why, for the bench's output.
"""

from __future__ import annotations

import ctypes
import os
import pathlib
import threading

import numpy as np

import edarm_native_build as native_build
from edarm_native_build import NativeBuildError

from ..chain import IKSolution

NATIVE_DIR = pathlib.Path(__file__).resolve().parent
# host/edarm/robots/native in a checkout (pyproject.toml at the top); site-packages otherwise.
IN_CHECKOUT = (NATIVE_DIR.parents[3] / "pyproject.toml").exists() and NATIVE_DIR.parents[2].name == "host"
# No -ffast-math or -march: the compiled solvers must give the numpy solvers' answers, and a
# cached library may be loaded on another CPU of the same architecture.
CFLAGS = ("-std=c99", "-O2", "-fno-math-errno", "-fPIC", "-shared", "-Wall", "-Wextra")
BACKENDS = ("auto", "native", "numpy")
MAX_JOINTS = 8  # KIN_MAX_JOINTS in kin_chain.h


def user_cache_dir() -> pathlib.Path:
    return native_build.user_cache_dir("EDARM_KIN_CACHE", "edarm", "kin")


def _build_dir() -> pathlib.Path:
    candidates = [user_cache_dir()]
    if IN_CHECKOUT and not os.environ.get("EDARM_KIN_CACHE"):
        candidates.insert(0, NATIVE_DIR / "build")
    return native_build.writable_dir(candidates, "the compiled kinematics", "EDARM_KIN_CACHE")


def source_path(name: str) -> pathlib.Path:
    src = NATIVE_DIR / f"{name}.c"
    if not src.exists():
        raise NativeBuildError(f"no compiled-kinematics source {src.name} in {NATIVE_DIR}: reinstall edarm")
    return src


def library_path(name: str) -> pathlib.Path:
    """Build `<name>.c` if its library is missing or stale; return the library's path."""
    src = source_path(name)
    key = native_build.digest((src, *sorted(NATIVE_DIR.glob("*.h"))), CFLAGS)

    def build(_work: pathlib.Path, output: pathlib.Path) -> None:
        cc = native_build.find_tool(
            ("cc", "gcc"),
            "CC",
            "the compiled kinematics need a C compiler: install gcc (Debian: apt-get install gcc), "
            "or set EDARM_KIN_NATIVE=0 to use the numpy solvers",
        )
        native_build.run_step(
            [cc, *CFLAGS, f"-I{NATIVE_DIR}", str(src), "-o", str(output), "-lm"], f"compiling {src.name} failed"
        )

    return native_build.build_library(_build_dir(), f"libedarm_kin_{name}", key, build)


_libs: dict[str, ctypes.CDLL] = {}
_errors: dict[str, str] = {}
_lock = threading.Lock()


def load(name: str) -> ctypes.CDLL:
    """The compiled library of `<name>.c` (built on first use, then cached per process)."""
    with _lock:
        lib = _libs.get(name)
        if lib is None:
            try:
                lib = ctypes.CDLL(str(library_path(name)))
            except OSError as exc:
                raise NativeBuildError(f"loading the compiled {name} kinematics failed: {exc}") from exc
            _libs[name] = lib
        return lib


def available(name: str) -> tuple[bool, str]:
    """(True, "") when `<name>.c` builds and loads, else (False, one-line reason); the
    outcome is remembered for the process."""
    if name in _libs:
        return True, ""
    if name in _errors:
        return False, _errors[name]
    try:
        load(name)
        return True, ""
    except NativeBuildError as exc:
        _errors[name] = str(exc)
        return False, str(exc)


def resolve_backend(backend: str, name: str) -> str:
    """ "native" or "numpy" for a solver asked for `backend`, whose C file is `<name>.c`."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, not {backend!r}")
    if backend == "numpy":
        return "numpy"
    if backend == "native":
        load(name)  # raises NativeBuildError with the reason
        return "native"
    if os.environ.get("EDARM_KIN_NATIVE", "").strip() == "0":
        return "numpy"
    return "native" if available(name)[0] else "numpy"


def backend_note(name: str = "chain") -> str:
    """What backend "auto" picks, in words (for `edarm kin bench`)."""
    if os.environ.get("EDARM_KIN_NATIVE", "").strip() == "0":
        return "numpy (EDARM_KIN_NATIVE=0)"
    ok, why = available(name)
    return "compiled C (ctypes)" if ok else f"numpy (compiled code unavailable: {why})"


def bind(lib: ctypes.CDLL, symbol: str, restype, *argtypes):
    """Declare a C function's prototype and return it."""
    fn = getattr(lib, symbol)
    fn.restype = restype
    fn.argtypes = list(argtypes)
    return fn


def address(array: np.ndarray) -> int:
    """Address of a C-contiguous float64/int32 array's data (for c_void_p arguments)."""
    if not array.flags.c_contiguous:
        raise ValueError("native kinematics: arrays passed to C must be C-contiguous")
    return array.__array_interface__["data"][0]


# ---------------------------------------------------------------------- the chain description
class KinChain(ctypes.Structure):
    """Mirror of `kin_chain` in kin_chain.h: a SerialChain as C sees it (row-major 4×4s)."""

    _fields_ = [
        ("n", ctypes.c_int),
        ("modified", ctypes.c_int),
        ("prismatic", ctypes.c_int * MAX_JOINTS),
        ("a", ctypes.c_double * MAX_JOINTS),
        ("alpha", ctypes.c_double * MAX_JOINTS),
        ("d", ctypes.c_double * MAX_JOINTS),
        ("offset", ctypes.c_double * MAX_JOINTS),
        ("ca", ctypes.c_double * MAX_JOINTS),
        ("sa", ctypes.c_double * MAX_JOINTS),
        ("qlo", ctypes.c_double * MAX_JOINTS),
        ("qhi", ctypes.c_double * MAX_JOINTS),
        ("base", ctypes.c_double * 16),
        ("tool", ctypes.c_double * 16),
        ("base_is_identity", ctypes.c_int),
        ("tool_is_identity", ctypes.c_int),
    ]


def kin_chain(chain) -> KinChain:
    """The C description of a `SerialChain` (cos/sin of α taken with numpy, as the numpy
    chain does, so both compute from the same numbers)."""
    if chain.n > MAX_JOINTS:
        raise ValueError(f"native kinematics: at most {MAX_JOINTS} joints, {chain.name} has {chain.n}")
    c = KinChain()
    c.n = chain.n
    c.modified = 1 if chain.convention == "modified" else 0
    ca, sa = np.cos(chain._alpha), np.sin(chain._alpha)
    for i in range(chain.n):
        c.prismatic[i] = int(chain._prismatic[i])
        c.a[i], c.alpha[i], c.d[i], c.offset[i] = chain._a[i], chain._alpha[i], chain._d[i], chain._offset[i]
        c.ca[i], c.sa[i] = ca[i], sa[i]
        c.qlo[i], c.qhi[i] = chain.qlim[i]
    for k, v in enumerate(np.asarray(chain.base, dtype=float).reshape(16)):
        c.base[k] = v
    for k, v in enumerate(np.asarray(chain.tool, dtype=float).reshape(16)):
        c.tool[k] = v
    c.base_is_identity = int(np.array_equal(chain.base, np.eye(4)))
    c.tool_is_identity = int(np.array_equal(chain.tool, np.eye(4)))
    return c


SOLUTION_EXTRA = 5  # per solution after q: within_limits, sigma_min, manipulability, ep, eo


def solutions_from_buffer(buf: np.ndarray, count: int, n: int) -> list:
    """IKSolution objects from `count` rows of a C solution buffer (stride n + 5)."""
    if not count:
        return []
    Q = buf[:count, :n].copy()  # one array; each solution's q is a row of it
    return [IKSolution(q, row[0] != 0.0, row[1], row[2], row[3], row[4]) for q, row in zip(Q, buf[:count, n:].tolist())]


class ChainLib:
    """The exported chain code (chain.c) bound for one SerialChain: FK, Jacobian, singular
    values and solution evaluation, one pose per call or over a batch."""

    def __init__(self, chain):
        lib = load("chain")
        vp, i = ctypes.c_void_p, ctypes.c_int
        self.chain = chain
        self._c = kin_chain(chain)
        self._cp = ctypes.byref(self._c)
        self._fk = bind(lib, "kin_export_fk", None, vp, vp, i, vp)
        self._fkj = bind(lib, "kin_export_fk_jacobian", None, vp, vp, i, vp, vp)
        self._sv = bind(lib, "kin_export_singular_values", None, vp, i, i, i, vp)
        self._eval = bind(
            lib, "kin_export_evaluate", i, vp, vp, i, vp, ctypes.c_double, ctypes.c_double, ctypes.c_double, vp
        )
        self._newton = bind(
            lib, "kin_export_newton", None, vp, vp, vp, i, ctypes.c_double, i, ctypes.c_double, vp, vp, vp
        )
        self._lock = threading.Lock()
        n = chain.n
        self._T1, self._q1 = np.zeros((4, 4)), np.zeros(n)
        self._out1, self._ok1, self._it1 = (
            np.zeros((1, n + SOLUTION_EXTRA)),
            np.zeros(1, np.int32),
            np.zeros(1, np.int32),
        )
        self._one = tuple(address(a) for a in (self._T1, self._q1))
        self._one_out = tuple(address(a) for a in (self._out1, self._ok1, self._it1))

    def fk(self, Q) -> np.ndarray:
        Q = np.ascontiguousarray(Q, dtype=float)
        batch = Q.reshape(-1, self.chain.n)
        out = np.empty((len(batch), 4, 4))
        self._fk(self._cp, address(batch), len(batch), address(out))
        return out.reshape(Q.shape[:-1] + (4, 4))

    def fk_jacobian(self, Q):
        Q = np.ascontiguousarray(Q, dtype=float)
        batch = Q.reshape(-1, self.chain.n)
        T = np.empty((len(batch), 4, 4))
        J = np.empty((len(batch), 6, self.chain.n))
        self._fkj(self._cp, address(batch), len(batch), address(T), address(J))
        return T.reshape(Q.shape[:-1] + (4, 4)), J.reshape(Q.shape[:-1] + (6, self.chain.n))

    def singular_values(self, J) -> np.ndarray:
        J = np.ascontiguousarray(J, dtype=float)
        m, n = J.shape[-2:]
        batch = J.reshape(-1, m, n)
        out = np.empty((len(batch), min(m, n)))
        self._sv(address(batch), len(batch), m, n, address(out))
        return out.reshape(J.shape[:-2] + (min(m, n),))

    def newton(self, T, q_seed, tol=1e-5, max_iter=100, step_limit=0.5):
        """`chain.newton_ik` (no damping) from one seed, then `evaluate_solutions` of its answer
        with tol: (solutions (0 or 1), iterations)."""
        with self._lock:
            self._T1[...] = T
            self._q1[:] = q_seed
            self._newton(self._cp, *self._one, 1, tol, max_iter, step_limit, *self._one_out)
            sols = solutions_from_buffer(self._out1, int(self._ok1[0]), self.chain.n)
            return sols, int(self._it1[0])

    def evaluate(self, qs, target, tol_position=1e-6, tol_orientation=1e-6, dedupe_tol=1e-6) -> list:
        """`chain.evaluate_solutions` in C: same filter, order, dedupe and figures."""
        qs = np.ascontiguousarray(qs, dtype=float).reshape(-1, self.chain.n)
        target = np.ascontiguousarray(target, dtype=float)
        buf = np.empty((max(len(qs), 1), self.chain.n + SOLUTION_EXTRA))
        count = self._eval(
            self._cp, address(qs), len(qs), address(target), tol_position, tol_orientation, dedupe_tol, address(buf)
        )
        return solutions_from_buffer(buf, count, self.chain.n)
