"""A gust-load-alleviation controller: a strictly proper linear control law from sensor outputs to control
commands, continuous and discretised for the time model's step, with its file form.

Continuous:  ξ' = A ξ + B y_s,  δ_cmd = C ξ  (y_s the sensor outputs in their units, δ_cmd [rad]).
Discrete (the sampled loop of ``simulate --controller``): the sensors are sampled at t_n and held over
the step (zero-order hold), ξ[n+1] = e^{A dt} ξ[n] + Γ(dt) B y_s[n], δ_cmd[n] = C ξ[n], held over
[t_n, t_n+1) by the model's own hold: no algebraic loop (the commands reach the accelerations directly).

File (JSON, one object): ``format`` = ``"machgust-controller"``, ``version`` 1, ``dt_s`` [s],
``sensors`` and ``commands`` (output and input names of the time model), ``continuous`` and
``discrete``: {``a``, ``b``, ``c``} as nested lists, ``scenario`` (its name), ``plant_sha256`` (the
discrete time model it was designed on) and ``design`` (the design's settings and figures).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg import expm

from machgust.errors import InputError

FORMAT = "machgust-controller"
VERSION = 1


@dataclass(frozen=True, eq=False)
class Controller:
    """A strictly proper control law (the module docstring).

    Attributes
    ----------
    a, b, c : float (n_k, n_k), (n_k, n_s), (n_c, n_k) — the continuous law.
    sensors : output names of the time model it reads (n_s). ``commands``: its outputs,
        ``delta_<name>_cmd_rad`` (n_c).
    dt_s : the step of its discrete form [s]; ``ad``, ``bd``: e^{A dt} and Γ(dt) B.
    meta : the design's settings and figures (JSON-able), kept in the file.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    sensors: tuple[str, ...]
    commands: tuple[str, ...]
    dt_s: float
    ad: np.ndarray
    bd: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        n = self.a.shape[0]
        shapes = {"a": (n, n), "b": (n, len(self.sensors)), "c": (len(self.commands), n), "ad": (n, n),
                  "bd": (n, len(self.sensors))}
        for name, shape in shapes.items():
            arr = getattr(self, name)
            if arr.shape != shape:
                raise InputError(f"controller.{name}: shape {arr.shape}, expected {shape}")
            if not np.all(np.isfinite(arr)):
                raise InputError(f"controller.{name}: contains NaN or inf")
        if not (math.isfinite(self.dt_s) and self.dt_s > 0):
            raise InputError(f"controller.dt_s: {self.dt_s} must be a positive step [s]")

    @classmethod
    def from_continuous(cls, a, b, c, sensors, commands, dt_s: float, meta: dict[str, Any] | None = None
                        ) -> Controller:
        """Return the law with its zero-order-hold discretisation at ``dt_s`` [s]."""
        a, b, c = (np.atleast_2d(np.asarray(m, float)) for m in (a, b, c))
        n, m = b.shape
        aug = np.zeros((n + m, n + m))
        aug[:n, :n], aug[:n, n:] = a * dt_s, b * dt_s
        e = expm(aug)
        return cls(a, b, c, tuple(sensors), tuple(commands), float(dt_s), e[:n, :n].copy(), e[:n, n:].copy(),
                   dict(meta or {}))

    @property
    def order(self) -> int:
        return int(self.a.shape[0])

    def summary(self, file: str | None) -> dict[str, Any]:
        """Return the law's entry of a run's JSON object: ``file`` (its path, or None), ``order``,
        ``sensors``, ``commands``."""
        return {"file": file, "order": self.order, "sensors": list(self.sensors), "commands": list(self.commands)}

    def frequency_response(self, omega) -> np.ndarray:
        """Return K(iω) = C (iωI − A)⁻¹ B of the continuous law, complex (n_ω, n_c, n_s)."""
        omega = np.asarray(omega, float)
        lam, v = np.linalg.eig(self.a)
        cv, wb = self.c @ v, np.linalg.solve(v, self.b)
        return np.einsum("ck,wk,ks->wcs", cv, 1.0 / (1j * omega[:, None] - lam[None, :]), wb)

    def to_json(self) -> dict[str, Any]:
        """Return the file's JSON object (the module docstring)."""
        return {"format": FORMAT, "version": VERSION, "dt_s": self.dt_s, "sensors": list(self.sensors),
                "commands": list(self.commands),
                "continuous": {"a": self.a.tolist(), "b": self.b.tolist(), "c": self.c.tolist()},
                "discrete": {"a": self.ad.tolist(), "b": self.bd.tolist(), "c": self.c.tolist()},
                **self.meta}

    def write(self, path: str | PathLike[str]) -> Path:
        """Write the controller file (JSON, a new file) and return its path."""
        from machgust.records.files import atomic_write_text

        return atomic_write_text(Path(path), json.dumps(self.to_json(), indent=1) + "\n")


def as_controller(controller: str | PathLike[str] | Controller) -> tuple[Controller, str | None]:
    """Return (the law, its file's path or None): ``controller`` itself, or read from its file
    (:func:`read_controller`)."""
    if isinstance(controller, Controller):
        return controller, None
    return read_controller(controller), str(controller)


def read_controller(path: str | PathLike[str]) -> Controller:
    """Return the controller of a file written by :meth:`Controller.write`.

    Raises
    ------
    InputError
        On a missing or unreadable file, or a key missing or malformed (the message names it).
    """
    path = Path(path)
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"--controller: cannot read {path} ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"--controller: {path} is not a JSON controller file ({exc})") from None
    return parse_controller(obj, f"--controller: {path}")


def parse_controller(obj: Any, where: str) -> Controller:
    """Return the controller of a file's JSON object ``obj`` (:meth:`Controller.to_json`); ``where`` opens
    each error message (the option and file, or the log it came from).

    Raises
    ------
    InputError
        On a key missing or malformed (the message names it).
    """
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        raise InputError(f"{where}: 'format' must be {FORMAT!r}")
    if obj.get("version") != VERSION:
        raise InputError(f"{where}: 'version' {obj.get('version')!r} is not {VERSION}")

    def matrix(section: str, key: str) -> np.ndarray:
        try:
            arr = np.array(obj[section][key], float)
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{where}: '{section}.{key}' is missing or not a matrix of numbers") from None
        return arr.reshape(arr.shape[0], -1) if arr.ndim >= 1 and arr.size else np.zeros((0, 0))

    try:
        sensors, commands, dt = tuple(map(str, obj["sensors"])), tuple(map(str, obj["commands"])), float(obj["dt_s"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{where}: 'sensors', 'commands' and 'dt_s' are required") from None
    meta = {k: v for k, v in obj.items() if k not in ("format", "version", "dt_s", "sensors", "commands",
                                                      "continuous", "discrete")}
    return Controller(matrix("continuous", "a"), matrix("continuous", "b"), matrix("continuous", "c"), sensors,
                      commands, dt, matrix("discrete", "a"), matrix("discrete", "b"), meta)
