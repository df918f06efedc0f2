"""BVH motion files: any skeleton, any channel order; fast on 150 MB takes.

Reading rules (documented behaviour, see tests/core_model/test_bvh.py):

- Keywords (HIERARCHY, ROOT, JOINT, End Site, OFFSET, CHANNELS, MOTION, Frames:, Frame Time:)
  and channel names are case-insensitive; channel names are stored canonically ("Xrotation").
- Tabs or spaces, CRLF or LF, a UTF-8 BOM, blank lines anywhere and trailing whitespace are fine.
  A "{" may sit on the line of its ROOT/JOINT/End Site; a joint name is the rest of that line.
- Several ROOTs are allowed. A joint may have 0 to 6 channels (no CHANNELS line means 0).
- End Sites are not joints: they are kept in ``end_sites`` so that ``write_bvh`` round-trips.
- Every non-blank MOTION line is one frame with exactly one value per channel. Blank lines are
  ignored. Fewer frames than "Frames:" declares is an error (a truncated file), and so are more.
- Joint names must be unique, and every ROOT/JOINT needs an OFFSET.
- "Frame Time:" must be between ``MIN_FRAME_TIME_S`` and ``MAX_FRAME_TIME_S`` (1 to 10,000
  frames per second): motion capture runs at 30–360 fps, and a frame time such as 1e-300 or 0
  is a broken file, not a rate (it would make a minute of frames last no time at all).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

import numpy as np

from ._motion_block import map_file, parse_block, scan_block
from .errors import FormatError, decode_utf8

CHANNEL_NAMES: tuple[str, ...] = (
    "Xposition",
    "Yposition",
    "Zposition",
    "Xrotation",
    "Yrotation",
    "Zrotation",
)
_CANONICAL = {name.lower(): name for name in CHANNEL_NAMES}
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
_MOTION = re.compile(rb"^[ \t]*motion[ \t]*\r?$", re.IGNORECASE | re.MULTILINE)
_FRAMES = re.compile(r"frames\s*:\s*(\S*)", re.IGNORECASE)
_FRAME_TIME = re.compile(r"frame\s*time\s*:\s*(\S*)", re.IGNORECASE)
_NEWLINE = re.compile(rb"\n")
_COUNT = re.compile(r"[0-9]+")
# Longer counts are nonsense, and int() refuses strings of over 4300 digits anyway.
_MAX_COUNT_DIGITS = 18
MIN_FRAME_TIME_S = 1e-4
MAX_FRAME_TIME_S = 1.0


def canonical_channel(name: str) -> str:
    """Return the canonical spelling of a BVH channel name; ValueError if it is not one."""
    try:
        return _CANONICAL[name.lower()]
    except KeyError:
        raise ValueError(
            f"unknown channel {name!r} (expected one of {', '.join(CHANNEL_NAMES)})"
        ) from None


@dataclass
class BvhMotion:
    """A BVH skeleton and its frames; inputs are normalised to arrays and checked on creation."""

    joint_names: list[str]
    parents: np.ndarray
    offsets: np.ndarray
    channels: list[tuple[str, ...]]
    end_sites: list[tuple[int, np.ndarray]]
    frames: np.ndarray
    frame_time: float

    def __post_init__(self) -> None:
        self.joint_names = [str(name) for name in self.joint_names]
        n = len(self.joint_names)
        if len(set(self.joint_names)) != n:
            raise ValueError("joint names must be unique")
        self.parents = np.asarray(self.parents, dtype=np.int64).reshape(-1)
        if self.parents.shape != (n,):
            raise ValueError(f"parents has {self.parents.size} entries for {n} joints")
        bad = np.flatnonzero((self.parents < -1) | (self.parents >= np.arange(n)))
        if bad.size:
            # Depth-first order puts every parent before its children; FK relies on it.
            raise ValueError(
                f"joint {self.joint_names[bad[0]]!r}: parent index must be -1 or an earlier joint"
            )
        self.offsets = np.asarray(self.offsets, dtype=np.float64).reshape(n, 3)
        if len(self.channels) != n:
            raise ValueError(f"channels has {len(self.channels)} entries for {n} joints")
        self.channels = [tuple(canonical_channel(c) for c in chans) for chans in self.channels]
        for name, chans in zip(self.joint_names, self.channels, strict=True):
            if len(set(chans)) != len(chans):
                raise ValueError(f"joint {name!r} repeats a channel: {chans}")
        self.end_sites = [
            (int(owner), np.asarray(offset, dtype=np.float64).reshape(3))
            for owner, offset in self.end_sites
        ]
        for owner, _ in self.end_sites:
            if not 0 <= owner < n:
                raise ValueError(f"end site owner {owner} is not a joint index")
        n_channels = sum(len(chans) for chans in self.channels)
        self.frames = np.asarray(self.frames, dtype=np.float64)
        if self.frames.ndim != 2 or self.frames.shape[1] != n_channels:
            raise ValueError(f"frames must have shape (T, {n_channels}), got {self.frames.shape}")
        self.frame_time = float(self.frame_time)
        if not (np.isfinite(self.frame_time) and self.frame_time > 0):
            raise ValueError(f"frame_time must be > 0, got {self.frame_time}")

    @property
    def fps(self) -> float:
        """Frames per second, 1 / frame_time."""
        return 1.0 / self.frame_time

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return int(self.frames.shape[0])

    @property
    def n_channels(self) -> int:
        """Number of channels C per frame."""
        return int(self.frames.shape[1])

    @property
    def n_joints(self) -> int:
        """Number of joints J (End Sites excluded)."""
        return len(self.joint_names)

    @property
    def duration(self) -> float:
        """Length in seconds, n_frames * frame_time."""
        return self.n_frames * self.frame_time

    @property
    def channel_start(self) -> np.ndarray:
        """(J,) int64 frame column of each joint's first channel."""
        counts = np.array([len(c) for c in self.channels], dtype=np.int64)
        return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)

    def joint_index(self, name: str) -> int:
        """Return the index of joint ``name``; KeyError naming it if absent."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise KeyError(f"no joint named {name!r} in this skeleton") from None

    def channel_index(self, joint: str, channel: str) -> int:
        """Return the frame column of one channel of one joint; KeyError if it has none."""
        j = self.joint_index(joint)
        channel = canonical_channel(channel)
        try:
            k = self.channels[j].index(channel)
        except ValueError:
            raise KeyError(f"joint {joint!r} has no {channel} channel") from None
        return int(self.channel_start[j]) + k


# --- reading -------------------------------------------------------------------------------


class _Node:
    __slots__ = ("index", "name", "line", "has_offset", "is_end")

    def __init__(self, index: int, name: str, line: int, is_end: bool):
        self.index = index
        self.name = name
        self.line = line
        self.has_offset = False
        self.is_end = is_end


def _numbers(tokens: list[str]) -> list[float] | None:
    if not all(_NUMBER.fullmatch(t) for t in tokens):
        return None
    values = [float(t) for t in tokens]
    # "1e999" matches the pattern but overflows to inf.
    return values if all(np.isfinite(values)) else None


def _parse_hierarchy(text: str, path: str, last_line: int):
    """Return (names, parents, offsets, channels, end_sites) of a HIERARCHY section."""
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    end_sites: list[tuple[int, np.ndarray]] = []
    stack: list[_Node] = []
    pending: tuple[str, str, int] | None = None  # (keyword, name, line) waiting for "{"
    seen_hierarchy = False

    def fail(reason: str, line: int) -> FormatError:
        return FormatError(path, reason, line=line)

    for number, line in enumerate(text.split("\n"), start=1):
        tokens = line.split()
        i = 0
        while i < len(tokens):
            token = tokens[i]
            word = token.lower()
            if not seen_hierarchy:
                if word != "hierarchy":
                    raise fail(f"missing HIERARCHY: the file starts with {token!r}", number)
                seen_hierarchy = True
                i += 1
                continue
            if pending is not None and token != "{":
                raise fail(f"expected '{{' after {pending[0]} {pending[1]!r}", number)
            if token == "{":
                if pending is None:
                    raise fail("unbalanced braces: '{' without ROOT, JOINT or End Site", number)
                keyword, name, opened = pending
                pending = None
                if keyword == "End Site":
                    owner = stack[-1].index
                    end_sites.append((owner, np.zeros(3)))
                    stack.append(_Node(len(end_sites) - 1, name, opened, True))
                else:
                    parent = stack[-1].index if stack else -1
                    names.append(name)
                    parents.append(parent)
                    offsets.append([0.0, 0.0, 0.0])
                    channels.append(())
                    stack.append(_Node(len(names) - 1, name, opened, False))
                i += 1
            elif token == "}":
                if not stack:
                    raise fail("unbalanced braces: '}' closes nothing", number)
                node = stack.pop()
                if not node.has_offset:
                    what = "End Site" if node.is_end else f"joint {node.name!r}"
                    raise fail(f"{what} (line {node.line}) has no OFFSET", number)
                i += 1
            elif word in ("root", "joint"):
                rest = tokens[i + 1 :]
                brace = rest.index("{") if "{" in rest else len(rest)
                name = " ".join(rest[:brace])
                if not name:
                    raise fail(f"{token.upper()} without a joint name", number)
                if word == "root" and stack:
                    raise fail(f"ROOT {name!r} inside joint {stack[-1].name!r}", number)
                if word == "joint" and not stack:
                    raise fail(f"JOINT {name!r} outside any ROOT", number)
                if stack and stack[-1].is_end:
                    raise fail(f"JOINT {name!r} inside an End Site", number)
                if name in names:
                    raise fail(f"duplicate joint name {name!r}", number)
                pending = (word.upper(), name, number)
                i += 1 + brace
            elif word == "end":
                if i + 1 >= len(tokens) or tokens[i + 1].lower() != "site":
                    raise fail("expected 'End Site'", number)
                if not stack or stack[-1].is_end:
                    raise fail("End Site outside a joint", number)
                pending = ("End Site", stack[-1].name, number)
                i += 2
            elif word == "offset":
                if not stack:
                    raise fail("OFFSET outside a joint", number)
                node = stack[-1]
                if node.has_offset:
                    raise fail("second OFFSET in one joint", number)
                values = _numbers(tokens[i + 1 : i + 4])
                if values is None or len(values) != 3:
                    got = " ".join(tokens[i + 1 : i + 4]) or "nothing"
                    raise fail(f"bad OFFSET: expected 3 numbers, got {got!r}", number)
                if node.is_end:
                    end_sites[node.index] = (end_sites[node.index][0], np.array(values))
                else:
                    offsets[node.index] = values
                node.has_offset = True
                i += 4
            elif word == "channels":
                if not stack:
                    raise fail("CHANNELS outside a joint", number)
                node = stack[-1]
                if node.is_end:
                    raise fail("CHANNELS inside an End Site", number)
                if channels[node.index] or i + 1 >= len(tokens):
                    reason = "second CHANNELS in one joint" if channels[node.index] else ""
                    raise fail(reason or "CHANNELS without a count", number)
                count_text = tokens[i + 1]
                if not _COUNT.fullmatch(count_text) or len(count_text) > _MAX_COUNT_DIGITS:
                    raise fail(f"bad CHANNELS count {count_text[:40]!r}", number)
                listed = tokens[i + 2 :]
                if len(listed) != int(count_text):
                    raise fail(
                        f"CHANNELS declares {int(count_text)} channels but lists {len(listed)}",
                        number,
                    )
                try:
                    chans = tuple(canonical_channel(c) for c in listed)
                except ValueError as err:
                    raise fail(str(err), number) from None
                if len(set(chans)) != len(chans):
                    raise fail(f"CHANNELS repeats a channel: {' '.join(listed)}", number)
                channels[node.index] = chans
                i = len(tokens)
            elif word == "hierarchy":
                raise fail("second HIERARCHY", number)
            else:
                raise fail(f"unexpected {token!r} in HIERARCHY", number)

    if not seen_hierarchy:
        raise FormatError(path, "missing HIERARCHY", line=last_line)
    if pending is not None:
        raise fail(f"expected '{{' after {pending[0]} {pending[1]!r}", pending[2])
    if stack:
        node = stack[-1]
        what = "End Site" if node.is_end else f"joint {node.name!r}"
        raise fail(
            f"unbalanced braces: {what} opened at line {node.line} is never closed", last_line
        )
    if not names:
        raise FormatError(path, "HIERARCHY has no ROOT", line=last_line)
    return names, parents, offsets, channels, end_sites


def _next_line(view: memoryview, pos: int, size: int) -> tuple[bytes, int]:
    found = _NEWLINE.search(view, pos, size)
    end = found.start() if found else size
    return bytes(view[pos:end]), (end + 1 if found else size)


def _motion_header(view: memoryview, pos: int, size: int, path: str, line: int):
    """Return (n_frames, frame_time, start of the frame lines, its line number)."""

    def next_content_line(pos: int, line: int) -> tuple[str, int, int]:
        while pos < size:
            raw, nxt = _next_line(view, pos, size)
            line += 1
            if raw.strip():
                return decode_utf8(raw, path, first_line=line).strip(), nxt, line
            pos = nxt
        return "", size, line

    text, pos, line = next_content_line(pos, line)
    found = _FRAMES.fullmatch(text)
    if not found:
        raise FormatError(path, "missing 'Frames:' line after MOTION", line=line)
    if not _COUNT.fullmatch(found.group(1)) or len(found.group(1)) > _MAX_COUNT_DIGITS:
        raise FormatError(path, f"bad frame count {found.group(1)[:40]!r} in 'Frames:'", line=line)
    n_frames = int(found.group(1))
    text, pos, line = next_content_line(pos, line)
    found = _FRAME_TIME.fullmatch(text)
    if not found:
        raise FormatError(path, "missing 'Frame Time:' line after 'Frames:'", line=line)
    if not _NUMBER.fullmatch(found.group(1)):
        raise FormatError(path, f"bad frame time {found.group(1)!r}", line=line)
    frame_time = float(found.group(1))
    if not MIN_FRAME_TIME_S <= frame_time <= MAX_FRAME_TIME_S:
        raise FormatError(
            path,
            f"frame time {found.group(1)} s is outside the accepted {MIN_FRAME_TIME_S:g}–"
            f"{MAX_FRAME_TIME_S:g} s (1 to {1 / MIN_FRAME_TIME_S:,.0f} frames per second)",
            line=line,
        )
    return n_frames, frame_time, pos, line + 1


def read_bvh(path: str | os.PathLike[str]) -> BvhMotion:
    """Return the skeleton and frames of a BVH file; FormatError naming file, line and reason."""
    path = os.fspath(path)
    buf = map_file(path)
    size = buf.size
    view = memoryview(buf)
    found = _MOTION.search(view, 0, size)
    header_end = found.start() if found else size
    header = decode_utf8(bytes(view[:header_end]), path)
    if not header.strip() and not found:
        raise FormatError(path, "empty file")
    # Line of the MOTION keyword, or the last line of a file without one.
    header_lines = header.count("\n") + (1 if found or not header.endswith("\n") else 0)
    hierarchy = _parse_hierarchy(header, path, header_lines)
    names, parents, offsets, channels, end_sites = hierarchy
    if not found:
        raise FormatError(path, "missing MOTION section after the HIERARCHY", line=header_lines)
    motion_line = header_lines
    _, pos = _next_line(view, found.start(), size)
    n_frames, frame_time, start, first_line = _motion_header(view, pos, size, path, motion_line)
    n_channels = sum(len(c) for c in channels)
    # A frame takes at least two bytes per value; a larger count is a truncated (or lying) file,
    # which the line scan names without allocating room for the declared frames first.
    fits = n_frames <= (size - start + 1) // max(2 * n_channels, 1)
    frames = parse_block(buf, start, size, n_channels, n_frames) if fits else None
    if frames is None:
        frames = scan_block(bytes(view[start:size]), path, first_line, n_channels, n_frames)
    return BvhMotion(names, parents, offsets, channels, end_sites, frames, frame_time)


# --- writing -------------------------------------------------------------------------------


def _depth_first(parents: np.ndarray) -> list[tuple[int, int, bool]]:
    """(joint, depth, opening?) events of a depth-first walk in index order."""
    children: list[list[int]] = [[] for _ in parents]
    roots = []
    for j, p in enumerate(parents):
        (children[p] if p >= 0 else roots).append(j)
    events: list[tuple[int, int, bool]] = []
    stack: list[tuple[int, int, bool]] = [(r, 0, True) for r in reversed(roots)]
    while stack:
        j, depth, opening = stack.pop()
        events.append((j, depth, opening))
        if opening:
            stack.append((j, depth, False))
            stack.extend((c, depth + 1, True) for c in reversed(children[j]))
    return events


def write_bvh(motion: BvhMotion, path: str | os.PathLike[str], *, precision: int = 6) -> None:
    """Write ``motion`` as a tab-indented BVH file (values with ``precision`` decimals)."""
    events = _depth_first(motion.parents)
    order = [j for j, _, opening in events if opening]
    if order != list(range(motion.n_joints)):
        raise ValueError("joints must be listed in depth-first order to be written as BVH")
    ends: list[list[np.ndarray]] = [[] for _ in motion.joint_names]
    for owner, offset in motion.end_sites:
        ends[owner].append(offset)

    def vec(v: np.ndarray) -> str:
        return " ".join(f"{x:.{precision}f}" for x in v)

    lines = ["HIERARCHY"]
    for j, depth, opening in events:
        ind = "\t" * depth
        if opening:
            keyword = "ROOT" if motion.parents[j] < 0 else "JOINT"
            chans = motion.channels[j]
            lines += [
                f"{ind}{keyword} {motion.joint_names[j]}",
                f"{ind}{{",
                f"{ind}\tOFFSET {vec(motion.offsets[j])}",
                f"{ind}\tCHANNELS {len(chans)}" + "".join(f" {c}" for c in chans),
            ]
        else:
            # End Sites after the child joints: where standard files put them (leaves only).
            for offset in ends[j]:
                lines += [
                    f"{ind}\tEnd Site",
                    f"{ind}\t{{",
                    f"{ind}\t\tOFFSET {vec(offset)}",
                    f"{ind}\t}}",
                ]
            lines.append(f"{ind}}}")
    lines += ["MOTION", f"Frames: {motion.n_frames}", f"Frame Time: {motion.frame_time!r}"]
    row = " ".join([f"%.{precision}f"] * motion.n_channels)
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(lines) + "\n")
        frames = motion.frames
        for a in range(0, motion.n_frames, 4096):
            block = frames[a : a + 4096].tolist()
            fh.write("".join(row % tuple(r) + "\n" for r in block))
