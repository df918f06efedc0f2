"""Participants' pages under s/<token>/ (no account needed: the token is the key)."""

from django.urls import path

from studies import participant_views

app_name = "participate"

urlpatterns = [
    path("<str:token>/", participant_views.resume, name="resume"),
    path("<str:token>/consent/", participant_views.consent, name="consent"),
    path("<str:token>/instructions/", participant_views.instructions, name="instructions"),
    path("<str:token>/about-you/", participant_views.demographics, name="demographics"),
    path("<str:token>/clip/<id:seq>/", participant_views.trial, name="trial"),
    path("<str:token>/clip/<id:seq>/played/", participant_views.trial_played, name="trial_played"),
    path(
        "<str:token>/clip/<id:seq>/media/<str:kind>/",
        participant_views.trial_media,
        name="trial_media",
    ),
    path("<str:token>/done/", participant_views.done, name="done"),
]
