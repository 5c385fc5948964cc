"""ctypes binding of a generated C policy (tests, evaluation, the SITL reference).

CPolicy(policy_dir) compiles DIR/policy.c with the c_runtime sources into a shared library
(-std=c99 -O2 -ffp-contract=off by default) in a build folder keyed by the sources' hash and
the flags, then calls it: obs float32 (D,) or (N, D) -> (status, act), D and M from policy.h.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np

from quadpilot.base.resources import c_runtime_dir, cache_dir
from quadpilot.sim.contract import OBS_DIM

RUNTIME = c_runtime_dir()
BATCH_SOURCE = Path(__file__).resolve().parent / "host" / "qp_batch.c"
BASE_FLAGS = ("-std=c99", "-ffp-contract=off", "-fPIC", "-shared", "-Wall", "-Wextra",
              "-Werror", "-pedantic")
DEFAULT_OPT = ("-O2",)


def runtime_sources() -> list[Path]:
    return sorted((RUNTIME / "src").glob("*.c"))


def build_shared(sources, include_dirs, *, cc: str = "gcc", cflags=DEFAULT_OPT,
                 build_dir=None) -> Path:
    """Compile sources into a shared library (cached by content and flags); its path."""
    if shutil.which(cc) is None:
        raise RuntimeError(f"C compiler {cc!r} not found")
    sources = [Path(s) for s in sources]
    key = hashlib.sha256()
    for part in [cc, *BASE_FLAGS, *cflags, *map(str, include_dirs)]:
        key.update(part.encode() + b"\0")
    headers = {
        h for d in [*include_dirs, *(s.parent for s in sources)] for h in Path(d).glob("*.h")
    }
    for src in sources + sorted(headers):
        key.update(src.read_bytes())
    out_dir = Path(build_dir or cache_dir("cpolicy")) / key.hexdigest()[:16]
    lib = out_dir / "libqp.so"
    if not lib.exists():
        out_dir.mkdir(parents=True, exist_ok=True)
        # pid too: parallel test workers (pytest -n 2) may build the same library at once
        tmp = out_dir / f".libqp.{os.getpid()}.{id(key)}.so"
        cmd = [cc, *BASE_FLAGS, *cflags, *[f"-I{d}" for d in include_dirs], "-o", str(tmp),
               *map(str, sources)]
        result = subprocess.run(cmd, capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"C build failed: {' '.join(cmd)}\n{result.stderr}")
        tmp.replace(lib)
    return lib


class CPolicy:
    """The compiled C policy of DIR (policy.c, policy.h), callable from Python."""

    def __init__(self, policy_dir, *, cc: str = "gcc", cflags=DEFAULT_OPT, build_dir=None):
        policy_dir = Path(policy_dir)
        if not (policy_dir / "policy.c").is_file():
            raise FileNotFoundError(f"{str(policy_dir)!r} has no policy.c (run quadpilot export c)")
        self.library_path = build_shared(
            [policy_dir / "policy.c", BATCH_SOURCE, *runtime_sources()],
            [policy_dir, RUNTIME / "include"], cc=cc, cflags=tuple(cflags), build_dir=build_dir)
        self.lib = ctypes.CDLL(str(self.library_path))
        f32p = np.ctypeslib.ndpointer(np.float32, flags="C_CONTIGUOUS")
        self.lib.qp_policy_batch.argtypes = [f32p, f32p,
                                             np.ctypeslib.ndpointer(np.int32, flags="C_CONTIGUOUS"),
                                             ctypes.c_size_t]
        self.lib.qp_policy_batch.restype = ctypes.c_int
        header = (policy_dir / "policy.h").read_text()
        self.obs_dim = int(re.search(r"#define QP_OBS_DIM (\d+)", header).group(1))
        self.act_dim = int(re.search(r"#define QP_ACT_DIM (\d+)", header).group(1))

    def __call__(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """(status, pwm): status () and pwm (4,) for obs (18,); (N,) and (N, 4) for (N, 18)."""
        obs = np.asarray(obs, dtype=np.float32)
        single = obs.ndim == 1
        batch = np.ascontiguousarray(obs.reshape(-1, self.obs_dim))
        pwm = np.empty((batch.shape[0], self.act_dim), dtype=np.float32)
        status = np.empty(batch.shape[0], dtype=np.int32)
        self.lib.qp_policy_batch(batch, pwm, status, batch.shape[0])
        return (status[0], pwm[0]) if single else (status, pwm)

    # The flight engine's BatchController: the C policy flies vehicles directly.
    def reset(self, n: int = 1) -> None:
        """Stateless."""

    def batch(self, obs) -> np.ndarray:
        return self(np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim))[1]


class QpState(ctypes.Structure):
    """qp_state of c_runtime/include/qp_observation.h."""
    _fields_ = [("pos_ned", ctypes.c_float * 3), ("q_wxyz", ctypes.c_float * 4),
                ("vel_frd", ctypes.c_float * 3), ("rates_frd", ctypes.c_float * 3)]


class CRuntime:
    """The c_runtime kernels and observation builder alone, for tests against the reference."""

    def __init__(self, *, cc: str = "gcc", cflags=DEFAULT_OPT, build_dir=None):
        self.library_path = build_shared(runtime_sources(), [RUNTIME / "include"], cc=cc,
                                         cflags=tuple(cflags), build_dir=build_dir)
        self.lib = ctypes.CDLL(str(self.library_path))
        self.lib.qp_sqrtf.argtypes = [ctypes.c_float]
        self.lib.qp_sqrtf.restype = ctypes.c_float

    @staticmethod
    def _ptr(a: np.ndarray):
        return a.ctypes.data_as(ctypes.c_void_p)

    def unary(self, name: str, x, threshold: float | None = None, params=()) -> np.ndarray:
        """qp_NAME(x, y, n, *params) (float32 parameters in the kernel's order)."""
        x = np.ascontiguousarray(x, dtype=np.float32)
        y = np.empty_like(x)
        if name == "softplus":
            params = (np.finfo(np.float32).max if threshold is None else threshold,)
        getattr(self.lib, f"qp_{name}")(self._ptr(x), self._ptr(y), ctypes.c_size_t(x.size),
                                        *map(ctypes.c_float, params))
        return y

    def layer_norm(self, x, gamma, beta, eps: float) -> np.ndarray:
        """qp_layer_norm over the rows of x (R, n)."""
        x = np.ascontiguousarray(x, dtype=np.float32)
        y = np.empty_like(x)
        g = np.ascontiguousarray(gamma, dtype=np.float32)
        b = None if beta is None else np.ascontiguousarray(beta, dtype=np.float32)
        self.lib.qp_layer_norm(self._ptr(x), self._ptr(y), ctypes.c_size_t(x.shape[0]),
                               ctypes.c_size_t(x.shape[1]), self._ptr(g),
                               None if b is None else self._ptr(b), ctypes.c_float(eps))
        return y

    def clip(self, x, lo: float, hi: float) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=np.float32)
        y = np.empty_like(x)
        self.lib.qp_clip(self._ptr(x), self._ptr(y), ctypes.c_size_t(x.size), ctypes.c_float(lo),
                         ctypes.c_float(hi))
        return y

    def dense(self, x, w_t, bias=None) -> np.ndarray:
        """One row x (K,) times w_t (K, M) plus bias (M,)."""
        x = np.ascontiguousarray(x, dtype=np.float32)
        w_t = np.ascontiguousarray(w_t, dtype=np.float32)
        y = np.empty(w_t.shape[1], dtype=np.float32)
        b = None if bias is None else np.ascontiguousarray(bias, dtype=np.float32)
        self.lib.qp_dense(self._ptr(x), ctypes.c_size_t(w_t.shape[0]), self._ptr(w_t),
                          ctypes.c_size_t(w_t.shape[1]), None if b is None else self._ptr(b),
                          ctypes.c_size_t(w_t.shape[1]), self._ptr(y))
        return y

    def sqrt(self, x: float) -> float:
        return self.lib.qp_sqrtf(x)

    def integrate_error(self, integral, pos_error, dt: float) -> np.ndarray:
        """One qp_integrate_error step on a copy of `integral` (3,)."""
        out = np.array(integral, dtype=np.float32)
        err = np.ascontiguousarray(pos_error, dtype=np.float32)
        self.lib.qp_integrate_error(self._ptr(out), self._ptr(err), ctypes.c_float(dt))
        return out

    def build_observation(self, pos_ned, q_wxyz, vel_frd, rates_frd, target_ned):
        """(status, obs float32 (18,)) from qp_build_observation (obs zero when status != 0)."""
        state = QpState((ctypes.c_float * 3)(*pos_ned), (ctypes.c_float * 4)(*q_wxyz),
                        (ctypes.c_float * 3)(*vel_frd), (ctypes.c_float * 3)(*rates_frd))
        target = np.ascontiguousarray(target_ned, dtype=np.float32)
        obs = np.zeros(OBS_DIM, dtype=np.float32)
        status = self.lib.qp_build_observation(
            ctypes.byref(state), self._ptr(target), self._ptr(obs)
        )
        return status, obs
