"""Compact float64 columns: a column held as integers plus the affine steps that give its values.

A DBC signal's value is cantools' ``raw * scale + offset`` in IEEE double (the raw integer itself
when the scaling is the identity), then the map's :func:`hydrolog.io.channelmap.to_si`.  A column
of such values on the reference clock is therefore exactly ``steps(raw)`` for integers ``raw``,
and holding ``raw`` in the narrowest integer dtype (int32 for lab4dof.dbc's angles and pressures,
int16 for its valve commands) takes a half to a quarter of the float64 column.

:func:`encode` takes a finished float64 column and the steps, and returns a :class:`ScaledArray`
only when decoding gives back every value **bit for bit** (checked on every element; NaN, only
the canonical quiet NaN, is the one integer the values never take); otherwise None, and the
column stays float64 (an interpolated column, a NaN with a payload, a value beyond 2**53).
:class:`ScaledArray` is a pandas ExtensionArray, so ``Log.frame`` stays a DataFrame: anything
that asks for numbers (``to_numpy(float)``, ``np.asarray``, a ufunc, arithmetic, comparison, a
reduction) gets the decoded float64 array, one column at a time; slicing, masks, ``take``,
``concat`` and ``copy`` work on the integers.  docs/reading.md ("Memory of a CAN read") and
docs/design.md (the Log contract) describe where it is used.
"""

from __future__ import annotations

import numbers
import operator

import numpy as np
import pandas as pd
from pandas.api.extensions import ExtensionArray, ExtensionDtype, take
from pandas.api.indexers import check_array_indexer

#: one affine step: ("*", c) multiplies by c, ("+", c) adds c, in float64, in order
Steps = tuple[tuple[str, float], ...]

#: integer dtypes tried, narrowest first
_RAW_DTYPES = tuple(np.dtype(d) for d in ("i1", "u1", "i2", "u2", "i4", "u4", "i8"))
#: raw integers beyond this are not all exact in float64, so they are never encoded
_EXACT = 2 ** 53
#: the one NaN bit pattern a compact column gives back (numpy's and Python's float("nan"))
_NAN_BITS = np.array([np.nan]).view(np.int64)[0]
#: elements decoded / checked together (bounded temporaries)
_BLOCK = 65536


def apply_steps(raw: np.ndarray, steps: Steps) -> np.ndarray:
    """float64 values of integers ``raw`` (any shape) through ``steps``, a fresh array."""
    v = raw.astype(np.float64)
    for op, c in steps:
        if op == "*":
            np.multiply(v, c, out=v)
        else:
            np.add(v, c, out=v)
    return v


def _invert(v: np.ndarray, steps: Steps) -> np.ndarray:
    """Nearest integers (as float64) that ``steps`` might take to ``v``; NaN stays NaN."""
    r = v.copy()
    for op, c in reversed(steps):
        if op == "*":
            np.divide(r, c, out=r)
        else:
            np.subtract(r, c, out=r)
    return np.rint(r, out=r)


class ScaledDtype(ExtensionDtype):
    """float64 values stored as ``raw`` integers of ``raw_dtype`` decoded by ``steps``; the raw
    value ``na`` (outside the values' range) is NaN."""

    _metadata = ("raw_dtype", "steps", "na")
    type = float
    kind = "f"
    na_value = np.nan
    _is_numeric = True

    def __init__(self, raw_dtype, steps: Steps, na: int):
        self.raw_dtype = np.dtype(raw_dtype)
        self.steps = tuple((str(op), float(c)) for op, c in steps)
        self.na = int(na)
        if any(op not in ("*", "+") for op, _ in self.steps):
            raise ValueError(f"steps must be ('*', c) or ('+', c): {steps}")

    @property
    def name(self) -> str:
        return f"scaled[{self.raw_dtype.name}: {' '.join(f'{op}{c!r}' for op, c in self.steps) or 'identity'}]"

    def __repr__(self) -> str:
        return self.name

    @classmethod
    def construct_array_type(cls):
        return ScaledArray

    @property
    def numpy_dtype(self) -> np.dtype:
        return np.dtype(np.float64)

    def _get_common_dtype(self, dtypes):
        """Concatenated with itself it stays compact; with other numbers it is float64."""
        if all(d == self for d in dtypes):
            return self
        if all(isinstance(d, ScaledDtype) or (isinstance(d, np.dtype) and d.kind in "iufb") for d in dtypes):
            return np.dtype(np.float64)
        return None


def _np(x):
    """Operands as numpy: a ScaledArray decoded, anything else as it is."""
    return x.to_numpy() if isinstance(x, ScaledArray) else x


class ScaledArray(ExtensionArray):
    """A float64 column held as integers (module notes).

    raw : ndarray (N,) of ``dtype.raw_dtype``; ``dtype.na`` where the value is NaN
    dtype : ScaledDtype
    """

    __array_priority__ = 1000

    def __init__(self, raw: np.ndarray, dtype: ScaledDtype):
        raw = np.asarray(raw)
        if raw.ndim != 1 or raw.dtype != dtype.raw_dtype:
            raise ValueError(f"raw must be 1-D {dtype.raw_dtype}, not {raw.ndim}-D {raw.dtype}")
        self._raw = raw
        self._dtype = dtype

    # ------------------------------------------------------------ construction
    @classmethod
    def _from_sequence(cls, scalars, *, dtype=None, copy=False):
        if isinstance(scalars, ScaledArray) and (dtype is None or dtype == scalars.dtype):
            return scalars.copy() if copy else scalars
        if not isinstance(dtype, ScaledDtype):
            raise TypeError("a ScaledArray is made from values and a ScaledDtype")
        v = np.asarray(scalars, dtype=np.float64)
        raw = _raw_of(v, dtype)
        if raw is None:
            raise TypeError(f"values that {dtype.name} does not hold exactly")
        return cls(raw, dtype)

    @classmethod
    def _from_factorized(cls, values, original):
        return cls._from_sequence(values, dtype=original.dtype)

    # ------------------------------------------------------------ the array
    @property
    def dtype(self) -> ScaledDtype:
        return self._dtype

    @property
    def raw(self) -> np.ndarray:
        return self._raw

    def __len__(self) -> int:
        return len(self._raw)

    @property
    def nbytes(self) -> int:
        return self._raw.nbytes

    def isna(self) -> np.ndarray:
        return self._raw == self._dtype.na

    def to_numpy(self, dtype=None, copy=False, na_value=pd.api.extensions.no_default):
        """The float64 values, shape (N,) (decoded: a fresh array each call)."""
        v = np.empty(len(self._raw))
        for a in range(0, len(v), _BLOCK):
            r = self._raw[a:a + _BLOCK]
            w = apply_steps(r, self._dtype.steps)
            w[r == self._dtype.na] = np.nan
            v[a:a + _BLOCK] = w
        if na_value is not pd.api.extensions.no_default and not (
                isinstance(na_value, float) and np.isnan(na_value)):
            mask = self.isna()
            if mask.any():
                v = v if isinstance(na_value, numbers.Real) else v.astype(object)
                v[mask] = na_value
        return v if dtype is None else v.astype(dtype, copy=False)

    def __array__(self, dtype=None, copy=None):
        return self.to_numpy(dtype)

    def __getitem__(self, item):
        if isinstance(item, numbers.Integral):
            r = self._raw[item]
            return np.nan if r == self._dtype.na else float(apply_steps(np.asarray([r]), self._dtype.steps)[0])
        if isinstance(item, tuple) and len(item) == 1:
            item = item[0]
        if not isinstance(item, slice):
            item = check_array_indexer(self, item)
        return type(self)(self._raw[item], self._dtype)

    def __setitem__(self, key, value) -> None:
        """Values the dtype holds exactly (NaN, or one of its grid's) are set; any other raises
        TypeError (the column would no longer be what it says)."""
        if not isinstance(key, (numbers.Integral, slice)):
            key = check_array_indexer(self, key)
        v = np.broadcast_to(np.asarray(_np(value), dtype=np.float64), np.shape(self._raw[key]))
        raw = _raw_of(np.ascontiguousarray(v).ravel(), self._dtype)
        if raw is None:
            raise TypeError(f"{self._dtype.name} cannot hold these values exactly")
        self._raw[key] = raw.reshape(v.shape)

    def take(self, indices, *, allow_fill=False, fill_value=None):
        if allow_fill and fill_value is not None and not (isinstance(fill_value, float) and np.isnan(fill_value)):
            fill = _raw_of(np.array([fill_value], dtype=np.float64), self._dtype)
            if fill is None:
                raise TypeError(f"{self._dtype.name} cannot hold {fill_value!r} exactly")
            fill_value = fill[0]
        else:
            fill_value = self._dtype.na
        return type(self)(take(self._raw, indices, allow_fill=allow_fill, fill_value=fill_value), self._dtype)

    def copy(self):
        return type(self)(self._raw.copy(), self._dtype)

    @classmethod
    def _concat_same_type(cls, to_concat):
        return cls(np.concatenate([a._raw for a in to_concat]), to_concat[0].dtype)

    def astype(self, dtype, copy=True):
        dtype = pd.api.types.pandas_dtype(dtype)
        if dtype == self._dtype:
            return self.copy() if copy else self
        if isinstance(dtype, np.dtype):
            return self.to_numpy().astype(dtype, copy=False)
        return super().astype(dtype, copy=copy)

    def _values_for_argsort(self) -> np.ndarray:
        return self.to_numpy()

    def _values_for_factorize(self):
        return self.to_numpy(), np.nan

    def searchsorted(self, value, side="left", sorter=None):
        return np.searchsorted(self.to_numpy(), _np(value), side=side, sorter=sorter)

    def _quantile(self, qs, interpolation):
        return pd.Series(self.to_numpy(), copy=False).quantile(qs, interpolation=interpolation).to_numpy()

    def round(self, decimals=0, *args, **kwargs):
        return np.round(self.to_numpy(), decimals)

    def _reduce(self, name, *, skipna=True, keepdims=False, **kwargs):
        res = getattr(pd.Series(self.to_numpy(), copy=False), name)(skipna=skipna, **kwargs)
        return np.array([res]) if keepdims else res

    # ------------------------------------------------------------ numbers: decoded float64
    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        if any(isinstance(x, (pd.Series, pd.DataFrame, pd.Index)) for x in inputs):
            return NotImplemented
        if "out" in kwargs:
            kwargs["out"] = tuple(_np(o) for o in kwargs["out"])
        return getattr(ufunc, method)(*(_np(x) for x in inputs), **kwargs)

    def _binop(self, other, op):
        if isinstance(other, (pd.Series, pd.DataFrame, pd.Index)):
            return NotImplemented
        return op(self.to_numpy(), _np(other))


def _reflected(op):
    return lambda a, b: op(b, a)


for _name, _op in (("add", operator.add), ("sub", operator.sub), ("mul", operator.mul),
                   ("truediv", operator.truediv), ("floordiv", operator.floordiv), ("mod", operator.mod),
                   ("pow", operator.pow)):
    setattr(ScaledArray, f"__{_name}__", lambda self, other, op=_op: self._binop(other, op))
    setattr(ScaledArray, f"__r{_name}__", lambda self, other, op=_reflected(_op): self._binop(other, op))
for _name in ("eq", "ne", "lt", "le", "gt", "ge"):
    setattr(ScaledArray, f"__{_name}__", lambda self, other, op=getattr(operator, _name): self._binop(other, op))
ScaledArray.__neg__ = lambda self: -self.to_numpy()
ScaledArray.__pos__ = lambda self: self.to_numpy()
ScaledArray.__abs__ = lambda self: np.abs(self.to_numpy())


def _raw_of(v: np.ndarray, dtype: ScaledDtype) -> np.ndarray | None:
    """Integers of ``dtype.raw_dtype`` whose values are exactly ``v`` (N,) float64, or None."""
    out = np.empty(len(v), dtype.raw_dtype)
    info = np.iinfo(dtype.raw_dtype)
    for a in range(0, len(v), _BLOCK):
        r = _block_raw(v[a:a + _BLOCK], dtype.steps)
        if r is None:
            return None
        raw, nan = r
        if len(raw) and ((raw < info.min) | (raw > info.max) | (raw == dtype.na))[~nan].any():
            return None
        raw[nan] = dtype.na
        out[a:a + _BLOCK] = raw
    return out


def _block_raw(v: np.ndarray, steps: Steps):
    """(int64 raw (n,), NaN mask (n,)) of a block whose every value decodes back bit for bit, or None."""
    nan = np.isnan(v)
    if nan.any() and (v[nan].view(np.int64) != _NAN_BITS).any():
        return None                              # a NaN with a payload or a sign: not the one we give back
    r = _invert(v, steps)
    r[nan] = 0.0
    if (np.abs(r) >= _EXACT).any():              # also catches inf
        return None
    raw = r.astype(np.int64)
    back = apply_steps(raw, steps)
    if not np.array_equal(back.view(np.int64)[~nan], v.view(np.int64)[~nan]):
        return None
    return raw, nan


def encode(v: np.ndarray, steps: Steps) -> ScaledArray | None:
    """``v`` (N,) float64 as a :class:`ScaledArray` of the narrowest integer dtype that holds its
    raw values and one spare for NaN, when ``steps`` gives back every value bit for bit; else None.

    Memory: blocks of 65536 values are inverted and checked at a time (two passes: the range,
    then the integers), so the temporaries stay a few MB beside ``v`` and the result.
    """
    v = np.asarray(v, dtype=np.float64)
    lo, hi = None, None
    for a in range(0, len(v), _BLOCK):
        r = _block_raw(v[a:a + _BLOCK], steps)
        if r is None:
            return None
        raw, nan = r
        raw = raw[~nan]
        if len(raw):
            lo = int(raw.min()) if lo is None else min(lo, int(raw.min()))
            hi = int(raw.max()) if hi is None else max(hi, int(raw.max()))
    lo, hi = (0, 0) if lo is None else (lo, hi)
    for dt in _RAW_DTYPES:
        info = np.iinfo(dt)
        if info.min < lo and hi <= info.max:
            na = int(info.min)
            break
        if info.min <= lo and hi < info.max:
            na = int(info.max)
            break
    else:
        return None
    dtype = ScaledDtype(dt, steps, na)
    raw = _raw_of(v, dtype)
    return None if raw is None else ScaledArray(raw, dtype)


def is_float_column(dtype) -> bool:
    """float64, or a compact column whose values are float64 (writers that format floats)."""
    return dtype == np.float64 or isinstance(dtype, ScaledDtype)
