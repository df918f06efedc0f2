"""Model runs' pages, under runs/ (config/urls.py)."""

from django.urls import path

from runs import views

app_name = "runs"

urlpatterns = [
    path("projects/<slug:slug>/", views.run_list, name="run_list"),
    path("<id:run_id>/", views.run_detail, name="run_detail"),
    path("<id:run_id>/progress.json", views.run_progress, name="run_progress"),
    path("<id:run_id>/activate/", views.run_activate, name="run_activate"),
    path("<id:run_id>/recover/", views.run_recover, name="run_recover"),
    path("<id:run_id>/evaluate-last/", views.run_evaluate_last, name="run_evaluate_last"),
    path(
        "<id:run_id>/checkpoints/<slug:which>.pt",
        views.run_checkpoint,
        name="run_checkpoint",
    ),
    path(
        "<id:run_id>/test/<slug:which>/<str:stem>.bvh",
        views.run_test_take,
        name="run_test_take",
    ),
]
