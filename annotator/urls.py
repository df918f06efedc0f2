from django.urls import path

from annotator import views

app_name = "annotator"

urlpatterns = [
    path("", views.home, name="home"),
    path("projects/<slug:slug>/", views.project_detail, name="project_detail"),
    path("projects/<slug:slug>/progress/", views.project_progress_page, name="project_progress"),
    path("projects/<slug:slug>/invite/", views.raters_invite_view, name="raters_invite"),
    path("projects/<slug:slug>/gold/<id:take_id>/", views.gold_start, name="gold_start"),
    path("projects/<slug:slug>/agreement/", views.project_agreement, name="project_agreement"),
    path("projects/<slug:slug>/agreement/<str:stem>/", views.take_agreement, name="take_agreement"),
    path("projects/<slug:slug>/labels.zip", views.labels_download, name="labels_download"),
    path("work/<slug:slug>/", views.work, name="work"),
    path("annotate/<id:assignment_id>/", views.tool, name="tool"),
    path(
        "assignments/<id:assignment_id>/<str:action>/",
        views.assignment_action,
        name="assignment_action",
    ),
    path("join/<str:token>/", views.join, name="join"),
    path("takes/<id:take_id>/files/<str:kind>/", views.take_file, name="take_file"),
    path("import/", views.take_upload, name="take_upload"),
    path("import/<id:job_id>/", views.import_job, name="import_job"),
    path("import/<id:job_id>/recover/", views.import_job_recover, name="import_job_recover"),
]
