"""Fast parsing of a BVH MOTION block: whitespace-separated numbers, one frame per line.

The block is parsed in chunks of whole lines small enough to stay in the CPU cache. Every token
of a chunk is anchored on its decimal point (one ``flatnonzero`` over the bytes); then

1. plain decimals with 1-6 fractional digits and at most 6 integer digits, all with the same
   number of fractional digits (what exporters write, e.g. ``-12.345678``) are decoded 8 bytes
   at a time ("SWAR": digit tests and digit-pair sums on uint64 words), from one 16-byte
   gather per token;
2. other plain decimals of uniform precision are decoded digit by digit, still vectorised;
3. anything else (exponents, integers without a point, mixed precision) goes to np.fromstring.

Paths 1 and 2 compute integer mantissa / 10**f, which is exactly the correctly rounded value
that ``float(token)`` gives, because both operands are exact doubles (mantissa < 2**53).
A chunk is accepted only if all its non-blank lines hold exactly C numbers; otherwise
``parse_block`` returns None and the caller runs ``scan_block``, the slow line-by-line reader
whose job is to name the bad line. Tokens are separated by spaces and \t \n \v \f \r.
"""

from __future__ import annotations

import math
import mmap
import os
import re
import warnings
from array import array

import numpy as np

from .errors import FormatError, decode_utf8

# The last chunk is parsed from a copy followed by PAD newlines, so that gathers past the last
# token stay in bounds; other chunks end at least _TAIL bytes before the end of the file.
PAD = 64
_CHUNK = 1 << 18
_TAIL = 1 << 12
_U8 = np.uint8
_U64 = np.uint64
_NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")

_LOW7 = _U64(0x7F7F7F7F7F7F7F7F)
_HIGH = _U64(0x8080808080808080)
_ZEROS = _U64(0x3030303030303030)  # b"00000000"
_NIBBLE_HI = _U64(0xF0F0F0F0F0F0F0F0)
_SIXES = _U64(0x0606060606060606)
_GE_30 = _U64(0x5050505050505050)  # (b & 0x7f) + 0x50 has bit 7 set iff b & 0x7f >= 0x30
_GE_3A = _U64(0x4646464646464646)  # ... iff b & 0x7f >= 0x3a
_PAIRS = (
    (_U64(8), _U64(10), _U64(0x00FF00FF00FF00FF)),
    (_U64(16), _U64(100), _U64(0x0000FFFF0000FFFF)),
    (_U64(32), _U64(10000), _U64(0x00000000FFFFFFFF)),
)


def map_file(path: str | os.PathLike[str]) -> np.ndarray:
    """Return the file's bytes as a read-only uint8 array backed by a memory map.

    Mapping the page cache avoids copying a 150 MB take into fresh memory; the map closes when
    the array (and every view of it) is garbage-collected.
    """
    with open(path, "rb") as fh:
        if os.fstat(fh.fileno()).st_size == 0:
            return np.empty(0, dtype=np.uint8)
        if hasattr(mmap, "MAP_POPULATE"):
            # Linux: map every page up front, far cheaper than one page fault per 4 KiB.
            flags = mmap.MAP_SHARED | mmap.MAP_POPULATE
            mapped = mmap.mmap(fh.fileno(), 0, flags=flags, prot=mmap.PROT_READ)
        else:
            mapped = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    return np.frombuffer(mapped, dtype=np.uint8)


def _padded_copy(buf: np.ndarray, start: int, end: int) -> np.ndarray:
    """buf[start:end] between 64 and PAD newline bytes (the end of a file, where gathers overrun)."""
    out = np.full(64 + end - start + PAD, 10, dtype=np.uint8)
    out[64 : 64 + end - start] = buf[start:end]
    return out


class _Scratch:
    """Reused uint64 work arrays: fresh arrays of this size cost page faults on every chunk."""

    def __init__(self) -> None:
        self._arrays: list[np.ndarray] = []

    def get(self, n: int, count: int) -> list[np.ndarray]:
        if not self._arrays or self._arrays[0].size < n:
            self._arrays = [np.empty(max(n, 1 << 15), dtype=_U64) for _ in range(count)]
        return [a[:n] for a in self._arrays[:count]]


def _swar_digits(y: np.ndarray, tmp: np.ndarray) -> np.ndarray:
    """In place: 8 ASCII digits per word (first byte most significant) -> their value."""
    np.subtract(y, _ZEROS, out=y)
    for shift, scale, keep in _PAIRS:
        np.right_shift(y, shift, out=tmp)
        np.multiply(y, scale, out=y)
        np.add(y, tmp, out=y)
        np.bitwise_and(y, keep, out=y)
    return y


def _frac_digits(buf: np.ndarray, dot: int) -> int:
    f = 0
    while 48 <= buf[dot + 1 + f] <= 57:
        f += 1
    return f


def _swar(buf, wide, dots, f, scratch, out):
    """Decode [ws][sign]d{1,6}.d{f}[ws] tokens into ``out``; (text bytes, after) or None."""
    n = dots.size
    words = wide[dots - 8].view(_U64).reshape(n, 2)  # bytes dots-8 .. dots+7
    w0, w1, x, t, frac, whole, smear = scratch.get(n, 7)
    np.copyto(w0, words[:, 0])
    np.copyto(w1, words[:, 1])

    # Fraction: bytes 1..f of w1 are digits and byte f+1 ends the token.
    np.right_shift(w1, _U64(8), out=x)
    after = np.right_shift(x, _U64(8 * f)).astype(_U8)
    if after.max() > 32:
        return None
    low = _U64((1 << (8 * f)) - 1)
    np.bitwise_and(x, low, out=x)
    np.bitwise_and(x, _NIBBLE_HI & low, out=t)
    bad = np.count_nonzero(t != (_ZEROS & low))
    np.add(x, _SIXES & low, out=t)
    np.bitwise_and(t, _NIBBLE_HI & low, out=t)
    bad += np.count_nonzero(t != (_ZEROS & low))
    if bad:
        return None
    pad = 8 * (8 - f)
    np.left_shift(x, _U64(pad), out=frac)
    np.bitwise_or(frac, _ZEROS >> _U64(64 - pad), out=frac)
    _swar_digits(frac, t)

    # Integer part: the run of digits that ends at byte 7 of w0 (just before the point).
    np.bitwise_and(w0, _LOW7, out=x)
    np.add(x, _GE_30, out=t)
    np.bitwise_or(t, w0, out=t)
    np.add(x, _GE_3A, out=x)
    np.bitwise_or(x, w0, out=x)
    np.invert(t, out=t)
    np.bitwise_or(t, x, out=smear)
    np.bitwise_and(smear, _HIGH, out=smear)  # bit 7 of every non-digit byte
    for shift in (_U64(8), _U64(16), _U64(32)):
        # Smear down: every byte at or below the nearest non-digit is marked.
        np.right_shift(smear, shift, out=t)
        np.bitwise_or(smear, t, out=smear)
    marked = np.bitwise_count(smear)  # 8 - integer digits
    if marked.min() < 2:
        return None  # more than 6 integer digits: no room for sign and separator
    np.right_shift(smear, _U64(7), out=t)
    np.multiply(t, _U64(0xFF), out=t)
    np.bitwise_and(t, _ZEROS, out=x)
    np.invert(t, out=t)
    np.bitwise_and(w0, t, out=whole)
    np.bitwise_or(whole, x, out=whole)  # marked bytes become '0'
    _swar_digits(whole, t)

    # The byte before the digits is the sign if there is one. Whether it (or the byte before
    # a sign) is whitespace needs no test: a stray byte there would belong to no decoded token,
    # and the caller checks that decoded tokens cover every non-blank byte of the chunk.
    shift = marked.astype(_U64)
    np.left_shift(shift, _U64(3), out=shift)
    np.subtract(shift, _U64(8), out=shift)
    before = np.right_shift(w0, shift).astype(_U8)
    signed = (before == 45) | (before == 43)

    np.multiply(whole, _U64(10**f), out=whole)
    np.add(whole, frac, out=whole)
    np.copyto(out, whole, casting="unsafe")
    np.divide(out, 10.0**f, out=out)
    negative = (before == 45).astype(_U64)
    np.left_shift(negative, _U64(63), out=negative)
    bits = out.view(_U64)
    np.bitwise_or(bits, negative, out=bits)
    text_bytes = n * (9 + f) - int(marked.sum(dtype=np.int64)) + int(np.count_nonzero(signed))
    return text_bytes, after


def _digit_loop(buf, dots, f, out):
    """Decode [ws][sign]d*.d{f}[ws] tokens digit by digit into ``out``; like _swar."""
    if f > 15:
        return None
    n = dots.size
    frac = np.zeros(n, dtype=np.int64)
    for k in range(1, f + 1):
        d = buf[dots + k] - _U8(48)
        if d.max() >= 10:
            return None
        frac *= 10
        frac += d
    after = buf[dots + (f + 1)]
    if after.max() > 32:
        return None
    whole = np.zeros(n, dtype=np.int64)
    n_int = np.zeros(n, dtype=np.int64)
    active = np.ones(n, dtype=bool)
    for k in range(1, 18 - f):
        d = buf[dots - k] - _U8(48)
        active &= d < 10
        if not active.any():
            break
        whole += (d * active) * np.int64(10 ** (k - 1))
        n_int += active
    else:
        return None
    start = dots - n_int - 1
    before = buf[start]
    signed = (before == 45) | (before == 43)
    if not ((before <= 32) | signed).all() or not (buf[start - signed] <= 32).all():
        return None
    if f == 0 and n_int.min() == 0:
        return None  # a lone "." or "-."
    mantissa = whole * np.int64(10**f) + frac
    if mantissa.max() >= 2**53:
        return None  # too many digits for the exact fast path
    np.copyto(out, mantissa, casting="unsafe")
    np.divide(out, 10.0**f, out=out)
    np.negative(out, out=out, where=before == 45)
    text_bytes = n * (1 + f) + int(n_int.sum()) + int(np.count_nonzero(signed))
    return text_bytes, after


def _rows_ok(chunk: np.ndarray, lo: int, token_pos: np.ndarray, after, n_channels: int) -> bool:
    """Whether every non-blank line of the chunk holds exactly n_channels tokens."""
    n = token_pos.size
    n_newlines = int(np.count_nonzero(chunk == 10))
    if after is not None and n % n_channels == 0 and n_newlines == n // n_channels:
        # Common layout: no blank lines, each line's last token followed by \n or \r\n.
        ends = ((after == 10) | (after == 13)).reshape(-1, n_channels)
        if ends[:, -1].all() and not ends[:, :-1].any():
            return True
    bounds = np.concatenate([[lo - 1], np.flatnonzero(chunk == 10) + lo])
    counts = np.diff(np.searchsorted(token_pos, bounds))
    return bool(((counts == n_channels) | (counts == 0)).all())


def _fromstring(buf, lo, hi, n_channels, out, at) -> int | None:
    edge = buf[lo - 1 : hi] <= 32
    starts = np.flatnonzero(edge[:-1] > edge[1:]) + lo
    n = starts.size
    if at + n > out.size or not _rows_ok(buf[lo:hi], lo, starts, None, n_channels):
        return None
    try:
        with warnings.catch_warnings():
            # Older NumPy warns and stops at an unparsable token (the count catches that), newer
            # NumPy raises.
            warnings.simplefilter("ignore", DeprecationWarning)
            values = np.fromstring(buf[lo:hi].tobytes(), dtype=np.float64, sep=" ")
    except ValueError:
        return None
    if values.size != n or not np.isfinite(values).all():
        return None
    out[at : at + n] = values
    return n


def _chunk(buf, wide, lo, hi, n_channels, out, at, scratch) -> int | None:
    """Parse buf[lo:hi] (buf[lo-1], buf[hi-1] are newlines) into out[at:]; the count or None."""
    chunk = buf[lo:hi]
    dots = np.flatnonzero(chunk == 46)
    dots += lo
    n = dots.size
    text_bytes = int(np.count_nonzero(chunk > 32))
    if np.count_nonzero(chunk < 9) or np.count_nonzero((chunk - _U8(14)) < _U8(18)):
        return None  # control bytes other than \t \n \v \f \r: not text, let the scan name them
    if text_bytes == 0:
        return 0
    if n and at + n <= out.size:
        f = _frac_digits(buf, int(dots[0]))
        target = out[at : at + n]
        decoded = _swar(buf, wide, dots, f, scratch, target) if 1 <= f <= 6 else None
        if decoded is None:
            decoded = _digit_loop(buf, dots, f, target)
        if decoded is not None and decoded[0] == text_bytes:
            # Every non-blank byte belongs to a decoded token: nothing else is on these lines.
            return n if _rows_ok(chunk, lo, dots, decoded[1], n_channels) else None
    return _fromstring(buf, lo, hi, n_channels, out, at)


# Blocks at least this large are parsed by two processes when two cores are free to us: the
# decoder is CPU-bound, and a forked child that writes its half into shared memory needs no
# pickling. A 10-minute BEAT take (166 MB) goes from ~0.9 s to ~0.5 s (docs/BENCHMARKS.md).
PARALLEL_MIN_BYTES = 32 << 20


def _usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _shared_output(size: int) -> np.ndarray:
    """Return a float64 array in anonymous shared memory (written by a forked child too)."""
    flags = mmap.MAP_SHARED | mmap.MAP_ANONYMOUS | getattr(mmap, "MAP_POPULATE", 0)
    mapped = mmap.mmap(-1, max(size, 1) * 8, flags=flags)
    return np.frombuffer(mapped, dtype=np.float64, count=size)


def _parse_range(buf, wide, lo, end, n_channels, out, at, scratch) -> int | None:
    """Parse the whole lines of buf[lo:end] into out[at:]; the index after the last value or None."""
    pos = lo
    while pos < end:
        hi = pos + _CHUNK
        while hi < end - _TAIL:
            found = np.flatnonzero(buf[hi : min(hi + 4096, end - _TAIL)] == 10)
            if found.size:
                hi += int(found[0]) + 1
                break
            hi += 4096
        if hi < end - _TAIL:
            count = _chunk(buf, wide, pos, hi, n_channels, out, at, scratch)
        elif end == buf.size:
            hi = end
            tail = _padded_copy(buf, pos, end)
            tail_wide = np.ndarray((tail.size - 16,), dtype="V16", buffer=tail, strides=(1,))
            # Through the first padding newline, so that the chunk ends with one.
            count = _chunk(tail, tail_wide, 64, 64 + end - pos + 1, n_channels, out, at, scratch)
        else:
            # The end of a range inside the file: it ends with a newline, and the bytes after
            # it keep the gathers in bounds.
            hi = end
            count = _chunk(buf, wide, pos, end, n_channels, out, at, scratch)
        if count is None:
            return None
        at += count
        pos = hi
    return at


def _parse_two_halves(buf, wide, lo, end, n_channels, out) -> bool:
    """Parse buf[lo:end] into out with a forked child doing the second half; True if it all fit.

    The split is at a newline; the child's first value lands after first-half newlines × C
    values, which holds when the first half has no blank lines, and is checked: the parent's
    half must end exactly there and the child's exactly at the end of ``out``.
    """
    mid = (lo + end) // 2
    found = np.flatnonzero(buf[mid : min(mid + (1 << 16), end - _TAIL)] == 10)
    if not found.size:
        return False
    mid += int(found[0]) + 1
    split = int(np.count_nonzero(buf[lo:mid] == 10)) * n_channels
    if split >= out.size:
        return False
    pid = os.fork()
    if pid == 0:  # the child: decode, report through the exit status, never return
        status = 1
        try:
            if _parse_range(buf, wide, mid, end, n_channels, out, split, _Scratch()) == out.size:
                status = 0
        finally:
            os._exit(status)
    try:
        first = _parse_range(buf, wide, lo, mid, n_channels, out[:split], 0, _Scratch())
    finally:
        _, status = os.waitpid(pid, 0)
    return first == split and os.waitstatus_to_exitcode(status) == 0


def parse_block(
    buf: np.ndarray, lo: int, end: int, n_channels: int, n_frames: int
) -> np.ndarray | None:
    """Return the (n_frames, C) frames of buf[lo:end], or None unless exactly that is there.

    ``buf[lo - 1]`` is the newline that ends the "Frame Time:" line.
    """
    if n_channels == 0:
        return None
    size = n_frames * n_channels
    wide = np.ndarray((buf.size - 16,), dtype="V16", buffer=buf, strides=(1,))
    if end - lo >= PARALLEL_MIN_BYTES and hasattr(os, "fork") and _usable_cores() >= 2:
        out = _shared_output(size)
        if _parse_two_halves(buf, wide, lo, end, n_channels, out):
            return out.reshape(n_frames, n_channels)
    out = np.empty(size)
    if _parse_range(buf, wide, lo, end, n_channels, out, 0, _Scratch()) != size:
        return None
    return out.reshape(n_frames, n_channels)


def scan_block(
    data: bytes,
    path: str | os.PathLike[str],
    first_line: int,
    n_channels: int,
    n_frames: int,
) -> np.ndarray:
    """Return the frames of a MOTION block read line by line; FormatError at the first bad line."""
    text = decode_utf8(data, path, first_line=first_line)
    if n_channels == 0:
        # Frames without channels are empty lines: nothing to count or check but stray values.
        for i, line in enumerate(text.split("\n")):
            if line.strip():
                raise FormatError(
                    path,
                    "a motion line holds values but the skeleton has no channels",
                    line=first_line + i,
                )
        return np.zeros((n_frames, 0))
    rows: list[array] = []  # compact rows: this path may see a whole 150 MB take
    last_line = first_line - 1
    for i, line in enumerate(text.split("\n")):
        number = first_line + i
        # ASCII whitespace only, as in the fast path (str.split would also split on \x1c-\x1f).
        parts = line.encode().split()
        if not parts:
            continue
        last_line = number
        if len(rows) == n_frames:
            raise FormatError(
                path, f"more frames than the {n_frames} declared by 'Frames:'", line=number
            )
        if len(parts) != n_channels:
            raise FormatError(
                path,
                f"frame {len(rows) + 1} has {len(parts)} values, expected {n_channels} "
                "(one per channel)",
                line=number,
            )
        for k, part in enumerate(parts):
            if not _NUMBER.fullmatch(part):
                raise FormatError(
                    path,
                    f"not a number: {part.decode()!r} (frame {len(rows) + 1}, value {k + 1})",
                    line=number,
                )
        rows.append(array("d", map(float, parts)))
        if not all(math.isfinite(v) for v in rows[-1]):
            raise FormatError(path, f"frame {len(rows)} holds a non-finite value", line=number)
    if len(rows) < n_frames:
        raise FormatError(
            path,
            f"file ends after {len(rows)} of the {n_frames} frames declared by 'Frames:'",
            line=max(last_line, first_line - 1),
        )
    frames = np.empty((len(rows), n_channels))
    for i, row in enumerate(rows):
        frames[i] = np.frombuffer(row, dtype=np.float64)
    return frames
