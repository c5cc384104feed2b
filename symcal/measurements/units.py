"""Units at every door: one check of the lengths and sigmas a user types, with the likely unit.

symcal reads mm and degrees everywhere. A number typed in metres, micrometres
or radians is a valid float, so the readers accept it, and the result is
quietly wrong. Each quantity here has a range that no cell can fall outside
in mm; a value outside it is refused with one line that names the option, the
value and the unit it probably is in. These ranges are physical plausibility
limits (a camera does not centre a sphere 5 mm away, a gauge plate is not 1
mm long), not constants fitted to any data.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["RANGES", "check_value", "check_cli_units", "check_targets_units"]

#: ``{quantity: (low, high, what)}``: plausible values in mm.
RANGES = {
    "standoff": (5.0, 5000.0, "a camera stand-off"),
    "sigma": (1e-5, 5.0, "a measurement sd"),
    "spacing": (1.0, 5000.0, "a socket spacing"),
    "diameter": (0.5, 1000.0, "a sphere diameter"),
    "bound": (0.0, 1000.0, "a deviation bound"),
}
#: Command-line options (argparse ``dest``) and their quantity.
OPTIONS = {"standoffs": "standoff", "sigma": "sigma", "sigma_z": "sigma",
           "sigma_distance": "sigma", "sigma_contact": "sigma", "sigma_spacing": "sigma",
           "spacing": "spacing", "diameter": "diameter", "max_std": "sigma"}


def _hint(value: float, low: float, high: float) -> str:
    if value < low:
        return "metres? symcal reads mm" if value * 1000.0 >= low else "a unit far too large?"
    return "micrometres? symcal reads mm" if value / 1000.0 <= high else "a unit far too small?"


def check_value(value, quantity: str, flag: str) -> None:
    """Refuse `value` [mm] of `quantity` outside its plausible range (see :data:`RANGES`)."""
    low, high, what = RANGES[quantity]
    v = float(value)
    if not np.isfinite(v):
        raise InputError(f"{flag} {value}: not a finite number")
    if quantity == "bound":
        if abs(v) > high:
            raise InputError(f"{flag}: {v:g} mm is not {what} in mm: {_hint(abs(v), 0, high)}")
        return
    if not v > 0:
        raise InputError(f"{flag} {v:g}: must be positive")
    if not low <= v <= high:
        raise InputError(f"{flag} {v:g}: not {what} in mm ({low:g}-{high:g}): "
                         f"{_hint(v, low, high)}")


def check_cli_units(args) -> None:
    """Every length and sigma of a parsed command line, before any work.

    A sigma of 0 is a noise-free simulation (``symcal simulate``); everywhere
    else a sigma weights rows and must be positive.
    """
    noise = getattr(getattr(args, "func", None), "__name__", "") == "cmd_simulate"
    for dest, quantity in OPTIONS.items():
        v = getattr(args, dest, None)
        if v is None or isinstance(v, bool) or v == "auto":
            continue
        if noise and quantity == "sigma" and v == 0:
            continue
        flag = "--" + dest.replace("_", "-")
        if isinstance(v, str):
            parts = [p for p in v.split(",") if p.strip()]
            try:
                nums = [float(p) for p in parts]
            except ValueError:
                raise InputError(f"{flag}: expected comma-separated numbers, got {v!r}") from None
            for x in nums:
                check_value(x, quantity, f"{flag} {v}:" if len(nums) > 1 else flag)
        else:
            check_value(v, quantity, flag)
    for text in getattr(args, "bound", None) or []:
        name, _, rng = str(text).partition("=")
        for part in rng.split(":"):
            try:
                v = float(part)
            except ValueError:
                continue  # the bound reader names the malformed value
            check_value(v, "bound", f"--bound {text}")


def check_targets_units(xyz, angles, file: str, angle_names) -> None:
    """Tool targets [mm, deg]: positions all within a few units read as metres, angles all
    within +-pi (and not all small) as radians."""
    xyz = np.asarray(xyz, float)
    if xyz.size and np.max(np.abs(xyz)) < RANGES["standoff"][0]:
        raise InputError(f"{file}: every target position is within +-{np.max(np.abs(xyz)):.3g}: "
                         "metres? symcal reads targets in mm")
    a = np.asarray(angles, float)
    if a.size and angle_names and angle_names[0] != "quat_w":
        big = np.max(np.abs(a))
        if 0.5 < big <= np.pi + 1e-9:
            raise InputError(f"{file}: every target angle ({', '.join(angle_names)}) lies "
                             f"within +-{big:.3g}: radians? symcal reads angles in degrees")
