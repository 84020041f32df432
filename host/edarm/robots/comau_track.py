"""COMAU SMART-3 S on a sliding track (Caccavale, Chiacchio, Chiaverini 1995; docs/references.md#comau-clik): two-stage closed-loop inverse kinematics.

Chain: paper Table I (standard DH), joint 1 the prismatic track. Joint limits are not in
the paper: the track range and the ±π revolute ranges below are assumptions.

Stage 1, inner joints q_p = (q1..q5): task x_p = (p', aᵀz5) with p' = p − d7·a the
intersection of axes 6 and 7 and aᵀz5 = cos α6 = 0 the geometric constraint (the joint-6
axis must be perpendicular to the approach vector). Velocity law
    q̇_p = J_p#(ẋ_pd + K_p e_p − ε)  [+ k_c (I − J_p# J_p) J_cᵀ e_c  with a constraint task]
with J_p# the damped least-squares inverse, damping from the smallest singular value:
λ² = (1 − (σmin/ε_sing)²) λmax² inside the singular region σmin < ε_sing, else 0.
Stage 2, outer joints q_o = (q6, q7): q̇_o = k_o (J_sᵀ s_d + J_aᵀ a_d) (Jacobian transpose).
Joint positions come from Euler integration of the velocities.

Point-to-point solving (`solve_batch`, `solve`) runs compiled (native/comau_track.c, built
on first use and loaded with ctypes by `edarm.robots.native`) when a C compiler is
available, else in numpy; both follow the same steps, stop test and restart samples, and
the tests compare them.  Compiled because one 7-joint iteration is a few hundred flops,
where numpy's per-call overhead was the whole cost.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math

import numpy as np

from .chain import DHLink, IKResult, IKSolution, SerialChain, evaluate_solutions, pose_error, wrap_angle
from . import native

PI = math.pi
D7 = 0.103
TRACK_RANGE = (0.0, 2.1)  # assumed: the paper calls 1.05 m "the centre of the track"


# Paper Table I, standard DH: (a, alpha, d, theta) with q1 = d1 (track) and q2..q7 = θ.
def make_chain() -> SerialChain:
    r = (-PI, PI)
    links = [
        DHLink(0.0, -PI / 2, 0.0, 0.0, kind="prismatic", qlim=TRACK_RANGE),
        DHLink(0.15, -PI / 2, 0.85, 0.0, qlim=r),
        DHLink(0.61, 0.0, 0.0, 0.0, qlim=r),
        DHLink(0.11, -PI / 2, 0.0, 0.0, qlim=r),
        DHLink(0.0, PI / 2, 0.61, 0.0, qlim=r),
        DHLink(0.0, -PI / 2, -0.113, 0.0, qlim=r),
        DHLink(0.0, 0.0, D7, 0.0, qlim=r),
    ]
    return SerialChain(links, "standard", name="comau_track")


@dataclasses.dataclass
class ClikGains:
    """Paper gains: K_p = 1000·I, k_o = 500, k_c = 5; ε_sing and λmax are not printed
    (assumed). dt: the paper runs at 2 ms, where forward Euler with K_p·dt = 2 sits on the
    stability boundary, so the simulation uses 1 ms (K_p·dt = 1)."""

    Kp: float = 1000.0
    ko: float = 500.0
    kc: float = 5.0
    epsilon: float = 0.04
    lambda_max: float = 0.04
    dt: float = 1e-3


def batched_dls(J, epsilon, lambda_max):
    """Damped pseudo-inverse of a batch (..., m, n); returns (J#, σmin, λ)."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    smin = s[..., -1]
    if lambda_max > 0:
        lam2 = np.where(smin < epsilon, (1.0 - (smin / epsilon) ** 2) * lambda_max**2, 0.0)
    else:
        lam2 = np.zeros_like(smin)
    denom = s**2 + lam2[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = np.where(denom > 1e-300, s / denom, 0.0)
    Jd = np.swapaxes(Vt, -1, -2) @ (gain[..., :, None] * np.swapaxes(U, -1, -2))
    return Jd, smin, np.sqrt(lam2)


# ---------------------------------------------------------------------- restart samples
_GOLDEN = 0x9E3779B97F4A7C15
_M64 = (1 << 64) - 1


def _mix64(z):
    """SplitMix64's finaliser on uint64 arrays (wrapping arithmetic, as the C code)."""
    z = np.asarray(z, dtype=np.uint64)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def seed_key(seed: int) -> int:
    """The generator key of a user seed: SplitMix64's finaliser of the seed (Python ints)."""
    z = int(seed) & _M64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _M64
    return z ^ (z >> 31)


def restart_samples(qlim, key: int, poses, attempt: int) -> np.ndarray:
    """Restart joints (len(poses), 7) of attempt ≥ 1: uniform in the limits from a counter-based
    generator keyed by (seed, pose index, attempt, joint), so a pose's restarts do not depend
    on which other poses are in the batch or still unsolved (the C code draws the same)."""
    k = np.asarray(poses, dtype=np.uint64)[:, None]
    j = np.arange(qlim.shape[0], dtype=np.uint64)[None, :]
    counter = (k * np.uint64(256) + np.uint64(attempt)) * np.uint64(8) + j
    with np.errstate(over="ignore"):
        z = _mix64(np.uint64(key) + counter * np.uint64(_GOLDEN))
    u = (z >> np.uint64(11)).astype(float) * (1.0 / 9007199254740992.0)
    return qlim[:, 0] + u * (qlim[:, 1] - qlim[:, 0])


class _Params(ctypes.Structure):
    """Mirror of ComauClikParams in native/comau_track.c."""

    _fields_ = [
        ("d7", ctypes.c_double),
        ("Kp", ctypes.c_double),
        ("ko", ctypes.c_double),
        ("kc", ctypes.c_double),
        ("epsilon", ctypes.c_double),
        ("lambda_max", ctypes.c_double),
        ("dt", ctypes.c_double),
        ("tol", ctypes.c_double),
        ("max_iter", ctypes.c_int),
        ("restarts", ctypes.c_int),
        ("stall_iter", ctypes.c_int),
        ("centre_track", ctypes.c_int),
    ]


_native = None


def native_library():
    """The compiled CLIK (built on first use), or raises NativeBuildError."""
    global _native
    if _native is None:
        lib = native.load("comau_track")
        vp, L, i = ctypes.c_void_p, ctypes.c_long, ctypes.c_int
        native.bind(lib, "comau_clik_solve", i, vp, vp, L, vp, vp, ctypes.c_ulonglong, vp, vp, vp)
        native.bind(lib, "comau_clik_step", i, vp, vp, vp, vp, i, ctypes.c_double, vp, vp)
        native.bind(lib, "comau_clik_evaluate", i, vp, vp, vp, ctypes.c_double, vp)
        native.bind(lib, "comau_clik_mix64", ctypes.c_ulonglong, ctypes.c_ulonglong)
        _native = lib
    return _native


def native_available() -> bool:
    return native.available("comau_track")[0]


class ComauTrackClik:
    """Two-stage CLIK for the 7-joint arm on its track, vectorised over a leading batch."""

    name = "two-stage-clik-dls"

    def __init__(self, gains: ClikGains | None = None, backend: str = "auto"):
        """backend: "native" (compiled; NativeBuildError without a compiler), "numpy", or
        "auto" (compiled when it builds, else numpy; EDARM_KIN_NATIVE=0 forces numpy).
        Only solve/solve_batch have a compiled path."""
        self.chain = make_chain()
        self.gains = gains or ClikGains()
        self.backend = native.resolve_backend(backend, "comau_track")
        self._c_chain = None
        self._param_cache = {}
        self._single = None
        if self.backend == "native":
            native_library()
            self._c_chain = native.kin_chain(self.chain)
            if not (self._c_chain.base_is_identity and self._c_chain.tool_is_identity):
                raise ValueError("the compiled CLIK is written for identity base and tool frames")
        self._qlim = np.ascontiguousarray(self.chain.qlim)

    def _params(self, tol, max_iter, restarts, stall_iter, centre_track):
        key = (float(tol), int(max_iter), int(restarts), int(stall_iter), bool(centre_track))
        cached = self._param_cache.get(key)
        if cached is None:
            g = self.gains  # read here: replace the solver to change them
            cached = self._param_cache[key] = _Params(D7, g.Kp, g.ko, g.kc, g.epsilon, g.lambda_max, g.dt, *key)
        return cached

    # ------------------------------------------------------------------ task functions
    def stage1_terms(self, q, a_d):
        """x_p (…, 4) and J_p (…, 4, 5) for the current joints and desired approach a_d."""
        frames = self.chain.fk_all(q)
        z = frames[..., :3, 2]  # (…, 8, 3): z0..z7
        o = frames[..., :3, 3]
        p_wrist = o[..., 6, :]  # p' = origin of frame 6
        z5 = z[..., 5, :]
        x = np.concatenate([p_wrist, np.sum(a_d * z5, axis=-1)[..., None]], axis=-1)
        J = np.zeros(q.shape[:-1] + (4, 5))
        J[..., :3, 0] = z[..., 0, :]  # prismatic track
        J[..., 3, 0] = 0.0
        for i in range(1, 5):  # joints 2..5 turn about z_{i}
            axis = z[..., i, :]
            J[..., :3, i] = np.cross(axis, p_wrist - o[..., i, :])
            J[..., 3, i] = np.sum(a_d * np.cross(axis, z5), axis=-1)
        return x, J, frames

    @staticmethod
    def stage2_rate(frames, s_d, a_d):
        """J_sᵀ s_d + J_aᵀ a_d for joints 6 and 7 (axes z5, z6)."""
        s = frames[..., -1, :3, 1]
        a = frames[..., -1, :3, 2]
        out = []
        for k in (5, 6):
            axis = frames[..., k, :3, 2]
            out.append(np.sum(np.cross(axis, s) * s_d, axis=-1) + np.sum(np.cross(axis, a) * a_d, axis=-1))
        return np.stack(out, axis=-1)

    # ------------------------------------------------------------------ one step
    def step(self, q, T_d, Tdot_d=None, constraint=None, damped=True, track_locked=None):
        """Joint velocities (…, 7) for one CLIK step toward T_d (…, 4, 4).

        Tdot_d: desired pose derivative for the feed-forward (None: regulation).
        constraint: (Jc (…, 5), e_c (…)) for the task-priority term, or None.
        track_locked (…) bool: the track sits at an end stop and must not move further; its
        column is taken out of J_p so the other joints do the whole stage-1 task (clamping
        the track after the step would throw that share of the correction away).
        Returns (qdot, info) with σmin, λ and the stage-1 error."""
        g = self.gains
        a_d = T_d[..., :3, 2]
        s_d = T_d[..., :3, 1]
        x, Jp, frames = self.stage1_terms(q, a_d)
        if track_locked is not None and np.any(track_locked):
            Jp = Jp.copy()
            Jp[..., :, 0] = np.where(np.asarray(track_locked)[..., None], 0.0, Jp[..., :, 0])
        xd = np.concatenate([T_d[..., :3, 3] - D7 * a_d, np.zeros(a_d.shape[:-1] + (1,))], axis=-1)
        e = xd - x
        v = g.Kp * e
        if Tdot_d is not None:
            adot = Tdot_d[..., :3, 2]
            z5 = frames[..., 5, :3, 2]
            xd_dot = np.concatenate([Tdot_d[..., :3, 3] - D7 * adot, np.zeros(a_d.shape[:-1] + (1,))], axis=-1)
            eps_term = np.zeros_like(xd_dot)
            eps_term[..., 3] = np.sum(adot * z5, axis=-1)
            v = v + xd_dot - eps_term
        lam_max = g.lambda_max if damped else 0.0
        Jd, smin, lam = batched_dls(Jp, g.epsilon, lam_max)
        qdot_p = (Jd @ v[..., None])[..., 0]
        if constraint is not None:
            Jc, ec = constraint
            N = np.eye(5) - Jd @ Jp
            qdot_p = qdot_p + g.kc * (N @ (Jc * ec[..., None])[..., None])[..., 0]
        qdot_o = g.ko * self.stage2_rate(frames, s_d, a_d)
        return np.concatenate([qdot_p, qdot_o], axis=-1), {
            "sigma_min": smin,
            "lambda": lam,
            "stage1_error": e,
            "frames": frames,
        }

    # ------------------------------------------------------------------ solvers
    def _advance(self, q, qdot):
        """One Euler step; the track stops at its ends (revolute joints wrap)."""
        q = q + self.gains.dt * qdot
        q[..., 1:] = wrap_angle(q[..., 1:])
        q[..., 0] = np.clip(q[..., 0], *self.chain.qlim[0])
        return q

    def _locked(self, q, qdot):
        lo, hi = self.chain.qlim[0]
        return ((q[..., 0] <= lo + 1e-12) & (qdot[..., 0] < 0)) | ((q[..., 0] >= hi - 1e-12) & (qdot[..., 0] > 0))

    def _step_in_range(self, q, T_d, Tdot_d=None, constraint=None, damped=True):
        """step(), redone without the track for the poses whose track would leave its range."""
        qdot, info = self.step(q, T_d, Tdot_d, constraint, damped)
        locked = self._locked(q, qdot)
        if np.any(locked):
            qdot, info = self.step(q, T_d, Tdot_d, constraint, damped, track_locked=locked)
        return qdot, info

    def solve_batch(
        self,
        T_targets,
        q_seeds,
        tol=1e-5,
        max_iter=300,
        restarts=10,
        seed=0,
        centre_track=False,
        stall_iter=60,
        rng=None,
    ):
        """Regulate every seed to its target (point-to-point CLIK, gains as configured).

        The stop test is the primary task only: position and orientation error ≤ tol.  A pose
        that has not converged after `max_iter` steps, or whose error has not halved in the
        last `stall_iter` steps, is retried from a fresh random joint sample, up to `restarts`
        times (as TRAC-IK and KDL do; samples from `restart_samples`, keyed by `seed` — or
        drawn from `rng` when one is given).  The track never leaves its range: at an end
        stop its column leaves the stage-1 Jacobian.  `centre_track`: add the paper's
        track-centring task (q1 → the middle of its range) in the null space of stage 1; it
        shapes the solution but is not part of the stop test, and a pose that stalls with it
        goes on without it (before any restart).  Returns (q, converged mask, total
        iterations per pose)."""
        if rng is not None:
            seed = int(rng.integers(0, 2**63))
        if not 1 <= int(stall_iter) <= 4096 or not 0 <= int(restarts) <= 255 or int(max_iter) < 0:
            raise ValueError("need 1 <= stall_iter <= 4096, 0 <= restarts <= 255, max_iter >= 0")
        T_targets = np.ascontiguousarray(T_targets, dtype=float)
        q = np.array(q_seeds, dtype=float, order="C")
        if T_targets.shape[1:] != (4, 4) or q.shape != (len(T_targets), 7):
            raise ValueError(f"need targets (n, 4, 4) and seeds (n, 7), got {T_targets.shape} and {q.shape}")
        key = seed_key(seed)
        if self.backend == "native":
            return self._solve_batch_c(T_targets, q, tol, max_iter, restarts, key, centre_track, stall_iter)
        return self._solve_batch_numpy(T_targets, q, tol, max_iter, restarts, key, centre_track, stall_iter)

    def _solve_batch_c(self, T_targets, q, tol, max_iter, restarts, key, centre_track, stall_iter):
        n = len(q)
        out = np.empty((n, 7))
        done = np.zeros(n, dtype=np.uint8)
        iters = np.zeros(n, dtype=np.dtype(f"i{ctypes.sizeof(ctypes.c_long)}"))
        params = self._params(tol, max_iter, restarts, stall_iter, centre_track)
        rc = native_library().comau_clik_solve(
            ctypes.byref(self._c_chain),
            ctypes.byref(params),
            n,
            T_targets.ctypes.data,
            q.ctypes.data,
            key,
            out.ctypes.data,
            done.ctypes.data,
            iters.ctypes.data,
        )
        if rc != 0:
            raise ValueError("comau_clik_solve refused its parameters")
        return out, done.astype(bool), iters.astype(int)

    def _solve_batch_numpy(self, T_targets, q, tol, max_iter, restarts, key, centre_track, stall_iter):
        stalled_left = []
        done = np.zeros(len(q), dtype=bool)
        iters = np.zeros(len(q), dtype=int)
        active = np.arange(len(q))
        centre = float(np.mean(self.chain.qlim[0]))
        Jc_track = np.zeros(5)
        Jc_track[0] = 1.0
        for attempt in range(restarts + 1):
            if attempt:
                q[active] = restart_samples(self._qlim, key, active, attempt)
            history = []
            centring = np.full(len(active), bool(centre_track))
            since = np.zeros(len(active), dtype=int)
            for it in range(max_iter + 1):
                T = self.chain.fk(q[active])
                ep, eo = pose_error(T, T_targets[active])
                ok = (ep <= tol) & (eo <= tol)
                err = np.maximum(ep, eo)
                stalled = np.zeros(len(active), dtype=bool)
                if it >= stall_iter:
                    stalled = ~ok & (it - since >= stall_iter) & (err > 0.5 * history[it - stall_iter])
                    # The centring can hold the error up (the track creeps while the wrist lags
                    # behind): a pose that stalls with it drops it and goes on without.
                    drop_centring = stalled & centring
                    centring &= ~drop_centring
                    since[drop_centring] = it
                    stalled &= ~drop_centring
                if ok.any() or stalled.any():
                    done[active[ok]] = True
                    iters[active[ok]] += it
                    iters[active[stalled]] += it
                    keep = ~ok & ~stalled
                    dropped = active[stalled]
                    active = active[keep]
                    history = [h[keep] for h in history]
                    err = err[keep]
                    centring, since = centring[keep], since[keep]
                    if dropped.size:
                        stalled_left.append(dropped)
                    if not active.size:
                        break
                if it == max_iter:
                    iters[active] += max_iter
                    break
                history.append(err)
                constraint = None
                if centre_track:
                    # The damped inverse's null-space projector is not exact: near the target
                    # the centring would keep disturbing the primary task, so it fades out
                    # below 1e-3 of error (the track is centred by then, the rest is polish).
                    fade = np.clip(err / 1e-3, 0.0, 1.0) * centring
                    constraint = (np.broadcast_to(Jc_track, (len(active), 5)), fade * (centre - q[active, 0]))
                qdot, _ = self._step_in_range(q[active], T_targets[active], constraint=constraint)
                q[active] = self._advance(q[active], qdot)
            # Stalled poses restart too (they are "not converged").
            if stalled_left:
                active = np.sort(np.concatenate([active] + stalled_left))
                stalled_left.clear()
            if not active.size:
                break
        return q, done, iters

    def solve(self, T, q_seed, tol=1e-5, max_iter=300, restarts=10, seed=0, rng=None) -> IKResult:
        """One target: the solution reached from q_seed (restarts as solve_batch, pose index
        0), with its pose error, limit flag, σmin and manipulability of the full Jacobian.
        The compiled path reuses per-solver buffers: one solver per thread."""
        if self.backend != "native":
            T = np.asarray(T, dtype=float).reshape(1, 4, 4)
            q, done, iters = self.solve_batch(
                T, np.asarray(q_seed, dtype=float).reshape(1, 7), tol, max_iter, restarts, seed, rng=rng
            )
            sols = evaluate_solutions(self.chain, [q[0]], T[0], tol, tol) if done[0] else []
            return IKResult(sols, solver=self.name, iterations=int(iters[0]))
        if rng is not None:
            seed = int(rng.integers(0, 2**63))
        b = self._single
        if b is None:
            # numpy's .ctypes.data costs µs per array: keep buffers and their addresses
            arrays = {
                "T": np.empty((1, 4, 4)),
                "q0": np.empty((1, 7)),
                "q": np.empty((1, 7)),
                "done": np.zeros(1, np.uint8),
                "iters": np.zeros(1, np.dtype(f"i{ctypes.sizeof(ctypes.c_long)}")),
                "row": np.empty(7 + native.SOLUTION_EXTRA),
            }
            b = self._single = (arrays, {k: v.ctypes.data for k, v in arrays.items()}, ctypes.byref(self._c_chain))
        arrays, addr, chain = b
        arrays["T"][0] = T
        arrays["q0"][0] = q_seed
        params = self._params(tol, max_iter, restarts, 60, False)
        lib = native_library()
        if (
            lib.comau_clik_solve(
                chain,
                ctypes.byref(params),
                1,
                addr["T"],
                addr["q0"],
                seed_key(seed),
                addr["q"],
                addr["done"],
                addr["iters"],
            )
            != 0
        ):
            raise ValueError("need 0 <= restarts <= 255, max_iter >= 0")
        iterations = int(arrays["iters"][0])
        if not arrays["done"][0] or not lib.comau_clik_evaluate(chain, addr["q"], addr["T"], tol, addr["row"]):
            return IKResult([], solver=self.name, iterations=iterations)
        r = arrays["row"].tolist()  # q, within_limits, σmin, manipulability, ep, eo
        sol = IKSolution(
            q=arrays["row"][:7].copy(),
            within_limits=r[7] != 0.0,
            sigma_min=r[8],
            manipulability=r[9],
            position_error=r[10],
            orientation_error=r[11],
        )
        return IKResult([sol], solver=self.name, iterations=iterations)

    # ------------------------------------------------------------------ trajectories
    def track(self, q0, pose_fn, duration, constraint_fn=None, damped=True):
        """Follow pose_fn(t) -> (T_d, Tdot_d) for `duration` s from q0 (Euler, dt).

        constraint_fn(t, q) -> (Jc (5,), e_c, x_c, x_cd) or None. The track stays inside its
        range (at an end stop its column leaves the stage-1 Jacobian). Returns a dict of
        arrays: t, q, qdot, algorithm position/orientation error norms, σmin, λ, constraint
        error."""
        g = self.gains
        n = int(round(duration / g.dt)) + 1
        q = np.array(q0, dtype=float)
        log = {k: np.zeros(n) for k in ("t", "ea_p", "ea_o", "sigma_min", "lambda", "e_c")}
        log["q"] = np.zeros((n, 7))
        log["qdot"] = np.zeros((n, 7))
        for k in range(n):
            t = k * g.dt
            T_d, Tdot_d = pose_fn(t)
            constraint = None
            if constraint_fn is not None:
                Jc, ec = constraint_fn(t, q)
                constraint = (Jc, np.asarray(ec))
                log["e_c"][k] = ec
            qdot, info = self._step_in_range(q, T_d, Tdot_d, constraint, damped)
            T = info["frames"][-1] @ self.chain.tool
            log["t"][k] = t
            log["q"][k] = q
            log["ea_p"][k] = np.linalg.norm(T_d[:3, 3] - T[:3, 3])
            # Paper's algorithm orientation error ½(n × n_d + s × s_d + a × a_d).
            log["ea_o"][k] = np.linalg.norm(
                0.5 * (np.cross(T[:3, 0], T_d[:3, 0]) + np.cross(T[:3, 1], T_d[:3, 1]) + np.cross(T[:3, 2], T_d[:3, 2]))
            )
            log["qdot"][k] = qdot
            log["sigma_min"][k] = info["sigma_min"]
            log["lambda"][k] = info["lambda"]
            q = q + g.dt * qdot
            q[0] = min(max(q[0], self.chain.qlim[0, 0]), self.chain.qlim[0, 1])
        return log


# ---------------------------------------------------------------------- the paper's poses
def _pose(rot_rows, p):
    T = np.eye(4)
    T[:3, :3] = rot_rows
    T[:3, 3] = p
    return T


def experiment1_poses():
    """Start/end of the 6 s straight line (paper §5), rows reassembled from the garbled
    extraction: rotation by 7π/12 about y, −1.6 m along z."""

    def rot(ang):
        c, s = math.cos(ang), math.sin(ang)
        return np.array([[c, s, 0.0], [0.0, 0.0, -1.0], [-s, c, 0.0]])

    return _pose(rot(-PI / 3), (0.975, 1.288, 2.194)), _pose(rot(PI / 4), (0.975, 1.288, 0.594))


def experiment2_pose():
    """Singular start of the reconfiguration experiment (paper §5)."""
    R = np.array([[0.0, -1.0, 0.0], [0.599, 0.0, 0.801], [-0.801, 0.0, 0.599]])
    # The printed matrix has 3 digits: re-orthonormalise (nearest rotation).
    return _pose(_orthonormal(R), (-0.113, 1.852, 1.050))


def _orthonormal(R):
    U, _, Vt = np.linalg.svd(R)
    return U @ Vt


def quintic(s0, s1, duration, t):
    """Rest-to-rest 5th-order time law: value and rate."""
    tau = min(max(t / duration, 0.0), 1.0)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration if 0 < t < duration else 0.0
    return s0 + (s1 - s0) * s, (s1 - s0) * ds


def straight_line(T0, T1, duration):
    """pose_fn for a straight line with a quintic time law and rotation about one fixed axis."""
    R0, R1 = T0[:3, :3], T1[:3, :3]
    Rrel = R0.T @ R1
    angle = math.acos(max(-1.0, min(1.0, (np.trace(Rrel) - 1) / 2)))
    if angle < 1e-12:
        axis = np.array([0.0, 0.0, 1.0])
    else:
        axis = np.array([Rrel[2, 1] - Rrel[1, 2], Rrel[0, 2] - Rrel[2, 0], Rrel[1, 0] - Rrel[0, 1]]) / (
            2 * math.sin(angle)
        )

    def rodrigues(th):
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K, K

    def pose_fn(t):
        s, ds = quintic(0.0, 1.0, duration, t)
        Rs, K = rodrigues(s * angle)
        T = np.eye(4)
        T[:3, :3] = R0 @ Rs
        T[:3, 3] = T0[:3, 3] + s * (T1[:3, 3] - T0[:3, 3])
        Td = np.zeros((4, 4))
        Td[:3, :3] = R0 @ Rs @ K * (ds * angle)
        Td[:3, 3] = ds * (T1[:3, 3] - T0[:3, 3])
        return T, Td

    return pose_fn


def joint_constraint(index, start, end, duration):
    """Constraint task: joint `index` (0-based, among q1..q5) follows a linear ramp."""
    Jc = np.zeros(5)
    Jc[index] = 1.0

    def fn(t, q):
        tau = min(max(t / duration, 0.0), 1.0)
        return Jc, (start + (end - start) * tau) - q[index]

    return fn
