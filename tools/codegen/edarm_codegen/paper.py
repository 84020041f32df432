"""Why the coefficients printed in the paper's eq. 4.27 are not reproduced (docs/design.md).

`edarm-design paper-eq427` prints this analysis. The source paper (docs/references.md#adrc-ed7220c, eq. 4.27) gives, for
ω0 = 150 and b = 1 (its eq. 4.25 has u with unit gain), a discrete observer

    Z(k+1) = P Z(k) + g_u u(k) + g_y x1(k)

Three checks, each of which any Tustin or ZOH discretization of that stable ESO passes:
  1. stability: the triple pole s = -ω0 maps to one real pole inside the unit circle;
  2. a constant position is tracked exactly: P e1 + g_y = e1;
  3. the coefficients match the discretization for some sample period T.
"""

from __future__ import annotations

import json

import numpy as np

from .discretize import discretize_eso, expected_observer_pole

OMEGA_O = 150.0  # paper ch. 4.5.2
PAPER_PHI = np.array([[-0.4623, 0.05646, 0.0], [-5.085, 0.4241, 0.01495], [-807.9, -8.483, 0.9109]])
PAPER_GAMMA_U = np.array([0.0, 0.01495, 0.0])
PAPER_GAMMA_Y = np.array([1.4623, 54.85, 807.9])


def _max_rel_error(phi, gu, gy) -> float:
    ours = np.hstack([phi.ravel(), gu, gy])
    paper = np.hstack([PAPER_PHI.ravel(), PAPER_GAMMA_U, PAPER_GAMMA_Y])
    mask = paper != 0.0
    return float(np.max(np.abs(ours[mask] - paper[mask]) / np.abs(paper[mask])))


def analyse_eq427() -> dict:
    eig = np.linalg.eigvals(PAPER_PHI)
    tracking = PAPER_PHI[:, 0] + PAPER_GAMMA_Y - np.array([1.0, 0.0, 0.0])
    best = {}
    for method in ("tustin", "zoh_current"):
        # Tustin needs ω0·T < 2 to stay non-ringing; scan well past any plausible T.
        Ts = np.geomspace(1e-5, 1.9 / OMEGA_O, 400)
        errs = []
        for T in Ts:
            e = discretize_eso(OMEGA_O, 1.0, T, method)
            errs.append(_max_rel_error(e.phi, e.gamma_u, e.gamma_y))
        i = int(np.argmin(errs))
        best[method] = {
            "T": float(Ts[i]),
            "max_rel_error": float(errs[i]),
            "pole": expected_observer_pole(OMEGA_O, float(Ts[i]), method),
        }
    return {
        "paper_eigenvalues": [[float(p.real), float(p.imag)] for p in eig],
        "paper_spectral_radius": float(np.max(np.abs(eig))),
        "paper_tracking_defect": [float(v) for v in tracking],
        "best_fit": best,
    }


def report_eq427(json_out: bool = False) -> str:
    a = analyse_eq427()
    if json_out:
        return json.dumps(a, indent=2)
    eig = ", ".join(f"{re:+.4f}{im:+.4f}j" for re, im in a["paper_eigenvalues"])
    lines = [
        "Paper eq. 4.27 (omega_o = 150, b = 1) versus a real discretization of eq. 4.25:",
        f"  1. eigenvalues of the printed matrix: {eig}",
        f"     spectral radius {a['paper_spectral_radius']:.4f} "
        f"({'UNSTABLE' if a['paper_spectral_radius'] >= 1 else 'stable'}); "
        "Tustin/ZOH give one real triple pole in (0, 1).",
        "  2. tracking a constant position needs P*e1 + g_y = e1; printed rows give a defect of "
        + ", ".join(f"{v:+.4g}" for v in a["paper_tracking_defect"])
        + " (row 2 would make the speed estimate grow at rest).",
        "  3. best match over the sample period T:",
    ]
    for method, b in a["best_fit"].items():
        lines.append(
            f"     {method:<11} T = {b['T'] * 1e3:.4g} ms: worst coefficient off by "
            f"{100 * b['max_rel_error']:.0f} % (pole there {b['pole']:.4f})"
        )
    lines.append(
        "Conclusion: the printed coefficients are not a discretization of the printed observer for any T;"
        " edarm-design derives them instead (edarm-design design; docs/design.md)."
    )
    return "\n".join(lines)
