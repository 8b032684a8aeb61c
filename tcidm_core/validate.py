"""Array checks shared by the plan types. Each raises a specific `PlanValidationError`."""

from __future__ import annotations

import numpy as np

from tcidm_core.errors import NonFiniteError, RotationError, ShapeError, TimeOrderError

ROTATION_TOL = 1e-6


def as_array(value: object, shape: tuple[int | None, ...], what: str) -> np.ndarray:
    """Return `value` as a float64 array of `shape` (None matches any size).

    Only numbers are numbers: strings, booleans, None, objects, complex values and ragged
    nestings are refused with what they were (a JSON `"0.5"` or `true` is not a coordinate)."""
    expected = f"{what}: expected numbers of shape {_fmt(shape)}"
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raise ShapeError(f"{expected}, got a ragged nesting (rows of different lengths)") from None
    if raw.dtype.kind not in "iuf":
        raise ShapeError(f"{expected}, got {_kind_name(raw)}")
    try:
        arr = raw.astype(np.float64)
    except (TypeError, ValueError, OverflowError) as exc:  # e.g. uint64 beyond float range
        raise ShapeError(f"{expected}, got values that are not floats ({exc})") from None
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise ShapeError(f"{what}: expected shape {_fmt(shape)}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise NonFiniteError(f"{what}: NaN or inf at index {bad}; all values must be finite")
    return arr


def _kind_name(arr: np.ndarray) -> str:
    """What a non-numeric array holds, in words, for an error message."""
    kind = arr.dtype.kind
    if kind == "b":
        return "booleans"
    if kind in "US":
        return "strings" if arr.ndim else f"the string {str(arr.item())[:40]!r}"
    if kind == "c":
        return "complex numbers"
    if kind == "O":
        items = {type(v).__name__ for v in arr.reshape(-1)[:1000]} if arr.size else set()
        if items == {"int"}:
            return "integers too large for a float"
        return "values of type " + ", ".join(sorted(items)) if items else "no values"
    return f"dtype {arr.dtype}"


def finite_number(value: object) -> bool:
    """A JSON / TOML number (int or float, not a bool) that is finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return bool(np.isfinite(float(value)))
    except OverflowError:  # an int beyond the float range
        return False


def check_times(times_s: np.ndarray, what: str = "times") -> None:
    """Times must be strictly increasing (seconds)."""
    if times_s.size > 1:
        steps = np.diff(times_s)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise TimeOrderError(
                f"{what}: must be strictly increasing, but t[{k}]={times_s[k]:.6g} s "
                f">= t[{k + 1}]={times_s[k + 1]:.6g} s"
            )


def check_poses(T: np.ndarray, what: str, tol: float = ROTATION_TOL) -> None:
    """Each 4x4 pose must have an orthonormal rotation (det +1) and last row [0, 0, 0, 1]."""
    R = T[:, :3, :3]
    ortho = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = np.flatnonzero((ortho > tol) | (np.abs(det - 1.0) > tol))
    if bad.size:
        k = int(bad[0])
        raise RotationError(
            f"{what}[{k}]: rotation is not orthonormal with det +1 "
            f"(|R^T R - I|max={ortho[k]:.3g}, det={det[k]:.6g}, tolerance {tol:g})"
        )
    last = np.abs(T[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
    bad = np.flatnonzero(last > tol)
    if bad.size:
        k = int(bad[0])
        raise RotationError(f"{what}[{k}]: last row must be [0, 0, 0, 1], got {T[k, 3].tolist()}")


def _fmt(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
