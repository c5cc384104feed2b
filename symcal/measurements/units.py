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

__all__ = ["RANGES", "check_value", "check_cli_units", "check_targets_units", "check_box",
           "check_scale", "check_joint_units"]

#: ``{quantity: (low, high, what)}``: plausible values in mm (angles: degrees).
RANGES = {
    "standoff": (5.0, 5000.0, "a camera stand-off"),
    # No instrument used to calibrate a robot arm has an sd below 1 um (0.001 mm): a
    # smaller value is a sigma typed in metres (0.02 mm -> 0.00002).
    "sigma": (1e-3, 5.0, "a measurement sd"),
    # the most a seated ball can scatter: a cap below 0.01 mm is below any seating noise
    # (so every contact fit would fail it); 3 mm in metres is 0.003
    "sigma_cap": (0.01, 50.0, "a largest contact sd"),
    # an orientation sd [deg]: a 6-DoF tracker probe reaches ~0.003 deg; 0.001 deg
    # (3.6 arcsec) is below any, and 0.01 deg in radians is 0.000175
    "sigma_angle": (1e-3, 5.0, "an orientation sd"),
    # a tracker's distance term [um/m]: the best reach ~0.3, a poor one ~50; 0 is
    # no distance term. A fraction (5e-6) or mm/m (0.005) falls below, nm/m above.
    "ppm": (0.1, 100.0, "a distance-proportional sd"),
    # a back-off along the optical axis shorter than the closest stand-off is no approach
    "approach": (5.0, 5000.0, "an approach distance"),
    # a printed calibration board's square: below 1 mm no camera resolves the corners, a
    # 1 m square is no board (25 mm in metres is 0.025, in micrometres 25000)
    "square": (1.0, 1000.0, "a board square"),
    # corner noise of a sharp board: sub-pixel corner detection is never below 0.01 px,
    # and more than 10 px is no corner at all
    "corner_noise": (0.01, 10.0, "a corner noise"),
    "spacing": (1.0, 5000.0, "a socket spacing"),
    "gauge": (5.0, 5000.0, "a gauge length"),
    "diameter": (0.5, 1000.0, "a sphere diameter"),
    "bound": (0.0, 1000.0, "a deviation bound"),
    # a cone of less than 5 deg gives a plan no orientations to choose from
    "tilt": (5.0, 90.0, "a tool tilt"),
    # a positive wrist angle or margin below 1 deg is a number in radians (10 deg is
    # 0.17 rad, 5 deg 0.087): no one keeps the wrist 0.5 deg from its singularity
    "wrist": (1.0, 90.0, "a wrist angle"),
    "margin": (1.0, 45.0, "a joint-limit margin"),
}
#: Quantities in degrees: their slip is radians.
ANGLES = ("tilt", "wrist", "margin", "sigma_angle")
#: Quantities whose 0 is a legal choice below their plausible range (no wrist limit, no
#: margin, no distance term of the tracker).
ZERO_OK = ("wrist", "margin", "ppm")
#: Quantities in another unit than mm or degrees.
UNITS = {"ppm": "um/m", "corner_noise": "px"}
#: Command-line options (argparse ``dest``) and their quantity.
OPTIONS = {"standoffs": "standoff", "standoff_range": "standoff", "sigma": "sigma",
           "sigma_z": "sigma", "sigma_distance": "sigma", "sigma_contact": "sigma",
           "sigma_spacing": "sigma", "max_sigma_contact": "sigma_cap", "spacing": "spacing",
           "gauges": "gauge", "diameter": "diameter", "max_std": "sigma", "max_tilt": "tilt",
           "min_wrist": "wrist", "margin": "margin", "tracker_sigma": "sigma",
           "sigma_angle": "sigma_angle", "tracker_sigma_angle": "sigma_angle",
           "ppm": "ppm", "tracker_ppm": "ppm", "approach": "approach",
           "corner_noise": "corner_noise"}
#: Noise scales a simulation may set to 0 (noise-free).
NOISE = ("sigma", "sigma_angle", "ppm")
#: Counts on the command line: ``{dest: (smallest, largest)}``. The largest is more than
#: any campaign, plan, test or map needs, and what one machine computes in minutes.
COUNTS = {"moves": (1, 10_000), "n_poses": (1, 10_000), "poses_per_sphere": (1, 100_000),
          "candidates": (1, 100_000), "pair_candidates": (1, 100_000),
          "min_per_sphere": (1, 100_000), "rows": (1, 1_000_000), "n_spheres": (1, 1_000),
          "grid": (2, 200), "check": (1, 1_000_000), "cycles": (1, 100),
          "pairs": (0, 100_000), "random_draws": (0, 10_000), "spheres": (0, 1_000),
          "seed": (0, 2 ** 63), "min_frames": (1, 1_000_000)}
#: No robot cell reaches this far from its base [mm] (100 m).
MAX_REACH = 1e5


def _hint(value: float, low: float, high: float, angle: bool = False, unit: str = "mm") -> str:
    if unit == "um/m":
        if value < low:
            return ("mm/m? symcal reads um/m (ppm)" if value * 1e3 >= low else
                    "a fraction? symcal reads um/m (ppm)" if value * 1e6 >= low else
                    "a unit far too large?")
        return "nm/m? symcal reads um/m (ppm)" if value / 1e3 <= high else "a unit far too small?"
    if unit != "mm":
        return f"symcal reads {unit}"
    if angle:
        return "radians? symcal reads degrees" if value < low else f"at most {high:g} deg"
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
    angle = quantity in ANGLES
    zero = quantity in ZERO_OK
    if not (v >= 0 if zero else v > 0):
        raise InputError(f"{flag} {v:g}: must be {'0 or more' if zero else 'positive'}")
    unit = UNITS.get(quantity, "degrees" if angle else "mm")
    if not (low <= v <= high or (zero and v == 0)):
        raise InputError(f"{flag} {v:g}: not {what} in {unit} ({low:g}-{high:g}"
                         f"{', or 0' if zero else ''}): "
                         f"{_hint(v, low, high, angle, UNITS.get(quantity, 'mm'))}")


def check_cli_units(args) -> None:
    """Every number of a parsed command line, before any work: lengths, sigmas and angles
    in their plausible ranges (:data:`OPTIONS`), counts in theirs (:data:`COUNTS`), every
    number finite, deviation bounds, and the workspace boxes.

    A sigma of 0 is a noise-free simulation (``symcal simulate``); everywhere
    else a sigma weights rows and must be positive.
    """
    noise = getattr(getattr(args, "func", None), "__name__", "") == "cmd_simulate"
    _check_counts_and_finite(args)
    for dest, quantity in OPTIONS.items():
        v = getattr(args, dest, None)
        if v is None or isinstance(v, bool) or v == "auto":
            continue
        if noise and quantity in NOISE and v == 0:
            setattr(args, dest, 0.0)  # -0 is 0 (numpy refuses a noise scale of -0.0)
            continue
        flag = "--" + dest.replace("_", "-")
        if isinstance(v, str):
            parts = [p for p in v.replace(":", ",").split(",") if p.strip()]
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
    z_min = getattr(args, "z_min", None)
    if isinstance(z_min, float):
        check_box([z_min], f"--z-min {z_min:g}")  # a plane within +-5 mm of the base: metres
    for dest, n in (("box", 6), ("sphere_grid", 5)):
        text = getattr(args, dest, None)
        if isinstance(text, str) and text.strip().lower() != "auto":
            try:
                v = [float(x) for x in text.split(",")]
            except ValueError:
                continue  # the command's own reader names the malformed value
            if len(v) >= n:
                check_box(v[:n], f"--{dest.replace('_', '-')} {text}")


def _check_counts_and_finite(args) -> None:
    for dest, value in vars(args).items():
        flag = "--" + dest.replace("_", "-")
        if isinstance(value, float) and not np.isfinite(value):
            raise InputError(f"{flag} {value}: not a finite number")
        if dest in COUNTS and isinstance(value, int) and not isinstance(value, bool):
            low, high = COUNTS[dest]
            if value < low:
                raise InputError(f"{flag} {value}: must be {low} or more")
            if value > high:
                raise InputError(f"{flag} {value}: more than symcal needs or can compute here "
                                 f"(at most {high:,})")


def check_box(values, flag: str) -> None:
    """Coordinates of a workspace box or table grid [mm]: a box whose every coordinate and
    side is below a few mm is in metres; one beyond :data:`MAX_REACH` is in micrometres."""
    v = np.asarray(values, float)
    if not np.all(np.isfinite(v)):
        raise InputError(f"{flag}: not finite numbers")
    big = float(np.max(np.abs(v)))
    if 0 < big < RANGES["standoff"][0]:
        raise InputError(f"{flag}: every coordinate is within +-{big:g} mm: metres? symcal "
                         "reads positions in mm")
    if big > MAX_REACH:
        raise InputError(f"{flag}: {big:g} mm is beyond any robot cell: micrometres? symcal "
                         "reads positions in mm")


def check_scale(measured, reference, what: str, where: str) -> None:
    """Readings `measured` of lengths `reference` [mm] (same shape): their median ratio
    must be near 1; a ratio near 1e-3 is metres, near 1e3 micrometres.

    Raises
    ------
    InputError
        Naming `where` (the file) and `what` the readings are.
    """
    m, r = np.asarray(measured, float).ravel(), np.asarray(reference, float).ravel()
    ok = np.isfinite(m) & np.isfinite(r) & (np.abs(r) > 0)
    if not ok.any():
        return
    ratio = float(np.median(m[ok] / r[ok]))
    if 0.5 <= ratio <= 1.5:
        return
    hint = ("metres? symcal reads mm" if 2e-4 <= ratio <= 5e-3 else
            "micrometres? symcal reads mm" if 200 <= ratio <= 5000 else
            "not readings of these moves and poses?")
    raise InputError(f"{where}: the {what} are {ratio:.3g} times what the plan commanded "
                     f"(median): {hint}")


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


#: No joint turns beyond two turns either way [deg].
MAX_JOINT_DEG = 720.0


def check_joint_units(q, model, where: str) -> str | None:
    """Joint angles `q` (n, n_joints) [deg] a user typed or wrote: finite, none beyond
    :data:`MAX_JOINT_DEG`, and not all within the radians a joint can take (+-2 pi, or
    the largest limit in radians) with some beyond 0.5 while the limits reach further:
    radians. Prismatic joints [mm] are left out. From fewer than 3 rows (a single pose
    near home, in degrees, looks the same) the last is a warning, returned.

    Raises
    ------
    InputError
        Naming `where` (the option or file).
    """
    q = np.atleast_2d(np.asarray(q, float))
    bad = ~np.isfinite(q)
    if bad.any():
        raise InputError(f"{where}: {q[bad][0]} is not finite")
    revolute = ~np.array(getattr(model, "prismatic", (False,) * q.shape[1]), bool)
    a = np.abs(q[:, revolute])
    if not a.size:
        return
    if a.max() > MAX_JOINT_DEG:
        raise InputError(f"{where}: a joint angle of {a.max():g} deg is beyond any joint "
                         f"(at most {MAX_JOINT_DEG:g}): symcal reads joint angles in degrees")
    span = float(np.max(np.abs(np.asarray(model.limits, float)[revolute])))
    bound = max(2 * np.pi, float(np.radians(span))) + 1e-9
    if 0.5 < a.max() <= bound and 2 * bound < span:
        if len(a) < 3:  # a pose or two near home, in degrees, look the same: say, not refuse
            return (f"{where}: every joint angle lies within +-{a.max():.3g} deg: radians? "
                    "symcal reads joint angles in degrees")
        raise InputError(f"{where}: every joint angle lies within +-{a.max():.3g} although "
                         f"the joint limits reach +-{span:g} deg: radians? symcal reads "
                         "joint angles in degrees")
