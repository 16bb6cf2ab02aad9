"""Robot models from `robots:` entries (or Python values): every key checked, each error
naming the key, with a hint.

`make_robot(entry, evaluate, folder)` makes the model an entry describes (`evaluate` turns a
number, list or expression into a float array; `folder` is where a urdf file is read);
`robot(model)` does the same for Python values: a preset's name or an entry as a mapping.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import BlocksimError, ParameterError
from .dynamics import Inertials
from .presets import PRESETS, preset, tensor
from .robots import TASKS, Planar, Robot, _choice_hint
from .rotations import transform
from .serial import DH, Chain


def _numbers(spec: dict, key: str, evaluate, shape=None, what: str = "", param: str = "") -> np.ndarray:
    """evaluate(spec[key]) as a finite float array of `shape` (None: any length); errors name `param`."""
    param, name = param or key, f"{param}.{key}" if param else key
    try:
        value = np.asarray(evaluate(spec[key]), dtype=float)
    except (TypeError, ValueError) as error:
        if isinstance(error, ParameterError) and error.param is None:
            error.param = param                  # the evaluator's error, now naming the key
        if isinstance(error, BlocksimError):
            raise
        raise ParameterError(param, f"{name} must be numbers, got {spec[key]!r}") from None
    if shape is not None and (value.ndim != len(shape) or
                              any(s is not None and s != v for s, v in zip(shape, value.shape))):
        raise ParameterError(param, f"{name} must be {what}, got shape {value.shape}")
    if not np.all(np.isfinite(value)):
        raise ParameterError(param, f"{name} must be finite, got {value.tolist()}")
    return value


def _check_keys(spec: dict, model: str, allowed: tuple[str, ...]) -> None:
    """Every key of spec is 'model' or one of `allowed`."""
    for key in spec:
        if key != "model" and key not in allowed:
            hint = _choice_hint(key, allowed, f"robot model '{model}' takes: {', '.join(allowed)}")
            raise ParameterError(key, f"unknown parameter '{key}' for robot model '{model}'", hint=hint)


def _options(spec: dict, evaluate, n: int) -> dict:
    """The keys every model may take: qlim, task; and base, tool (not for planar)."""
    options = {}
    if spec.get("qlim") is not None:
        qlim = _numbers(spec, "qlim", evaluate, (n, 2), f"{n} rows of [lower, upper]")
        for i, (lower, upper) in enumerate(qlim):
            if lower > upper:
                raise ParameterError("qlim", f"qlim[{i}] has lower {lower:g} > upper {upper:g}")
        options["qlim"] = qlim
    if "task" in spec:
        if spec["task"] not in TASKS:
            raise ParameterError("task", f"unknown task '{spec['task']}'",
                                 hint=_choice_hint(spec["task"], TASKS))
        options["task"] = spec["task"]
    for key in ("base", "tool"):
        if spec.get(key) is not None:
            options[key] = _transform(spec, key, evaluate)
    return options


def _transform(spec: dict, key: str, evaluate) -> np.ndarray:
    """A 4x4 homogeneous transform, given as a matrix or as {xyz: [x, y, z], rpy: [r, p, y]}."""
    value = spec[key]
    if isinstance(value, dict):
        for part in value:
            if part not in ("xyz", "rpy"):
                raise ParameterError(key, f"{key} has unknown key '{part}'", hint="use xyz and rpy (radians)")
        xyz, rpy = (_numbers(value, part, evaluate, (3,), "3 values", key) if part in value
                    else np.zeros(3) for part in ("xyz", "rpy"))
        return transform(xyz, rpy)
    T = _numbers(spec, key, evaluate, (4, 4), "a 4x4 matrix or {xyz: [x, y, z], rpy: [roll, pitch, yaw]}")
    if not np.allclose(T[3], [0, 0, 0, 1]):
        raise ParameterError(key, f"{key} must have last row [0, 0, 0, 1], got {T[3].tolist()}")
    if not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6) or np.linalg.det(T[:3, :3]) < 0:
        raise ParameterError(key, f"{key} rotation (its top-left 3x3) is not a rotation matrix",
                             hint="its columns must be orthonormal with determinant +1")
    return T


def _nonnegative(values: np.ndarray, key: str) -> np.ndarray:
    if np.any(values < 0):
        raise ParameterError(key, f"{key} must be >= 0, got {values.tolist()}")
    return values


def _planar_inertials(spec: dict, evaluate, links: np.ndarray) -> Inertials | None:
    """masses; com, each centre of mass's distance from its joint along the link (default
    half of it); inertias about them (default a thin rod's m l²/12); gravity in the plane."""
    n = links.size
    if spec.get("masses") is None:
        for key in ("com", "inertias", "gravity"):
            if spec.get(key) is not None:
                raise ParameterError(key, f"{key} needs masses", hint=f"give masses: one per link ({n})")
        return None
    per_link = {key: _nonnegative(_numbers(spec, key, evaluate, (n,), f"one value per link ({n})"), key)
                for key in ("masses", "com", "inertias") if spec.get(key) is not None}
    m = per_link["masses"]
    com = per_link.get("com", links / 2)
    inertia = per_link.get("inertias", m * links ** 2 / 12)
    gravity = (_numbers(spec, "gravity", evaluate, (2,), "[gx, gy]") if spec.get("gravity") is not None
               else np.array([0.0, -9.81]))
    return Inertials.of(m, r=np.stack((com, 0 * com, 0 * com), axis=-1),
                        I=[np.diag([0.0, I, I]) for I in inertia], gravity=[*gravity, 0.0])


LINK_KEYS = ("m", "r", "I", "Jm", "G", "B", "Tc")


def _link_values(entry, i: int, evaluate) -> dict:
    """One `dynamics:` entry {m, r, I, Jm, G, B, Tc}, roboticstoolbox-python's defaults for the rest."""
    if not isinstance(entry, dict):
        raise ParameterError("dynamics", f"dynamics[{i}] must be a mapping such as "
                                         "{m: 1.0, r: [0, 0, 0.1], I: [0.01, 0.01, 0.001, 0, 0, 0]}")
    for key in entry:
        if key not in LINK_KEYS:
            raise ParameterError("dynamics", f"dynamics[{i}] has unknown key '{key}'",
                                 hint=_choice_hint(key, LINK_KEYS, f"a link takes: {', '.join(LINK_KEYS)}"))
    forms = {"m": ((), "a number"), "r": ((3,), "[x, y, z]"), "I": (None, ""), "Jm": ((), "a number"),
             "G": ((), "a number"), "B": ((), "a number"), "Tc": (None, "")}
    values = {}
    for key, (shape, what) in forms.items():
        if entry.get(key) is not None:
            try:
                values[key] = _numbers(entry, key, evaluate, shape, what, f"dynamics[{i}]")
            except ParameterError as error:
                error.param = "dynamics"                  # the line of the dynamics: key
                raise
    I, Tc = values.get("I", np.zeros(3)), values.get("Tc", np.zeros(1)).ravel()
    if I.shape not in ((3,), (6,), (3, 3)):
        raise ParameterError("dynamics", f"dynamics[{i}].I must be [Ixx, Iyy, Izz, Ixy, Iyz, Ixz], "
                                         f"got {I.tolist()}", hint="or [Ixx, Iyy, Izz] on principal axes")
    if Tc.size not in (1, 2):
        raise ParameterError("dynamics", f"dynamics[{i}].Tc must be Tc or [Tc+, Tc-], got {Tc.tolist()}")
    values["I"], values["Tc"] = tensor(I), np.array([Tc[0], -Tc[0]]) if Tc.size == 1 else Tc
    I = values["I"]
    if values.get("m", 0.0) < 0 or not np.allclose(I, I.T) or np.linalg.eigvalsh(I)[0] < -1e-12:
        raise ParameterError("dynamics", f"dynamics[{i}] must have m >= 0 and I symmetric "
                                         "positive semi-definite")
    return values


def _dynamics(spec: dict, evaluate, n: int, inertials: Inertials | None = None) -> Inertials | None:
    """`dynamics:` (one entry per link) or the given inertials, with `gravity` (3 values)."""
    if spec.get("dynamics") is not None:
        entries = spec["dynamics"]
        if not isinstance(entries, list) or len(entries) != n:
            raise ParameterError("dynamics", f"dynamics must be a list of {n} entries, one per link",
                                 hint="each {m, r: [x, y, z], I: [Ixx, Iyy, Izz, Ixy, Iyz, Ixz], "
                                      "Jm, G, B, Tc}, as roboticstoolbox-python names them")
        links = [_link_values(entry, i, evaluate) for i, entry in enumerate(entries)]
        inertials = Inertials.of(**{key: [link.get(key, default) for link in links]
                                    for key, default in (("m", 0.0), ("r", np.zeros(3)), ("I", np.zeros((3, 3))),
                                                         ("Jm", 0.0), ("G", 1.0), ("B", 0.0), ("Tc", np.zeros(2)))})
    if spec.get("gravity") is None:
        return inertials
    if inertials is None:
        raise ParameterError("gravity", "gravity needs dynamic parameters",
                             hint="give dynamics: one entry {m, r, I, ...} per link")
    return replace(inertials, gravity=_numbers(spec, "gravity", evaluate, (3,), "[gx, gy, gz]"))


def _make_planar(spec: dict, evaluate) -> Planar:
    _check_keys(spec, "planar", ("links", "qlim", "task", "masses", "com", "inertias", "gravity"))
    if spec.get("links") is None:
        raise ParameterError("links", "robot model 'planar' needs 'links'",
                             hint="give the link lengths, e.g. links: [1.0, 0.8]")
    links = _numbers(spec, "links", evaluate, (None,), "a list of link lengths")
    if links.size == 0:
        raise ParameterError("links", "links must have at least one length")
    if links.size > 1000:  # Planar keeps n x n matrices: 10**5 links would need 80 GB
        raise ParameterError("links", f"{links.size} links are too many (at most 1000)")
    for i, length in enumerate(links):
        if length <= 0:
            raise ParameterError("links", f"links[{i}] is {length:g}; link lengths must be positive")
    return Planar(links, inertials=_planar_inertials(spec, evaluate, links),
                  **_options(spec, evaluate, links.size))


def _rows(spec: dict, evaluate) -> np.ndarray:
    """The (n, 3) DH table of rows [d, a, alpha]."""
    if spec.get("rows") is None:
        raise ParameterError("rows", "robot model 'dh' needs 'rows'",
                             hint="one row [d, a, alpha] per joint, e.g. rows: [[0.3, 0, pi/2], [0, 0.5, 0]]")
    raw = spec["rows"]
    rows = [evaluate(row) for row in raw] if isinstance(raw, list) else list(np.asarray(evaluate(raw), float))
    if not rows:
        raise ParameterError("rows", "rows must have at least one row [d, a, alpha]")
    for i, row in enumerate(rows):
        row = np.asarray(row, dtype=float)
        if row.shape != (3,):
            raise ParameterError("rows", f"rows[{i}] must be [d, a, alpha], got {row.size} values",
                                 hint="the joint variable is theta (R) or d (P); "
                                      "give fixed angles in 'theta'")
        if not np.all(np.isfinite(row)):
            raise ParameterError("rows", f"rows[{i}] must be finite, got {row.tolist()}")
    return np.array(rows, dtype=float)


def _joints(spec: dict, n: int) -> str:
    """The joint types, one letter R or P per row (default all R)."""
    joints = spec.get("joints", "R" * n)
    if not isinstance(joints, str):
        raise ParameterError("joints", f"joints must be a string of R and P, e.g. 'RRP', got {joints!r}")
    for i, letter in enumerate(joints):
        if letter.upper() not in "RP":
            raise ParameterError("joints",
                                 f"joints[{i}] is '{letter}'; a joint is R (revolute) or P (prismatic)")
    if len(joints) != n:
        raise ParameterError("joints", f"joints has {len(joints)} letters but rows has {n} rows",
                             hint="one letter R or P per row")
    return joints.upper()


def _make_dh(spec: dict, evaluate) -> DH:
    _check_keys(spec, "dh", ("rows", "joints", "offsets", "theta", "convention",
                             "base", "tool", "qlim", "task", "dynamics", "gravity"))
    rows = _rows(spec, evaluate)
    n = len(rows)
    joints = _joints(spec, n)
    convention = spec.get("convention", "standard")
    if convention not in ("standard", "modified"):
        raise ParameterError("convention", f"unknown DH convention '{convention}'",
                             hint=_choice_hint(convention, ("standard", "modified")))
    vectors = {key: _numbers(spec, key, evaluate, (n,), f"one value per joint ({n})")
               for key in ("offsets", "theta") if spec.get(key) is not None}
    return DH(rows, joints, convention=convention, inertials=_dynamics(spec, evaluate, n),
              **vectors, **_options(spec, evaluate, n))


def _preset_maker(name: str):
    def make(spec: dict, evaluate, folder=None) -> DH:
        _check_keys(spec, name, ("base", "tool", "qlim", "task", "dynamics", "gravity"))
        n = len(PRESETS[name]["rows"])
        inertials = _dynamics(spec, evaluate, n, PRESETS[name].get("inertials"))
        return preset(name, inertials=inertials, **_options(spec, evaluate, n))
    make.__doc__ = PRESETS[name]["doc"]
    return make


def _make_urdf(spec: dict, evaluate, folder=None) -> Chain:
    """The chain of a URDF file from link `base` to link `tip`; the file is named relative to
    `folder` (the diagram's) and must be inside it."""
    _check_keys(spec, "urdf", ("file", "base", "tip", "tool", "qlim", "task", "gravity"))
    for key, example in (("file", "arm.urdf"), ("base", "base_link"), ("tip", "tool0")):
        if not isinstance(spec.get(key), str):
            raise ParameterError(key, f"robot model 'urdf' needs '{key}', the name of a "
                                      f"{'file' if key == 'file' else 'link'}", hint=f"e.g. {key}: {example}")
    if folder is None:
        raise ParameterError("file", "a urdf robot is read from its diagram's folder, which is not "
                                     "known here", hint="load the diagram from a file")
    inside = Path(folder).resolve()
    path = (inside / spec["file"]).resolve()
    if not path.is_relative_to(inside):
        raise ParameterError("file", f"file '{spec['file']}' is outside the diagram's folder",
                             hint="give a path relative to the diagram, inside its folder")
    from . import urdf  # (its XML parser imported only for a URDF robot)
    chain = urdf.read(path, spec["base"], spec["tip"])
    options = _options({k: v for k, v in spec.items() if k != "base"}, evaluate, len(chain.joints))
    options.setdefault("qlim", chain.qlim)
    options["tool"] = chain.tool @ options.get("tool", np.eye(4))
    return Chain(chain.origins, chain.axes, chain.joints, name=chain.name,
                 inertials=_dynamics(spec, evaluate, len(chain.joints), chain.inertials), **options)


_BUILDERS = {"planar": _make_planar, "dh": _make_dh, "urdf": _make_urdf,
             **{name: _preset_maker(name) for name in PRESETS}}


def make_robot(spec: dict, evaluate, folder=None) -> Robot:
    """The model of one `robots:` entry, e.g. {"model": "planar", "links": [1.0, 0.8]}.

    `evaluate(value)` turns a numeric YAML value into a float or float array; every numeric
    field goes through it. `folder` is the diagram's, where a urdf file is read from (None:
    no file may be read). Raises ParameterError naming the offending key.
    """
    models = sorted(_BUILDERS)
    if not isinstance(spec, dict) or "model" not in spec:
        raise ParameterError("model", "robot entry needs a 'model'", hint=f"use one of: {', '.join(models)}")
    model = spec["model"]
    if not isinstance(model, str) or model not in _BUILDERS:
        raise ParameterError("model", f"unknown robot model '{model}'", hint=_choice_hint(model, models))
    if model in ("urdf", *PRESETS):
        return _BUILDERS[model](spec, evaluate, folder)
    return _BUILDERS[model](spec, evaluate)


def robot(model, folder=None) -> Robot:
    """The model for Python code: a preset's name, or a `robots:` entry as a dict of numbers,
    e.g. robot({"model": "planar", "links": [1.0, 0.8], "masses": [1.0, 0.8]}). A urdf file is
    read from `folder` (default: the file's own; Python code may name any file).

    The model computes, on arrays with batch axes first: `fkine(q)` (the end effector's
    4 x 4 pose), `jacobian(q)` and `task_value(q)` for its task; with dynamic parameters,
    `inertia(q)`, `coriolis(q, qd)` (C(q, qd) qd), `gravity(q)`, `friction(qd)`,
    `inverse_dynamics(q, qd, qdd)`, `forward_dynamics(q, qd, tau)` and `jacobian_dot(q, qd)`
    (J'(q, qd) qd). A wrong entry raises DiagramError naming the key.
    """
    spec = {"model": model} if isinstance(model, str) else dict(model)
    if folder is None and spec.get("model") == "urdf" and isinstance(spec.get("file"), (str, Path)):
        path = Path(spec["file"]).resolve()
        folder, spec["file"] = path.parent, path.name
    return make_robot(spec, lambda value: np.asarray(value, dtype=float), folder)


__all__ = ["make_robot", "robot"]
