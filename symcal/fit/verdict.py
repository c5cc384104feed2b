"""The verdict of a solve: only a calibration is called a calibration."""

from __future__ import annotations

import numpy as np

__all__ = ["VERDICTS", "verdict_of"]

#: A posterior sigma factor below this is named in the reason: residuals several
#: times smaller than the stated sigmas mean wrong units or a too large sigma.
SMALL_SIGMA_FACTOR = 0.3

#: Residual RMS [mm] below which no measurement of a robot lands: 0.1 um, ten times below
#: the best repeatability of any arm and the best centring of any camera. Residuals this
#: small are a plan's placeholders, values computed from a model, or a noise-free simulation.
PHYSICAL_FLOOR_MM = 1e-4

#: The verdicts of a solve, from worst to best. Only ``calibrated`` is a calibration.
VERDICTS = ("not converged", "not measured", "not identifiable", "poor fit", "calibrated")


def not_measured(rms: dict | None) -> str | None:
    """Why the residuals are too perfect to be measurements, or None.

    Parameters
    ----------
    rms : dict or None
        ``{kind: residual RMS [mm] or None}`` of the measured kinds (point, distance,
        contact, tracker: positions); None or empty: not judged.

    Returns
    -------
    str or None
        The reason of the verdict ``not measured`` when every measured kind's RMS is below
        :data:`PHYSICAL_FLOOR_MM`.
    """
    shown = {k: v for k, v in (rms or {}).items() if v is not None}
    if not shown or max(shown.values()) >= PHYSICAL_FLOOR_MM:
        return None
    figures = ", ".join(f"{k} {v:.2g} mm" for k, v in shown.items())
    return (f"the residuals ({figures}) are far below any physical noise ({PHYSICAL_FLOOR_MM:g} "
            "mm): the x, y, z are not measurements (a plan's placeholders, values computed "
            "from a model, or a noise-free simulation); measure the rows, or simulate them "
            "with noise (symcal simulate --from-plan)")


def verdict_of(*, success: bool, status: str, rank: int, n_free: int, unidentifiable: str,
               has_scale: bool, bounded: bool, sigma_factor: float, max_sigma_factor: float,
               n_at_bound: int, n_identified: int, hints: list,
               contact_sigma: tuple | None = None,
               rms: dict | None = None) -> tuple[str, str]:
    """The verdict of a solve and a sentence of reason.

    ``not converged``: IPOPT did not converge. ``not identifiable``: the
    Jacobian of the parameters is rank deficient, or nothing fixes the length
    scale (no distance constraint and no bounds). ``poor fit``: the posterior
    sigma factor exceeds `max_sigma_factor`, or bounds hold most identified
    parameters, or the contact sigma estimated from the data (`contact_sigma`,
    ``(sigma used, largest plausible, the data's estimate)`` in mm) is more
    than a seated ball can scatter, or the numbers suggest a unit or column mistake
    (`hints`, named in the reason of every verdict): such a campaign is never
    ``calibrated``. ``calibrated`` otherwise; a sigma factor below
    :data:`SMALL_SIGMA_FACTOR` is named in its reason. ``not measured``: the residual
    RMS of every measured kind (`rms`, ``{kind: mm}``) is below :data:`PHYSICAL_FLOOR_MM`
    (:func:`not_measured`) in a converged solve with residual degrees of freedom and no
    unit hint.
    """
    cause = (" Likely cause: " + "; ".join(hints) + ".") if hints else ""
    if not has_scale and not bounded:
        stopped = "" if success else f" IPOPT stopped with status {status}."
        return "not identifiable", ("no distance constraint and no bounds: the global length "
                                    f"scale is free (the paper's Fig. 8 collapse).{stopped}{cause}")
    if not success:
        deficient = (f" The campaign is also rank deficient ({rank} of {n_free}: "
                     f"{unidentifiable})." if rank < n_free else "")
        return "not converged", f"IPOPT stopped with status {status}.{deficient}{cause}"
    # a unit mistake (camera coordinates in metres) also makes tiny residuals: the hints say why
    unmeasured = not_measured(rms) if np.isfinite(sigma_factor) and not hints else None
    if unmeasured:
        return "not measured", unmeasured + "." + cause
    if rank < n_free:
        return "not identifiable", (f"rank {rank} of {n_free}: the campaign cannot tell apart "
                                    f"{unidentifiable}.{cause}")
    if contact_sigma is not None and contact_sigma[0] > contact_sigma[1]:
        return "poor fit", (f"the contact rows scatter {contact_sigma[0]:.3g} mm per coordinate "
                            f"about their sockets, more than a seated ball can ({contact_sigma[1]:g}"
                            " mm): the model or the joint data are wrong (joint order, units, "
                            f"robot).{cause}")
    if not np.isfinite(sigma_factor):
        return "poor fit", f"no residual degrees of freedom left to judge the fit.{cause}"
    if sigma_factor > max_sigma_factor:
        return "poor fit", (f"the posterior sigma factor sqrt(chi2/dof) is {sigma_factor:.3g}, "
                            f"above {max_sigma_factor:g}: the residuals are {sigma_factor:.3g} "
                            "times what the sigmas allow, so the model, the data or the sigmas "
                            f"are wrong.{cause}")
    if hints:
        return "poor fit", ("the numbers look like a unit or column mistake, so this is not a "
                            f"calibration whatever the fit.{cause}")
    if n_at_bound > n_identified / 2:
        return "poor fit", (f"{n_at_bound} of {n_identified} identified parameters are held by "
                            f"their bounds, not by the data.{cause}")
    scatter = ""
    if contact_sigma is not None:
        used, _, shown = contact_sigma
        scatter = (f", contact sigma {used:.3g} mm estimated from the data" if shown >= used else
                   f", contact sigma {used:.3g} mm (the data show {shown:.3g})")
    if sigma_factor < SMALL_SIGMA_FACTOR:
        scatter += (f"; residuals {1 / max(sigma_factor, 1e-300):.3g}x smaller than the stated "
                    "sigma: wrong units or a too large sigma (the std use the stated sigma)")
    return "calibrated", (f"converged, full rank ({rank} of {n_free}), posterior sigma factor "
                          f"{sigma_factor:.3g} (at most {max_sigma_factor:g}){scatter}, "
                          f"{n_at_bound} parameter(s) at a bound.")
