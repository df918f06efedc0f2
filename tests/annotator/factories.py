"""Small builders for annotation tests, going through the real services."""

from __future__ import annotations

import uuid

from django.contrib.auth import get_user_model

from annotator.models import AnnotationProject
from annotator.services import project_annotators_add, project_get_or_create, takes_import_dir
from annotator.services.segments import SegmentData, segment_put


def make_project(demo_dir, *, slug="p", kind="semantic", **settings) -> AnnotationProject:
    project, _ = project_get_or_create(slug=slug, kind=kind)
    takes_import_dir(root=demo_dir, project=project)
    for name, value in settings.items():
        setattr(project, name, value)
    project.save()
    return project


def make_rater(name: str, project: AnnotationProject | None = None, *, staff: bool = False):
    user = get_user_model().objects.create_user(name, password="pw", is_staff=staff)
    if project is not None:
        project_annotators_add(project=project, users=[user])
    return user


def put_segment(assignment, user, *, start, end, version=0, segment_id=None, **fields):
    """Return a segment written through segment_put (new when version is 0)."""
    return segment_put(
        assignment_id=assignment.pk,
        user=user,
        segment_id=segment_id or uuid.uuid4(),
        base_version=version,
        data=SegmentData(start=start, end=end, **fields),
    )


def import_rater_labels(project, demo_dir, raters=("rater_a", "rater_b")) -> None:
    """Import the demo raters' sem/emo files into the project, as `import_labels` does."""
    import io

    from django.core.management import call_command

    for rater in raters:
        call_command(
            "import_labels",
            project.slug,
            str(demo_dir / "raters" / rater),
            rater=rater,
            stdout=io.StringIO(),
        )
