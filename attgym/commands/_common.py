"""Helpers the ``attgym`` subcommands share: errors, scenario files, output, CSV.

:class:`CLIError` is a usage or input error (one line, exit 2). The command modules import
these from here, never from :mod:`attgym.cli` (which imports them: no cycle).

Scenario files
--------------
JSON (``.json``) or TOML (``.toml``), in the schema of :meth:`attgym.Scenario.to_dict`.
Every field is optional (the defaults are :class:`attgym.Scenario`'s); SI units, rad/s.

====================  =============================================================
field                 rule
====================  =============================================================
``schema``            1 (the schema version)
``name``              free label
``spacecraft``        a preset name, ``"three_wheel"`` or ``"four_wheel"``, or a table
                      ``{I_B: 3x3 kg m^2, Gs_B: 3xM unit spin axes as columns,
                      I_ws: kg m^2, I_wt: kg m^2}``; principal moments of I_B in
                      1e-5..1e9 kg m^2, I_ws and I_wt in 1e-9..1e3 kg m^2
``constraints``       list of tables ``{type = "keep_out", boresight_B = [3],
                      direction_N = [3], half_angle_deg}`` or ``{type = "keep_in",
                      boresights_B = [[3], ...], direction_N = [3], half_angle_deg}``;
                      half_angle_deg in the open interval (0, 180)
``sigma_BN_start``    start attitude, MRP, 3 finite numbers; must satisfy the constraints
``omega_BN_B_start``  start body rate in B, rad/s, 3 numbers, norm <= 1
``sigma_BN_goal``     goal attitude, MRP, 3 finite numbers; must satisfy the constraints
                      and differ from the start (also as the other MRP set)
``omega_BN_B_goal``   goal body rate in B, rad/s, 3 numbers, norm <= 1
``Omega_start``       initial wheel speeds, rad/s, one per wheel, each in -1000..1000
                      (default zeros)
``N``                 grid nodes per semi-axis, integer 2..20 (default 7)
``omega_avg``         mean rate of the time law, rad/s, 1e-4..1 (default 0.03)
``fit``               ``"interp"`` or ``"lsq"``
``n_ctrl``            least-squares control points, integer 5..200 (omit for q + 2)
``time_law``          ``"chord"`` or ``"rate"``
``samples``           cost samples, integer 10..10000 (default 100)
``wheel_method``      ``"exact"`` or ``"rk4"``
``eta``               regeneration efficiency of C2, 0..1 (default 0)
====================  =============================================================

Every number must be finite and inside its range (docs/limits.md); a file that breaks a
rule, is not valid JSON/TOML, nests too deeply or holds an integer of more than 4300
digits is refused with one line naming the field and the rule (exit 2).

Example (TOML)::

    name = "demo"
    spacecraft = "three_wheel"
    sigma_BN_start = [0.0, 0.0, 0.0]
    sigma_BN_goal = [0.0, -0.22, 0.735]
    omega_BN_B_start = [0.0, 0.0, 0.03]
    N = 7

    [[constraints]]
    type = "keep_out"
    boresight_B = [1.0, 0.0, 0.0]
    direction_N = [0.309, 0.911, 0.273]
    half_angle_deg = 20.0
"""

from __future__ import annotations

import json
import os
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from attgym import io as _io
from attgym.io import atomic_open, atomic_write_text, load_json
from attgym.model.constraints import constraint_from_dict
from attgym.model.limits import is_finite_real, is_integer, short_repr
from attgym.model.scenario import Scenario
from attgym.model.spacecraft import Spacecraft

__all__ = [
    "SCENARIO_EPILOG",
    "CLIError",
    "atomic_open",
    "atomic_savefig",
    "atomic_write_text",
    "load_scenario_file",
    "output_folder",
    "parse_scenario_dict",
    "trajectory_csv_text",
    "version",
]


class CLIError(Exception):
    """A usage or input error: printed as one line, exit code 2."""


#: Help epilog of subcommands that read a scenario file.
SCENARIO_EPILOG = (__doc__ or "").split("Scenario files\n--------------\n", 1)[1]

_PRESETS: dict[str, Callable[[], Spacecraft]] = {
    "three_wheel": Spacecraft.three_wheel,
    "four_wheel": Spacecraft.four_wheel,
}

_VEC3 = ("sigma_BN_start", "omega_BN_B_start", "sigma_BN_goal", "omega_BN_B_goal")
_INTS = ("N", "samples", "schema")
_REALS = ("omega_avg", "eta")
_CHOICES = {
    "fit": ("interp", "lsq"),
    "time_law": ("chord", "rate"),
    "wheel_method": ("exact", "rk4"),
}


_is_real = is_finite_real
_is_int = is_integer


def _spacecraft(value: Any) -> Spacecraft:
    if isinstance(value, str):
        if value not in _PRESETS:
            raise CLIError(
                f"field 'spacecraft': unknown preset {value!r}; use one of {sorted(_PRESETS)}"
            )
        return _PRESETS[value]()
    if not isinstance(value, dict):
        raise CLIError(
            "field 'spacecraft': must be a preset name ('three_wheel', 'four_wheel') or a table "
            f"with I_B, Gs_B, I_ws, I_wt; got {type(value).__name__}"
        )
    need = ("I_B", "Gs_B", "I_ws", "I_wt")
    missing = [k for k in need if k not in value]
    extra = sorted(set(value) - set(need))
    if missing or extra:
        raise CLIError(
            f"field 'spacecraft': needs exactly the fields {list(need)}"
            + (f"; missing {missing}" if missing else "")
            + (f"; unknown {extra}" if extra else "")
        )
    try:
        return Spacecraft.from_dict(value)
    except (ValueError, TypeError) as exc:
        raise CLIError(f"field 'spacecraft': {exc}") from None


def parse_scenario_dict(d: Any) -> Scenario:
    """Validate a scenario mapping field by field and build the :class:`Scenario`.

    Parameters
    ----------
    d : dict
        The file's content (:meth:`Scenario.to_dict` schema; ``spacecraft`` may also be
        a preset name).

    Returns
    -------
    Scenario

    Raises
    ------
    CLIError
        Naming the field and the rule it breaks.
    """
    if not isinstance(d, dict):
        raise CLIError(f"the scenario must be a table/object of fields, got {type(d).__name__}")
    known = set(Scenario.__dataclass_fields__) | {"schema"}
    unknown = sorted(set(d) - known)
    if unknown:
        raise CLIError(f"unknown field(s) {unknown}; valid fields are {sorted(known)}")
    out: dict[str, Any] = dict(d)
    if "spacecraft" in d:
        out["spacecraft"] = _spacecraft(d["spacecraft"]).to_dict()
    if "constraints" in d:
        cons = d["constraints"]
        if not isinstance(cons, list):
            raise CLIError(
                f"field 'constraints': must be a list of tables, got {type(cons).__name__}"
            )
        parsed = []
        for m, c in enumerate(cons):
            try:
                parsed.append(constraint_from_dict(c).to_dict())
            except (ValueError, TypeError) as exc:
                raise CLIError(f"field 'constraints[{m}]': {exc}") from None
        out["constraints"] = parsed
    for k in _VEC3:
        if k in d:
            v = d[k]
            if not (isinstance(v, list) and len(v) == 3 and all(_is_real(x) for x in v)):
                raise CLIError(
                    f"field {k!r}: must be a list of 3 finite numbers, got {short_repr(v)}"
                )
    if "Omega_start" in d and d["Omega_start"] is not None:
        v = d["Omega_start"]
        if not (isinstance(v, list) and all(_is_real(x) for x in v)):
            raise CLIError(
                "field 'Omega_start': must be a list of finite numbers (rad/s), got "
                + short_repr(v)
            )
    for k in _INTS:
        if k in d and not _is_int(d[k]):
            raise CLIError(f"field {k!r}: must be an integer, got {short_repr(d[k])}")
    if "n_ctrl" in d and d["n_ctrl"] is not None and not _is_int(d["n_ctrl"]):
        raise CLIError(
            f"field 'n_ctrl': must be an integer 5..200 or omitted, got {short_repr(d['n_ctrl'])}"
        )
    for k in _REALS:
        if k in d and not _is_real(d[k]):
            raise CLIError(f"field {k!r}: must be a finite number, got {short_repr(d[k])}")
    for k, allowed in _CHOICES.items():
        if k in d and d[k] not in allowed:
            raise CLIError(f"field {k!r}: must be one of {list(allowed)}, got {short_repr(d[k])}")
    if "name" in d and not isinstance(d["name"], str):
        raise CLIError(f"field 'name': must be a string, got {short_repr(d['name'])}")
    try:
        return Scenario.from_dict(out)
    except (ValueError, TypeError, KeyError) as exc:
        msg = str(exc)
        if "start attitude" in msg:
            msg = f"field 'sigma_BN_start': {msg}"
        elif "goal attitude" in msg:
            msg = f"field 'sigma_BN_goal': {msg}"
        raise CLIError(msg) from None


def load_scenario_file(path: str | os.PathLike[str]) -> Scenario:
    """Read a scenario from a JSON or TOML file (schema in the module docstring).

    Parameters
    ----------
    path : path-like
        ``.json`` or ``.toml``.

    Returns
    -------
    Scenario

    Raises
    ------
    CLIError
        If the file is missing, not valid JSON/TOML, or a field breaks its rule; the
        message names the file and the field.
    """
    p = Path(path)
    if not p.is_file():
        raise CLIError(f"scenario file {str(p)!r} does not exist")
    suffix = p.suffix.lower()
    if suffix not in (".json", ".toml"):
        raise CLIError(
            f"scenario file {str(p)!r}: use a .json or .toml file, got {suffix or 'no extension'!r}"
        )
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CLIError(f"scenario file {str(p)!r}: cannot read it: {exc}") from None
    kind = "JSON" if suffix == ".json" else "TOML"
    try:
        data = load_json(text) if suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise CLIError(f"scenario file {str(p)!r}: invalid {kind}: {exc}") from None
    except RecursionError:
        raise CLIError(
            f"scenario file {str(p)!r}: invalid {kind}: nested too deeply (a scenario is a "
            "flat table of fields)"
        ) from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        msg = str(exc).split("; use sys.set_int_max_str_digits", 1)[0]
        raise CLIError(f"scenario file {str(p)!r}: invalid {kind}: {msg}") from None
    try:
        sc = parse_scenario_dict(data)
    except CLIError as exc:
        raise CLIError(f"scenario file {str(p)!r}: {exc}") from None
    if not sc.name:  # a file name that is not UTF-8 keeps its bytes as escapes
        sc = sc.replace(name=p.stem.encode("utf-8", "backslashreplace").decode("utf-8"))
    return sc


# -- atomic output --------------------------------------------------------------------------


def output_folder(path: str | os.PathLike[str], what: str = "--out") -> Path:
    """Check an output folder before the work starts (:func:`attgym.io.check_output_folder`).

    Raises
    ------
    CLIError
        If ``path`` is an existing file, can not be created or is not writable.
    """
    try:
        return _io.check_output_folder(path, what)
    except _io.OutputFolderError as exc:
        raise CLIError(str(exc)) from None


def atomic_savefig(fig: Any, path: str | os.PathLike[str], dpi: float = 120.0) -> Path:
    """Save a matplotlib figure as PNG atomically; returns the path."""
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=dpi)
    return Path(path)


# -- CSV ------------------------------------------------------------------------------------------
def trajectory_csv_text(evaluation: Any) -> str:
    """Time series of an evaluation as CSV, one header row with units.

    Columns: ``t [s]``, ``sigma1..3 [-]`` (MRP ``sigma_BN``, short sets),
    ``omega1..3 [rad/s]`` and ``omega_dot1..3 [rad/s^2]`` (in B), ``Omega1..M [rad/s]``
    (wheel speeds relative to the body), ``u_s1..M [N m]`` (motor torques),
    ``W1..M [W]`` (motor powers).

    Parameters
    ----------
    evaluation : Evaluation

    Returns
    -------
    str
    """
    ev = evaluation
    M = ev.Omega.shape[1]
    cols = (
        ["t [s]"]
        + [f"sigma{i} [-]" for i in (1, 2, 3)]
        + [f"omega{i} [rad/s]" for i in (1, 2, 3)]
        + [f"omega_dot{i} [rad/s^2]" for i in (1, 2, 3)]
        + [f"Omega{m} [rad/s]" for m in range(1, M + 1)]
        + [f"u_s{m} [N m]" for m in range(1, M + 1)]
        + [f"W{m} [W]" for m in range(1, M + 1)]
    )
    data = np.column_stack([ev.t, ev.sigma, ev.omega, ev.omega_dot, ev.Omega, ev.u_s, ev.W])
    lines = [",".join(cols)]
    lines.extend(",".join(f"{x:.17g}" for x in row) for row in data)
    return "\n".join(lines) + "\n"


def version() -> str:
    """The installed attgym's version (``"unknown"`` when it is not installed)."""
    try:
        from importlib.metadata import version as _dist_version

        return _dist_version("attgym")
    except Exception:  # pragma: no cover - not installed
        return "unknown"
