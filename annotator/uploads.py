"""Unpacking uploaded take folders safely: archive paths checked, sizes bounded."""

from __future__ import annotations

import json
import re
import shutil
import zipfile
import zlib
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path, PurePosixPath

from django.core.files.uploadedfile import UploadedFile

from common.errors import DomainError


class UploadError(DomainError):
    """An upload refused before anything was imported."""

    status = 400

    def __init__(self, message: str = "") -> None:
        super().__init__("upload", message)


# "C:x" is relative to drive C's current folder on Windows: as foreign to us as "C:/x".
_DRIVE = re.compile(r"^[A-Za-z]:")
# What zipfile raises on a damaged, encrypted or exotically compressed entry, besides BadZipFile.
_ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError)
# Limits of the file systems the uploads land on (ext4, XFS, APFS: 255 bytes a name) and of a
# sensible take folder (BEAT nests three deep); checked before anything is written.
NAME_MAX_BYTES = 255
PATH_MAX_BYTES = 1024
MAX_DEPTH = 32


def upload_relative_path(name: str) -> PurePosixPath:
    """Return name as a safe relative path; raise UploadError for absolute or escaping paths."""
    if "\\" in name or "\x00" in name:
        raise UploadError(f"{name!r}: backslashes and NUL bytes are not allowed in paths")
    path = PurePosixPath(name)
    if path.is_absolute() or _DRIVE.match(name) or (path.parts and path.parts[0].endswith(":")):
        raise UploadError(f"{name!r}: absolute paths are not allowed")
    if any(part == ".." for part in path.parts):
        raise UploadError(f"{name!r}: '..' is not allowed in paths")
    if not path.parts or path.name in ("", "."):
        raise UploadError(f"{name!r}: not a file name")
    shown = _shown(name)
    if len(path.parts) > MAX_DEPTH:
        raise UploadError(f"{shown}: nested {len(path.parts)} folders deep, over {MAX_DEPTH}")
    if len(name.encode("utf-8", "surrogatepass")) > PATH_MAX_BYTES:
        raise UploadError(f"{shown}: the path is longer than {PATH_MAX_BYTES} bytes")
    for part in path.parts:
        if len(part.encode("utf-8", "surrogatepass")) > NAME_MAX_BYTES:
            raise UploadError(
                f"{shown}: the name {_shown(part)} is longer than {NAME_MAX_BYTES} bytes"
            )
    return path


def _shown(name: str, limit: int = 80) -> str:
    """Return a name for a message: quoted, and shortened in the middle when long."""
    if len(name) > limit:
        name = f"{name[: limit // 2]}…{name[-limit // 2 :]}"
    return repr(name)


def upload_file_paths(names: Iterable[str]) -> list[PurePosixPath]:
    """Return the files' safe relative paths; raise UploadError naming the first bad entry.

    Besides each name's own checks, the set must be writable as one folder: no name twice, and
    no file where another entry needs a folder ("foo" beside "foo/bar.txt", in either order).
    """
    paths = [upload_relative_path(name) for name in names]
    files: dict[PurePosixPath, str] = {}
    for name, path in zip(names, paths, strict=True):
        if path in files:
            raise UploadError(f"{_shown(name)}: the archive holds this file twice")
        files[path] = name
    for name, path in zip(names, paths, strict=True):
        for folder in path.parents:
            if folder in files:
                raise UploadError(
                    f"{_shown(files[folder])} is a file, but {_shown(name)} needs a folder of "
                    "that name"
                )
    return paths


def upload_extract_zip(archive: UploadedFile | Path, destination: Path, *, max_bytes: int) -> int:
    """Return the number of files extracted from a zip after checking every entry first."""
    try:
        with zipfile.ZipFile(archive) as bundle:
            entries = bundle.infolist()
            for info in entries:
                # Folder entries too: none is created, but an archive naming "../x/" is hostile.
                if info.filename != "./":
                    upload_relative_path(info.filename)
                # Symlinks in zips carry the Unix mode in the high bits of external_attr.
                if (info.external_attr >> 16) & 0o170000 == 0o120000:
                    raise UploadError(f"{info.filename!r}: links are not allowed in archives")
            members = [info for info in entries if not info.is_dir()]
            if not members:
                raise UploadError("the archive holds no files")
            paths = upload_file_paths([info.filename for info in members])
            # Declared sizes: zipfile stops (with a CRC error) at the declared size of an entry,
            # so a bomb that understates its size cannot write more than this either.
            total = sum(info.file_size for info in members)
            if total > max_bytes:
                raise UploadError(
                    f"the archive unpacks to {total / 2**20:.0f} MiB, over the "
                    f"{max_bytes / 2**20:.0f} MiB limit"
                )
            for info, path in zip(members, paths, strict=True):
                with _writing(info.filename), bundle.open(info) as source:
                    target = destination / path
                    target.parent.mkdir(parents=True, exist_ok=True)
                    with open(target, "wb") as sink:
                        shutil.copyfileobj(source, sink, 1 << 20)
            return len(members)
    except _ZIP_ERRORS as error:
        raise UploadError(f"not a valid zip archive: {error or type(error).__name__}") from error


def upload_paths(text: str) -> list[str] | None:
    """Return the relative paths of a folder upload (JSON list of strings); None when blank."""
    if not text:
        return None
    try:
        paths = json.loads(text)
    except (ValueError, RecursionError):
        raise UploadError("the list of relative paths is not valid JSON") from None
    if not isinstance(paths, list) or not all(isinstance(p, str) for p in paths):
        raise UploadError("the list of relative paths must be a JSON list of strings")
    return paths


def upload_store_files(
    files: Sequence[UploadedFile], paths: Iterable[str] | None, destination: Path, *, max_bytes: int
) -> int:
    """Return the number of files written from a folder upload, at their relative paths."""
    names = list(paths) if paths is not None else [f.name for f in files]
    if len(names) != len(files):
        raise UploadError("the list of relative paths does not match the uploaded files")
    total = sum(f.size or 0 for f in files)
    if total > max_bytes:
        raise UploadError(
            f"the upload is {total / 2**20:.0f} MiB, over the {max_bytes / 2**20:.0f} MiB limit"
        )
    if not names:
        raise UploadError("the upload holds no files")
    relative = upload_file_paths(names)
    for uploaded, name, path in zip(files, names, relative, strict=True):
        with _writing(name):
            target = destination / path
            target.parent.mkdir(parents=True, exist_ok=True)
            with open(target, "wb") as sink:
                for chunk in uploaded.chunks():
                    sink.write(chunk)
    return len(files)


@contextmanager
def _writing(name: str) -> Iterator[None]:
    """Turn a file system's refusal of one entry (a limit the checks did not know) into an
    UploadError that names the entry."""
    try:
        yield
    except OSError as error:
        raise UploadError(f"{_shown(name)}: cannot be stored ({error.strerror})") from error
