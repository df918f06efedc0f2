"""Staff pages under studies/ and a study's public start link (participants' pages: participant_urls)."""

from django.urls import path

from studies import participant_views, views

app_name = "studies"

urlpatterns = [
    path("", views.study_list, name="list"),
    path("new/", views.study_new, name="new"),
    path("<slug:slug>/", views.study_detail, name="detail"),
    path("<slug:slug>/questions/add/", views.question_add_page, name="question_add"),
    path("<slug:slug>/stimuli/add/", views.stimulus_add, name="stimulus_add"),
    path(
        "<slug:slug>/stimuli/<id:stimulus_id>/",
        views.stimulus_preview,
        name="stimulus_preview",
    ),
    path(
        "<slug:slug>/stimuli/<id:stimulus_id>/<str:kind>/",
        views.stimulus_media,
        name="stimulus_media",
    ),
    path(
        "<slug:slug>/generations/<id:generation_id>/remove/",
        views.stimulus_generation_remove_view,
        name="stimulus_generation_remove",
    ),
    path("<slug:slug>/status/<str:action>/", views.study_status, name="status"),
    path("<slug:slug>/analysis/", views.study_analysis_page, name="analysis"),
    path("<slug:slug>/plan/", views.study_plan, name="plan"),
    path("<slug:slug>/ratings.csv", views.study_export, name="export"),
    path("<slug:slug>/start/", participant_views.start, name="start"),
]
