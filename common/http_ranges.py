"""HTTP byte ranges for take media, so browsers can seek audio and video without downloading it."""

from __future__ import annotations

import mimetypes
import re
from pathlib import Path

from django.core.files import File
from django.http import FileResponse, HttpRequest, HttpResponse, StreamingHttpResponse

_RANGE = re.compile(r"^bytes=(\d*)-(\d*)$")
_CHUNK = 1 << 16


def _chunks(handle: File, start: int, length: int):
    handle.seek(start)
    remaining = length
    try:
        while remaining > 0:
            block = handle.read(min(_CHUNK, remaining))
            if not block:
                break
            remaining -= len(block)
            yield block
    finally:
        handle.close()


def ranged_file_response(
    request: HttpRequest, handle: File, *, name: str, etag: str | None = None
) -> HttpResponse:
    """Return the file whole (200), the byte range asked for (206/416), or 304 if unchanged.

    `etag` (the file's content hash) lets the browser keep take media across visits.
    """
    quoted = f'"{etag}"' if etag else None
    if quoted and quoted in request.headers.get("If-None-Match", ""):
        handle.close()
        response = HttpResponse(status=304)
        _cache_headers(response, quoted)
        return response
    response = _ranged(request, handle, name=name)
    if quoted and response.status_code in (200, 206):
        _cache_headers(response, quoted)
    return response


def _cache_headers(response: HttpResponse, quoted_etag: str) -> None:
    response["ETag"] = quoted_etag
    # Private: take media is served only to members of the take's projects.
    response["Cache-Control"] = "private, max-age=86400"


def _ranged(request: HttpRequest, handle: File, *, name: str) -> HttpResponse:
    size = handle.size
    content_type = mimetypes.guess_type(name)[0] or "application/octet-stream"
    match = _RANGE.match(request.headers.get("Range", "").strip())
    if not match or (not match[1] and not match[2]):
        response = FileResponse(handle, filename=Path(name).name, content_type=content_type)
        response["Accept-Ranges"] = "bytes"
        return response
    if match[1]:
        start = int(match[1])
        end = min(int(match[2]), size - 1) if match[2] else size - 1
    else:
        # "bytes=-N": the last N bytes.
        start, end = max(0, size - int(match[2])), size - 1
    if start >= size or start > end:
        handle.close()
        response = HttpResponse(status=416)
        response["Content-Range"] = f"bytes */{size}"
        return response
    length = end - start + 1
    response = StreamingHttpResponse(
        _chunks(handle, start, length), status=206, content_type=content_type
    )
    response["Content-Range"] = f"bytes {start}-{end}/{size}"
    response["Content-Length"] = str(length)
    response["Accept-Ranges"] = "bytes"
    return response
