"""Staff pages under studies/, participant pages under s/<token>/ (no account needed)."""

from django.urls import path

from studies import participant_views, views

app_name = "studies"

urlpatterns = [
    path("studies/", views.study_list, name="list"),
    path("studies/new/", views.study_new, name="new"),
    path("studies/<slug:slug>/", views.study_detail, name="detail"),
    path("studies/<slug:slug>/questions/add/", views.question_add, name="question_add"),
    path("studies/<slug:slug>/stimuli/add/", views.stimulus_add, name="stimulus_add"),
    path(
        "studies/<slug:slug>/stimuli/<id:stimulus_id>/",
        views.stimulus_preview,
        name="stimulus_preview",
    ),
    path(
        "studies/<slug:slug>/stimuli/<id:stimulus_id>/<str:kind>/",
        views.stimulus_media,
        name="stimulus_media",
    ),
    path(
        "studies/<slug:slug>/generations/<id:generation_id>/remove/",
        views.stimulus_generation_remove,
        name="stimulus_generation_remove",
    ),
    path("studies/<slug:slug>/status/<str:action>/", views.study_status, name="status"),
    path("studies/<slug:slug>/analysis/", views.study_analysis_page, name="analysis"),
    path("studies/<slug:slug>/plan/", views.study_plan, name="plan"),
    path("studies/<slug:slug>/ratings.csv", views.study_export, name="export"),
    path("studies/<slug:slug>/start/", participant_views.start, name="start"),
    path("s/<str:token>/", participant_views.resume, name="resume"),
    path("s/<str:token>/consent/", participant_views.consent, name="consent"),
    path("s/<str:token>/instructions/", participant_views.instructions, name="instructions"),
    path("s/<str:token>/about-you/", participant_views.demographics, name="demographics"),
    path("s/<str:token>/clip/<id:seq>/", participant_views.trial, name="trial"),
    path(
        "s/<str:token>/clip/<id:seq>/played/", participant_views.trial_played, name="trial_played"
    ),
    path(
        "s/<str:token>/clip/<id:seq>/media/<str:kind>/",
        participant_views.trial_media,
        name="trial_media",
    ),
    path("s/<str:token>/done/", participant_views.done, name="done"),
]
