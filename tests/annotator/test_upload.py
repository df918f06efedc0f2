"""The staff import page: zip and folder uploads, archive paths checked, size limit, progress."""

from __future__ import annotations

import io
import json
import shutil
import stat
import struct
import warnings
import zipfile
from pathlib import Path

import pytest
from django.contrib.auth import get_user_model
from django.core.files.uploadedfile import SimpleUploadedFile
from django.urls import reverse
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from annotator.models import AnnotationProject, ImportJob, Take
from annotator.uploads import UploadError, upload_extract_zip, upload_relative_path

pytestmark = pytest.mark.django_db
FUZZ_UPLOADS = settings(
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    max_examples=40,
)


@pytest.fixture
def staff_client(client):
    user = get_user_model().objects.create_user("researcher", password="pw", is_staff=True)
    client.force_login(user)
    return client


def _zip_of(folder: Path, prefix: str = "upload/") -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as bundle:
        for path in sorted(folder.rglob("*")):
            if path.is_file():
                bundle.write(path, prefix + str(path.relative_to(folder)))
    return buffer.getvalue()


def _zip_with(names: dict[str, bytes]) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as bundle:
        for name, data in names.items():
            bundle.writestr(name, data)
    return buffer.getvalue()


def test_zip_upload_imports_every_take_and_reports_progress(
    staff_client, demo_dir, django_capture_on_commit_callbacks
):
    archive = SimpleUploadedFile("takes.zip", _zip_of(demo_dir), "application/zip")
    with django_capture_on_commit_callbacks(execute=True):
        response = staff_client.post(
            reverse("annotator:take_upload"),
            {"project": "web", "kind": "semantic", "archive": archive},
        )
    assert response.status_code == 302
    job = ImportJob.objects.get()
    assert response.url == reverse("annotator:import_job", args=[job.pk])
    # The test settings run tasks immediately, so the job is finished here.
    assert job.status == "done" and job.done == job.total == 2
    assert Take.objects.count() == 2
    page = staff_client.get(response.url)
    assert b"take 2 of 2" in page.content
    assert not Path(job.upload_dir).exists()


def test_folder_upload_keeps_relative_paths_of_label_folders(
    staff_client, demo_dir, django_capture_on_commit_callbacks
):
    files, paths = [], []
    for path in sorted(demo_dir.rglob("*")):
        if path.is_file() and "raters" not in path.parts:
            relative = str(path.relative_to(demo_dir))
            files.append(SimpleUploadedFile(path.name, path.read_bytes()))
            paths.append("takes/" + relative)
    with django_capture_on_commit_callbacks(execute=True):
        response = staff_client.post(
            reverse("annotator:take_upload"),
            {"project": "web", "kind": "emotion", "files": files, "paths": json.dumps(paths)},
        )
    assert response.status_code == 302
    take = Take.objects.first()
    assert set(take.files.values_list("kind", flat=True)) >= {"sem", "emo", "bvh"}


@pytest.mark.parametrize(
    "name", ["/etc/passwd", "../escape.bvh", "takes/../../escape.bvh", "C:/x.bvh", "a\\b.bvh"]
)
def test_archive_entries_with_absolute_or_escaping_paths_are_refused(staff_client, name, tmp_path):
    archive = SimpleUploadedFile("bad.zip", _zip_with({name: b"x"}), "application/zip")
    response = staff_client.post(
        reverse("annotator:take_upload"),
        {"project": "web", "kind": "semantic", "archive": archive},
    )
    assert response.status_code == 200
    assert b"not allowed" in response.content
    assert not ImportJob.objects.exists()
    with pytest.raises(UploadError):
        upload_relative_path(name)


def test_oversized_archive_is_refused_before_extracting(tmp_path):
    archive = tmp_path / "big.zip"
    archive.write_bytes(_zip_with({"a.bvh": b"0" * 5000}))
    with pytest.raises(UploadError, match="over the"):
        upload_extract_zip(archive, tmp_path / "out", max_bytes=1000)
    assert not (tmp_path / "out").exists()


def test_oversized_upload_is_refused_on_the_page(staff_client, settings):
    settings.GESTURELAB_MAX_UPLOAD_BYTES = 100
    archive = SimpleUploadedFile("takes.zip", _zip_with({"a.bvh": b"0" * 500}), "application/zip")
    response = staff_client.post(
        reverse("annotator:take_upload"),
        {"project": "web", "kind": "semantic", "archive": archive},
    )
    assert response.status_code == 200 and b"over the" in response.content
    assert not ImportJob.objects.exists()


def test_not_a_zip_is_a_clear_error(staff_client):
    archive = SimpleUploadedFile("takes.zip", b"hello", "application/zip")
    response = staff_client.post(
        reverse("annotator:take_upload"),
        {"project": "web", "kind": "semantic", "archive": archive},
    )
    assert b"not a valid zip archive" in response.content


def test_bad_take_in_an_upload_is_listed_as_failed(
    staff_client, demo_dir, django_capture_on_commit_callbacks
):
    stem = sorted(p.stem for p in demo_dir.glob("*.bvh"))[0]
    (demo_dir / f"{stem}.wav").write_bytes(b"RIFF....WAVE")
    archive = SimpleUploadedFile("takes.zip", _zip_of(demo_dir), "application/zip")
    with django_capture_on_commit_callbacks(execute=True):
        response = staff_client.post(
            reverse("annotator:take_upload"),
            {"project": "web", "kind": "semantic", "archive": archive},
        )
    job = ImportJob.objects.get()
    assert job.status == "done"
    failed = [row for row in job.report if row["status"] == "failed"]
    assert [row["stem"] for row in failed] == [stem]
    # The path inside the archive, never the server's upload folder.
    assert failed[0]["message"].startswith(f"upload/{stem}.wav: not a readable WAV file")
    assert job.upload_dir not in failed[0]["message"]
    assert "var" not in failed[0]["message"].split(":")[0]
    page = staff_client.get(response.url)
    assert b"1 take failed" in page.content
    assert job.upload_dir.encode() not in page.content


def test_annotators_cannot_open_the_import_page(client):
    user = get_user_model().objects.create_user("rater", password="pw")
    client.force_login(user)
    response = client.get(reverse("annotator:take_upload"))
    assert response.status_code == 302 and "login" in response.url


# --- hostile uploads: refused with a clear message, nothing written -----------------------


def _post_archive(client, data: bytes, project: str = "web"):
    archive = SimpleUploadedFile("takes.zip", data, "application/zip")
    return client.post(
        reverse("annotator:take_upload"),
        {"project": project, "kind": "semantic", "archive": archive},
    )


def _assert_nothing_written(settings) -> None:
    uploads = Path(settings.VAR_DIR) / "uploads"
    assert not ImportJob.objects.exists()
    assert not AnnotationProject.objects.filter(slug="web").exists()
    assert not uploads.exists() or not any(uploads.rglob("*")), list(uploads.rglob("*"))


def _zip_bomb(uncompressed: int) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as bundle:
        bundle.writestr("upload/1_wayne_0_1_1.bvh", b"0" * uncompressed)
    return buffer.getvalue()


def test_a_single_file_over_the_limit_is_refused_in_a_folder_upload(staff_client, settings):
    settings.GESTURELAB_MAX_UPLOAD_BYTES = 2**20
    big = SimpleUploadedFile("1_wayne_0_1_1.bvh", b"0" * (2**20 + 1))
    response = staff_client.post(
        reverse("annotator:take_upload"),
        {"project": "web", "kind": "semantic", "files": [big], "paths": '["t/a.bvh"]'},
    )
    assert response.status_code == 200
    assert b"over the 1 MiB limit" in response.content
    _assert_nothing_written(settings)


def test_a_post_far_over_the_limit_is_refused_before_it_is_read(staff_client, settings):
    # Content-Length alone decides: Django never spools the body to temporary files.
    settings.GESTURELAB_MAX_UPLOAD_BYTES = 2**20
    big = SimpleUploadedFile("takes.zip", b"0" * (6 * 2**20), "application/zip")
    response = staff_client.post(
        reverse("annotator:take_upload"), {"project": "web", "kind": "semantic", "archive": big}
    )
    assert response.status_code == 413
    assert b"the upload is 6 MiB, over the 1 MiB limit" in response.content
    _assert_nothing_written(settings)


def test_a_zip_bomb_is_refused_before_anything_is_extracted(staff_client, settings):
    settings.GESTURELAB_MAX_UPLOAD_BYTES = 2**20
    bomb = _zip_bomb(32 * 2**20)
    assert len(bomb) < 2**20 / 8  # small on the wire, 32 MiB unpacked
    response = _post_archive(staff_client, bomb)
    assert response.status_code == 200
    assert b"unpacks to 32 MiB, over the 1 MiB limit" in response.content
    _assert_nothing_written(settings)


def test_a_zip_bomb_that_understates_its_size_is_refused(staff_client, settings):
    # The headers claim 100 bytes; zipfile stops there with a CRC error instead of writing 8 MiB.
    settings.GESTURELAB_MAX_UPLOAD_BYTES = 2**20
    bomb = bytearray(_zip_bomb(8 * 2**20))
    struct.pack_into("<I", bomb, bomb.find(b"PK\x03\x04") + 22, 100)
    struct.pack_into("<I", bomb, bomb.find(b"PK\x01\x02") + 24, 100)
    response = _post_archive(staff_client, bytes(bomb))
    assert response.status_code == 200 and b"not a valid zip archive" in response.content
    _assert_nothing_written(settings)


@pytest.mark.parametrize(
    "name",
    [
        "/etc/passwd",
        "//server/share/x.bvh",
        "../escape.bvh",
        "takes/../../escape.bvh",
        "takes/..",
        "C:/x.bvh",
        "C:x.bvh",
        "c:\\windows\\x.bvh",
        "a\\..\\..\\b.bvh",
        "\\\\server\\share\\x.bvh",
        "../folder/",
    ],
)
def test_hostile_entry_names_refuse_the_whole_archive(staff_client, settings, name):
    # A good entry first: the checks run on every entry before any is extracted.
    data = _zip_with({"upload/1_wayne_0_1_1.bvh": b"HIERARCHY", name: b"x"})
    response = _post_archive(staff_client, data)
    assert response.status_code == 200
    assert b"not allowed" in response.content
    _assert_nothing_written(settings)


def test_symlink_entries_are_refused(staff_client, settings):
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as bundle:
        bundle.writestr("upload/1_wayne_0_1_1.bvh", b"HIERARCHY")
        link = zipfile.ZipInfo("upload/1_wayne_0_1_1.wav")
        link.create_system = 3  # Unix
        link.external_attr = (stat.S_IFLNK | 0o777) << 16
        bundle.writestr(link, "/etc/passwd")
    response = _post_archive(staff_client, buffer.getvalue())
    assert response.status_code == 200
    assert b"links are not allowed in archives" in response.content
    _assert_nothing_written(settings)


@pytest.mark.parametrize("problem", ["encrypted", "unknown compression", "corrupt deflate"])
def test_damaged_archives_are_a_clear_error_not_a_server_error(staff_client, settings, problem):
    data = bytearray(_zip_with({"upload/a.bvh": b"HIERARCHY " * 100}))
    local, central = data.find(b"PK\x03\x04"), data.find(b"PK\x01\x02")
    if problem == "encrypted":
        for at in (local + 6, central + 8):
            data[at] |= 0x01  # general purpose flag bit 0
    elif problem == "unknown compression":
        for at in (local + 8, central + 10):
            struct.pack_into("<H", data, at, 99)
    else:
        data = bytearray(_zip_bomb(4096))
        start = data.find(b"PK\x03\x04") + 30 + len("upload/1_wayne_0_1_1.bvh")
        data[start : start + 8] = b"\xff" * 8
    response = _post_archive(staff_client, bytes(data))
    assert response.status_code == 200
    assert b"not a valid zip archive" in response.content
    _assert_nothing_written(settings)


@pytest.mark.parametrize("paths", ["5", '{"a": 1}', "[1]", '["a", null]', "[" * 10_000, "nope"])
def test_a_malformed_paths_list_is_a_clear_error(staff_client, settings, paths):
    upload = SimpleUploadedFile("1_wayne_0_1_1.bvh", b"HIERARCHY")
    response = staff_client.post(
        reverse("annotator:take_upload"),
        {"project": "web", "kind": "semantic", "files": [upload], "paths": paths},
    )
    assert response.status_code == 200
    assert b"list of relative paths" in response.content
    _assert_nothing_written(settings)


@pytest.mark.parametrize(
    "names, message",
    [
        ({"upload/" + "n" * 300 + ".bvh": b"x"}, b"is longer than 255 bytes"),
        ({"upload/" + "\u00e9" * 200 + ".bvh": b"x"}, b"is longer than 255 bytes"),
        ({"/".join(["d"] * 40) + "/a.bvh": b"x"}, b"folders deep, over 32"),
        ({"upload/foo": b"x", "upload/foo/bar.txt": b"y"}, b"needs a folder of that name"),
        ({"upload/foo/bar.txt": b"y", "upload/foo": b"x"}, b"needs a folder of that name"),
        ({}, b"the archive holds no files"),
    ],
    ids=["long name", "long in bytes", "deep", "file then folder", "folder then file", "empty"],
)
def test_unstorable_archive_entries_are_a_form_error_naming_them(
    staff_client, settings, names, message
):
    response = _post_archive(staff_client, _zip_with(names))
    assert response.status_code == 200
    assert message in response.content, response.content[-2000:]
    _assert_nothing_written(settings)


def test_an_archive_naming_a_file_twice_is_refused():
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as bundle:
        bundle.writestr("upload/a.bvh", b"one")
        with pytest.warns(UserWarning, match="Duplicate name"):
            bundle.writestr("upload/a.bvh", b"two")
    buffer.seek(0)
    with pytest.raises(UploadError, match="holds this file twice"):
        upload_extract_zip(buffer, Path("/nonexistent"), max_bytes=2**20)


def test_a_folder_upload_with_a_file_where_a_folder_is_needed_is_refused(staff_client, settings):
    uploads = [SimpleUploadedFile("foo", b"x"), SimpleUploadedFile("bar.txt", b"y")]
    response = staff_client.post(
        reverse("annotator:take_upload"),
        {
            "project": "web",
            "kind": "semantic",
            "files": uploads,
            "paths": json.dumps(["takes/foo", "takes/foo/bar.txt"]),
        },
    )
    assert response.status_code == 200
    assert b"needs a folder of that name" in response.content
    _assert_nothing_written(settings)


_name_part = st.one_of(
    st.sampled_from(["a", "foo", "sem", "x.bvh", ".", "..", "", "C:", "con", "\u00e9" * 130]),
    st.text(alphabet=st.characters(codec="utf-8", exclude_characters="/"), min_size=1, max_size=8),
    st.integers(200, 300).map(lambda n: "n" * n),
)
_entry_name = st.lists(_name_part, min_size=1, max_size=40).map("/".join)


@pytest.mark.slow
@FUZZ_UPLOADS
@given(names=st.lists(_entry_name, max_size=6))
def test_any_archive_names_are_stored_safely_or_refused_whole(staff_client, settings, names):
    """Archive-name fuzzing: no 500; accepted entries land inside the upload folder, else nothing."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as bundle, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # duplicate names are part of the fuzz
        for name in names:
            bundle.writestr(name, b"x")
    response = _post_archive(staff_client, buffer.getvalue())
    uploads = Path(settings.VAR_DIR) / "uploads"
    if response.status_code == 302:
        written = [p for p in uploads.rglob("*") if p.is_file()]
        assert written and all(uploads in p.resolve().parents for p in written)
        shutil.rmtree(uploads)
        ImportJob.objects.all().delete()
        AnnotationProject.objects.all().delete()
    else:
        assert response.status_code == 200, response.status_code
        assert b"errorlist" in response.content
        _assert_nothing_written(settings)
