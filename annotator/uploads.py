"""Unpacking uploaded take folders safely: archive paths checked, sizes bounded."""

from __future__ import annotations

import json
import re
import shutil
import zipfile
import zlib
from collections.abc import Iterable, Sequence
from pathlib import Path, PurePosixPath

from django.core.files.uploadedfile import UploadedFile


class UploadError(Exception):
    """An upload refused before anything was imported."""


# "C:x" is relative to drive C's current folder on Windows: as foreign to us as "C:/x".
_DRIVE = re.compile(r"^[A-Za-z]:")
# What zipfile raises on a damaged, encrypted or exotically compressed entry, besides BadZipFile.
_ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError)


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
    return path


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
            # Declared sizes: zipfile stops (with a CRC error) at the declared size of an entry,
            # so a bomb that understates its size cannot write more than this either.
            total = sum(info.file_size for info in members)
            if total > max_bytes:
                raise UploadError(
                    f"the archive unpacks to {total / 2**20:.0f} MiB, over the "
                    f"{max_bytes / 2**20:.0f} MiB limit"
                )
            for info in members:
                target = destination / upload_relative_path(info.filename)
                target.parent.mkdir(parents=True, exist_ok=True)
                with bundle.open(info) as source, open(target, "wb") as sink:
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
    relative = [upload_relative_path(name) for name in names]
    for uploaded, path in zip(files, relative, strict=True):
        target = destination / path
        target.parent.mkdir(parents=True, exist_ok=True)
        with open(target, "wb") as sink:
            for chunk in uploaded.chunks():
                sink.write(chunk)
    return len(files)
