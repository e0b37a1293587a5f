"""Many JSON messages of one shape at once, as fixed-width text built from numpy columns.

A shape is a template with ``%s`` slots and one value column per slot (float, integer or
bool arrays of M messages). :func:`render` writes all M messages as one (M, L) uint8 array,
every message the same length L, without a Python loop over messages:

- a float column with ``decimals`` d (see :class:`Columns`) is written in fixed point with d
  decimals, its absolute resolution 10**-d in the value's unit, right-aligned with spaces to
  the widest of its column (``"x": -0.0123``, ``"x":  1.2500``): the value to 0.5 * 10**-d;
- a float column without decimals is 15 characters, sign or space, 9 significant digits and a
  two-digit exponent (`` 1.23456789e-03``, ``-4.50000000e+02``): the value to a relative 5e-9;
- an integer is right-aligned with spaces to the widest of its column (``"nsec":  1000000``);
- a bool is `` true`` or ``false``.

JSON allows whitespace before any value, so the padded text is plain JSON. The fixed width
also lines a field up with itself in the previous message, which the chunk compressor turns
into cheap repeat matches; a fixed resolution keeps the digits below it, which carry no
meaning and do not compress, out of the file.

In the 9-digit format a magnitude below 1e-99 is written as 0 (numerical noise such as a
reference velocity of 1e-100 rad/s; the absolute error is below 1e-99). Rows the fixed width
cannot hold (a non-finite float, |x| >= 1e100, or a fixed-point value of 15 digits or more)
are left to :func:`render_rows_text`: the same number formats, and the members whose value
is not finite left out (JSON has no NaN; see :func:`drop_nulls`).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Sequence

import numpy as np

FLOAT_WIDTH = 15
MAX_DECIMALS = 12
_FIXED_DIGITS = 15      # fixed-point values of more digits than this are left to render_rows_text
TINY = 1e-99          # magnitudes below are written as 0
_DIGITS = 9
_SPACE, _MINUS, _PLUS, _DOT, _E, _ZERO = (ord(c) for c in " -+.e0")
_TRUE, _FALSE = np.frombuffer(b" true", np.uint8), np.frombuffer(b"false", np.uint8)
_PAIRS = np.frombuffer(b"".join(b"%02d" % i for i in range(100)), np.uint16)   # "00".."99"


@dataclass
class Columns:
    """M messages of one shape: ``template % (column values of message i)``.

    template: JSON text with one ``%s`` per column (and ``%%`` for a literal %);
    columns: arrays of shape (M,), float, integer or bool, in slot order;
    decimals: per column, the fixed-point decimals of a float column (its resolution
    10**-d), or None (9 significant digits; integer and bool columns); empty: all None.
    """

    template: str
    columns: Sequence[np.ndarray]
    decimals: Sequence[int | None] = ()

    def __post_init__(self) -> None:
        self.parts = self.template.replace("%%", "\x00").split("%s")
        self.parts = [p.replace("\x00", "%") for p in self.parts]
        if len(self.parts) != len(self.columns) + 1:
            raise ValueError(f"template has {len(self.parts) - 1} slots for {len(self.columns)} columns")
        self.decimals = tuple(self.decimals) or (None,) * len(self.columns)
        if len(self.decimals) != len(self.columns):
            raise ValueError(f"{len(self.decimals)} decimals for {len(self.columns)} columns")
        for d, c in zip(self.decimals, self.columns):
            if d is not None and not (0 <= d <= MAX_DECIMALS and _kind(c) == "f"):
                raise ValueError(f"decimals {d}: only float columns take decimals, 0 to {MAX_DECIMALS}")

    @property
    def count(self) -> int:
        return int(len(self.columns[0])) if self.columns else 0


_POW10 = 10.0 ** np.arange(-99 - _DIGITS, 100 + _DIGITS)          # _POW10[k + _POW_ZERO] = 10**k
_POW_ZERO = 99 + _DIGITS


def _float_chars(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M, F) floats -> ((M, F, 15) uint8 text, (M,) bool: row fits the fixed width)."""
    finite = np.isfinite(x)
    a = np.abs(x)
    a[~finite] = 0.0
    a[a < TINY] = 0.0
    nz = a > 0
    with np.errstate(divide="ignore"):
        e = np.log10(a, where=nz, out=np.zeros_like(a))
    e = np.floor(e).astype(np.int32)
    ok_range = e <= 99
    np.clip(e, -99, 99, out=e)

    def scale(e):             # a / 10**(e - DIGITS + 1), rounded: the DIGITS significant digits
        return np.rint(a * _POW10[(_DIGITS - 1 + _POW_ZERO) - e])
    m = scale(e)
    # log10's floor can be one off next to a power of ten, and rounding can carry to 1e9.
    lo = nz & (m < 10 ** (_DIGITS - 1))
    if lo.any():
        e -= lo
        m = scale(e)
    hi = m >= 10 ** _DIGITS
    if hi.any():
        e += hi
        m = scale(e)
        ok_range &= e <= 99
        np.clip(e, -99, 99, out=e)
    # Digits two at a time from a table of "00".."99" (uint16), by division by a scalar:
    # much faster in numpy than one digit at a time or a broadcast division by powers of ten.
    with np.errstate(invalid="ignore"):           # the rows that do not fit hold garbage
        v = m.astype(np.uint32)
    out = np.empty(x.shape + (FLOAT_WIDTH,), np.uint8)
    pair_view = out[..., 3:_DIGITS + 2]
    hundred = np.uint32(100)
    for k in range((_DIGITS - 1) // 2 - 1, -1, -1):
        q = v // hundred
        pair_view[..., 2 * k:2 * k + 2] = _PAIRS[v - q * hundred][..., None].view(np.uint8)
        v = q
    out[..., 0] = np.where((x < 0) & nz, _MINUS, _SPACE)
    out[..., 1] = v.astype(np.uint8) + _ZERO                            # the first digit
    out[..., 2] = _DOT
    out[..., _DIGITS + 2] = _E
    out[..., _DIGITS + 3] = np.where(e < 0, _MINUS, _PLUS)
    out[..., _DIGITS + 4:_DIGITS + 6] = _PAIRS[np.abs(e)][..., None].view(np.uint8)
    fits = (finite & (ok_range | ~nz)).all(axis=1)
    return out, fits


def float_texts(x: np.ndarray) -> tuple[list[str], np.ndarray]:
    """(N,) floats -> (their fixed-width texts, (N,) bool: each fits)."""
    chars, fits = _float_chars(x.reshape(-1, 1))
    text = chars.tobytes().decode()
    return [text[i:i + FLOAT_WIDTH] for i in range(0, len(text), FLOAT_WIDTH)], fits


def fixed_texts(x: np.ndarray, d: int) -> tuple[list[str], np.ndarray]:
    """(N,) floats -> (their fixed-point texts with d decimals, right-aligned with spaces to
    the widest, (N,) bool: each fits)."""
    chars, fits = _fixed_chars(np.ravel(x), d)
    w = chars.shape[1]
    text = chars.tobytes().decode()
    return [text[i:i + w] for i in range(0, len(text), w)], fits


def _fixed_chars(x: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """(M,) floats -> ((M, w) uint8 fixed-point text with d decimals, right-aligned to the
    widest row, (M,) bool: the row fits). ``-0.000`` is written ``0.000``.

    Whole columns at a time in plain arithmetic (no table look-up, sort or 2-D mask: those
    cost 5 times as much in numpy): the digits two at a time, the leading zeros and the minus
    sign one digit column at a time."""
    x = np.asarray(x, np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        scaled = np.rint(x * 10.0 ** d)
        m = np.abs(scaled)
        fits = m < 10.0 ** _FIXED_DIGITS           # False for NaN and inf
    every = bool(fits.all())
    if not every:
        m[~fits] = 0.0
    neg = scaled < 0                               # rint(-0.4) is -0.0: not negative
    if not every:
        neg &= fits
    top = int(m.max()) if len(m) else 0
    digits = max(d + 1, len(str(top)))
    sign = 1 if neg.any() else 0
    int_part = digits - d
    # r = v mod 100 as the characters of its tens and ones: one little-endian uint16
    v = m.astype(np.uint32 if top < 2 ** 32 else np.uint64)
    pairs = (digits + 1) // 2
    chars = np.empty((len(m), pairs), np.uint16)
    ten, hundred, two_zeros = (v.dtype.type(k) for k in (10, 100, 0x3030))
    for k in range(pairs - 1, -1, -1):
        q = v // hundred
        r = v - q * hundred
        tens = r // ten
        chars[:, k] = (((r - tens * ten) << 8) | tens) + two_zeros
        v = q
    chars = chars.view(np.uint8)[:, 2 * pairs - digits:]
    out = np.empty((len(m), sign + digits + (1 if d else 0)), np.uint8)
    if sign:
        out[:, 0] = _SPACE
    out[:, sign:sign + int_part] = chars[:, :int_part]
    if d:
        out[:, sign + int_part] = _DOT
        out[:, sign + int_part + 1:] = chars[:, int_part:]
    # Digit column c of the integer part is blank where the value is below its weight (the
    # units digit stays); the blanks nest, so the minus goes just left of the first digit:
    # in out column c where digit column c - 1 is blank and c is not (column 0: the sign's).
    blank_before = None
    for c in range(int_part):
        blank = m < 10.0 ** (digits - 1 - c) if c < int_part - 1 else None
        if blank is not None:
            np.copyto(out[:, sign + c], _SPACE, where=blank)
        if sign:
            at = neg if blank_before is None else neg & blank_before
            if blank is not None:
                at = at & ~blank
            np.copyto(out[:, c], _MINUS, where=at)
        blank_before = blank
    return out, fits


def _int_chars(v: np.ndarray) -> np.ndarray:
    """(M,) non-negative integers -> (M, w) uint8, right-aligned with spaces."""
    v = v.astype(np.int64)
    if len(v) and v.min() < 0:
        raise ValueError("integer columns must be non-negative")
    w = len(str(int(v.max()))) if len(v) else 1
    digits = (v[:, None] // (10 ** np.arange(w - 1, -1, -1, dtype=np.int64))) % 10
    out = (digits + _ZERO).astype(np.uint8)
    # leading zeros -> spaces (the last digit always stays)
    lead = np.cumsum(digits, axis=1) == 0
    lead[:, -1] = False
    out[lead] = _SPACE
    return out


def _kind(col: np.ndarray) -> str:
    return "f" if col.dtype.kind == "f" else "b" if col.dtype.kind == "b" else "i"


def _slots(cols: Columns, cache: dict) -> list[tuple[str, np.ndarray | None, np.ndarray | None]]:
    """Per column: (kind, its ready text (M, w) or None for the 9-digit floats, rendered
    together; fits or None). kind: "f" 9 digits, "d" fixed point, "i" integer, "b" bool.
    Integer and fixed-point columns passed as the same array are formatted once per cache."""
    out = []
    for col, d in zip(cols.columns, cols.decimals):
        k = _kind(col)
        if k == "f" and d is not None:
            out.append(("d",) + _cached(col, d, cache, lambda c: _fixed_chars(c, d)))
        elif k == "i":
            out.append(("i", _cached(col, None, cache, lambda c: (_int_chars(c), None))[0], None))
        else:
            out.append((k, None, None))
    return out


def _cached(col: np.ndarray, d, cache: dict, make):
    key = (id(col), d)
    got = cache.get(key)
    if got is None or got[0] is not col:
        got = cache[key] = (col, make(col))
    return got[1]


def _width(kind: str, text: np.ndarray | None) -> int:
    return FLOAT_WIDTH if kind == "f" else 5 if kind == "b" else text.shape[1]


def slot_widths(cols: Columns, cache: dict | None = None) -> tuple[int, ...]:
    """The width of each value slot of ``cols``' messages (their layout)."""
    return tuple(_width(k, t) for k, t, _ in _slots(cols, {} if cache is None else cache))


def render(cols: Columns, out: np.ndarray | None = None, cache: dict | None = None,
           values_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """All M messages in fixed width: ((M, L) uint8, (M,) bool fits).

    Row i is message i's JSON text where fits[i]; the other rows are for
    render_rows_text. out: an (M, L) uint8 array (a view into a larger block, say) to write
    into, L = the messages' length (:func:`message_length`); cache: a dict kept across calls
    of one block, where integer and fixed-point columns passed as the same array (the time
    stamps of several topics) are formatted once; values_only: ``out`` already holds these
    messages' constant text (the same shape and slot widths rendered before): write the
    values only.
    """
    M = cols.count
    cache = {} if cache is None else cache
    slots = _slots(cols, cache)
    floats = [c for c, (k, _, _) in zip(cols.columns, slots) if k == "f"]
    fits = np.ones(M, dtype=bool)
    if floats:
        fchars, fits = _float_chars(np.column_stack(floats))
    for k, _, f in slots:
        if f is not None:
            fits = fits & f
    L = _length(cols, slots)
    if out is None:
        out = np.empty((M, L), np.uint8)
    elif out.shape != (M, L):
        raise ValueError(f"out has shape {out.shape}, the messages need {(M, L)}")
    # the constant text first, every row at once from one template row; then the values
    row = bytearray()
    starts = []
    for part, (kind, text, _) in zip(cols.parts, slots):
        row += part.encode()
        starts.append(len(row))
        row += b" " * _width(kind, text)
    row += cols.parts[-1].encode()
    if not values_only:
        out[:] = np.frombuffer(bytes(row), np.uint8)
    fi = 0
    for pos, col, (kind, text, _) in zip(starts, cols.columns, slots):
        if kind == "f":
            out[:, pos:pos + FLOAT_WIDTH] = fchars[:, fi]
            fi += 1
        elif kind == "b":
            out[:, pos:pos + 5] = np.where(col.astype(bool)[:, None], _TRUE, _FALSE)
        else:
            out[:, pos:pos + text.shape[1]] = text
    return out, fits


def _length(cols: Columns, slots) -> int:
    return sum(len(p.encode()) for p in cols.parts) + sum(_width(k, t) for k, t, _ in slots)


def message_length(cols: Columns, cache: dict | None = None) -> int:
    """L, the length of every fixed-width message of ``cols``."""
    return _length(cols, _slots(cols, {} if cache is None else cache))


_NULL_FIELD = (re.compile(r',"[A-Za-z_][A-Za-z0-9_]*":null'), re.compile(r'"[A-Za-z_][A-Za-z0-9_]*":null,?'))


def drop_nulls(text: str) -> str:
    """``text`` without its ``"key":null`` members (the non-finite numbers)."""
    if "null" not in text:
        return text
    return _NULL_FIELD[1].sub("", _NULL_FIELD[0].sub("", text))


def number_text(v, d: int | None) -> str:
    """One value as the JSON text of render_rows_text: ``true``/``false``, an integer, ``null``
    (non-finite), ``%.9g`` (d None) or ``%.{d}f`` without a ``-0.00``."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return "%d" % v
    if not np.isfinite(v):
        return "null"
    if d is None:
        return "%.9g" % v
    text = "%.*f" % (d, v)
    return text[1:] if text.startswith("-") and not text.strip("-0.") else text    # no "-0.00"


def render_rows_text(cols: Columns, rows: Sequence[int]) -> list[bytes]:
    """Messages ``rows`` one by one: ``%.9g`` numbers (``%.{d}f`` for the fixed-point
    columns), non-finite members left out."""
    rows = list(rows)
    if not rows:
        return []
    lists = [np.asarray(c)[rows].tolist() for c in cols.columns]
    tmpl, decs = cols.template, cols.decimals
    return [drop_nulls(tmpl % tuple(number_text(col[k], d) for col, d in zip(lists, decs))).encode()
            for k in range(len(rows))]


def render_all(cols: Columns) -> list[bytes]:
    """Every message as bytes (the fixed-width text where it fits): for tests and small logs."""
    fixed, fits = render(cols)
    out: list[bytes] = [b""] * cols.count
    for i in np.flatnonzero(fits).tolist():
        out[i] = fixed[i].tobytes()
    bad = np.flatnonzero(~fits).tolist()
    for i, data in zip(bad, render_rows_text(cols, bad)):
        out[i] = data
    return out
