"""`edarm-design plot`: step and Bode plots (PNG) of each joint's designed loop."""

from __future__ import annotations

import math
import pathlib

import control
import numpy as np
from matplotlib.figure import Figure  # files only: no pyplot, no global backend switch

from .design import design_config, loop_gain, margins, step_metrics
from .simulate import simulate_step


class plt:  # noqa: N801  (the two pyplot calls used below, on a bare Figure)
    @staticmethod
    def subplots(*args, figsize=None, **kwargs):
        fig = Figure(figsize=figsize)
        return fig, fig.subplots(*args, **kwargs)

    @staticmethod
    def close(fig):
        pass


def _save(fig, path: pathlib.Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    tmp.replace(path)


def plot_joint(cfg, d, outdir: pathlib.Path) -> list[pathlib.Path]:
    j = cfg.joint(d.name)
    ts = d.predicted_settling_s
    # Linear nominal loop (exact b0, no limits) and the real one (saturation, dead band, whole counts).
    small = 0.5 * d.drive_limit * d.b0 / d.kp  # largest step that stays unsaturated, halved
    big = 0.2 * (j.soft_limits[1] - j.soft_limits[0])
    lin = simulate_step(d, small, 3 * ts, drive_limit=math.inf, hold_band_counts=0.0)
    # The shaped raw step cruises at td_speed: record the move (accelerate, cruise, brake) and its settling.
    shaped = big / d.td_speed + d.td_speed / d.td_accel if d.td_speed > 0 and d.td_accel > 0 else 0.0
    sat = simulate_step(d, big, max(3 * ts, shaped + 3 * ts), quantize=True)
    m_lin = step_metrics(lin.t, lin.y, 0.0, small)
    m_sat = step_metrics(sat.t, sat.y, 0.0, big)

    fig, (ax_y, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    ax_y.plot(
        lin.t,
        lin.y / small,
        label=f"linear, {small:.0f} counts: Ts {m_lin['settling_s']:.3f} s, OS {m_lin['overshoot_pct']:.1f} %",
    )
    ax_y.plot(
        sat.t,
        sat.y / big,
        label=f"saturating, {big:.0f} counts: Ts {m_sat['settling_s']:.3f} s, OS {m_sat['overshoot_pct']:.1f} %",
    )
    t_ideal = lin.t
    ax_y.plot(
        t_ideal,
        1 - (1 + d.omega_c * t_ideal) * np.exp(-d.omega_c * t_ideal),
        "k:",
        label=f"ideal wc^2/(s+wc)^2, Ts = 5.83/wc = {ts:.3f} s",
    )
    ax_y.axhspan(0.98, 1.02, color="0.9")
    ax_y.set_ylabel("y / step")
    ax_y.legend(fontsize=8, loc="lower right")
    ax_y.set_title(
        f"{d.name}: ADRC {d.method}, w0 = {d.omega_o:g}, wc = {d.omega_c:g}, b0 = {d.b0:g}, T = {d.T * 1e3:g} ms",
        fontsize=9,
    )
    ax_u.plot(lin.t, lin.u, label="linear")
    ax_u.plot(sat.t, sat.u, label="saturating")
    ax_u.set_ylabel("drive u")
    ax_u.set_xlabel("time (s)")
    ax_u.legend(fontsize=8)
    step_png = outdir / f"{d.name}_step.png"
    _save(fig, step_png)

    L = loop_gain(d)
    w = np.geomspace(0.5, 0.999 * math.pi / d.T, 600)
    resp = control.frequency_response(L, w)
    mag = np.abs(resp.complex).ravel()
    phase = np.degrees(np.unwrap(np.angle(resp.complex).ravel()))
    mg = margins(d)
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    ax_m.semilogx(w, 20 * np.log10(mag))
    ax_m.axhline(0, color="k", lw=0.5)
    ax_m.set_ylabel("|L| (dB)")
    lo, hi = mg["b0_ratio_stable"]
    ax_m.set_title(
        f"{d.name}: loop gain at the plant input; PM {mg['phase_margin_deg']:.0f} deg at "
        f"{mg['crossover_rad_s']:.1f} rad/s; stable for b0_true/b0 in [{lo:.2f}, {hi:.2f}]",
        fontsize=9,
    )
    ax_p.semilogx(w, phase)
    ax_p.axhline(-180, color="k", lw=0.5)
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (rad/s)")
    bode_png = outdir / f"{d.name}_bode.png"
    _save(fig, bode_png)
    return [step_png, bode_png]


def plot_config(cfg, outdir: pathlib.Path, joint: str | None = None) -> list[pathlib.Path]:
    outdir.mkdir(parents=True, exist_ok=True)
    designs = design_config(cfg)
    if joint is not None:
        if joint not in cfg.joint_names:
            from edarm_config import ConfigError

            raise ConfigError(cfg.path, "--joint", f"no joint named {joint!r} (joints: {', '.join(cfg.joint_names)})")
        designs = [d for d in designs if d.name == joint]
    written = []
    for d in designs:
        written += plot_joint(cfg, d, outdir)
    return written
