"""A checkpoint's ``wp.struct`` fields: saved by iterating each struct's declared fields (a field added to a
struct is included without touching this module), checked against the live run's structs touching nothing, then
restored in place; and the one-line error of a damaged or foreign checkpoint (:func:`refuse`)."""

from __future__ import annotations

import numpy as np
import warp as wp

from .errors import ConfigError

__all__ = ["Entries", "assign_struct", "check_counter", "check_struct", "refuse", "restore_struct", "save_struct"]


def save_struct(obj, prefix: str, out: dict[str, np.ndarray]) -> None:
    """Host copies of every field of the struct instance ``obj`` into ``out`` as ``prefix.field`` (nested structs
    as ``prefix.field.sub``); an unset (null) array field is stored as an empty marker so restore leaves it unset."""
    for name, var in obj._cls.vars.items():
        key = f"{prefix}.{name}"
        value = getattr(obj, name)
        if wp.types.is_array(var.type):
            out[key] = np.array([]) if value is None else value.numpy().copy()
            if value is None:
                out[key + ".__null__"] = np.array(True)
        elif _is_struct(var.type):
            save_struct(value, key, out)
        else:
            out[key] = np.array(value, dtype=_scalar_dtype(var.type), copy=True)  # a vector field is a ctypes buffer: copy it


class Entries(dict):
    """A checkpoint's arrays by entry name; ``label`` names the file in every error (``--resume = 'ck.npz'``)."""

    label = "checkpoint"


def refuse(data, entry: str, what: str):
    """The one-line error of a damaged or foreign checkpoint: the file, the entry, what is wrong."""
    raise ConfigError(f"{getattr(data, 'label', 'checkpoint')}: {entry}: {what}")


def check_struct(obj, prefix: str, data) -> None:
    """Checks, touching nothing, that ``data`` holds every field of the live struct ``obj`` as :func:`restore_struct`
    needs it: each array of the live array's dtype and shape (null where the live one is null), each scalar or
    vector of its size, every float finite."""
    for name, var in obj._cls.vars.items():
        key = f"{prefix}.{name}"
        if _is_struct(var.type):
            check_struct(getattr(obj, name), key, data)
            continue
        if key not in data:
            refuse(data, key, "missing (damaged, or written by another warpfly version)")
        value = data[key]
        if not isinstance(value, np.ndarray) or value.dtype.kind not in "biuf":
            refuse(data, key, f"not a numeric array ({getattr(value, 'dtype', type(value).__name__)})")
        if wp.types.is_array(var.type):
            current = getattr(obj, name)
            null = f"{key}.__null__" in data
            if current is None or null:
                if (current is None) != null:
                    refuse(data, key, "set where the run has none" if current is None else "unset where the run has one")
                continue
            want = np.dtype(_scalar_dtype(var.type.dtype))
            shape = _host_shape(current)
        else:
            want = np.dtype(_scalar_dtype(var.type))
            shape = tuple(getattr(var.type, "_shape_", ()))
        if value.dtype != want:
            refuse(data, key, f"dtype {value.dtype}, the run's is {want}")
        if value.shape != shape:
            refuse(data, key, f"shape {value.shape}, the run's is {shape}")
        if value.dtype.kind == "f" and not np.isfinite(value).all():
            refuse(data, key, "holds values that are not finite (NaN or infinity)")


def restore_struct(obj, prefix: str, data) -> None:
    """Sets every field of ``obj`` from ``data`` (as :func:`save_struct` wrote it), once :func:`check_struct` found
    every field of the live struct's dtype and shape: arrays are overwritten in place (so CUDA graphs and other
    holders of the array see the restored values), never replaced by arrays of another size."""
    check_struct(obj, prefix, data)
    assign_struct(obj, prefix, data)


def assign_struct(obj, prefix: str, data) -> None:
    for name, var in obj._cls.vars.items():
        key = f"{prefix}.{name}"
        if _is_struct(var.type):
            assign_struct(getattr(obj, name), key, data)
            continue
        value = data[key]
        if wp.types.is_array(var.type):
            current = getattr(obj, name)
            if current is not None:
                current.assign(value)
        elif wp.types.type_is_vector(var.type) or wp.types.type_is_matrix(var.type):
            setattr(obj, name, var.type(*np.asarray(value).ravel().tolist()))
        else:
            setattr(obj, name, value.item())


def _is_struct(t) -> bool:
    return not wp.types.is_array(t) and isinstance(getattr(t, "vars", None), dict)  # a wp.struct class


def _scalar_dtype(t):
    base = getattr(t, "_wp_scalar_type_", t)
    return wp.dtype_to_numpy(base)


def _host_shape(arr: wp.array) -> tuple:
    """The shape of ``arr.numpy()`` (a vector or matrix dtype adds its own axes)."""
    return tuple(arr.shape) + tuple(getattr(arr.dtype, "_shape_", ()))



def check_counter(data, key: str, lo: int = 0) -> int:
    if key not in data:
        refuse(data, key, "missing (damaged, or written by another warpfly version)")
    v = data[key]
    if not isinstance(v, np.ndarray) or v.dtype.kind not in "iu" or v.size != 1:
        refuse(data, key, f"not a whole number ({getattr(v, 'dtype', '?')} {getattr(v, 'shape', '')})")
    k = int(v.ravel()[0])
    if k < lo:
        refuse(data, key, f"= {k}: must be at least {lo}")
    return k

