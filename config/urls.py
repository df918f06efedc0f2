"""URL routes: each app under its own prefix, the one JSON API, auth views (throttled), the admin.

The annotation tool under annotation/, model runs under runs/, studies' staff pages under
studies/ (with the public start link), participants' pages under s/<token>/; / is the
annotation home.
"""

from django.contrib import admin
from django.contrib.auth import views as auth_views
from django.urls import include, path
from django.views.generic import RedirectView

from common.converters import converters_register

# Before the apps' URLconfs are imported below: their routes use <id:…>.
converters_register()

from common.login import login_throttled  # noqa: E402
from config.api import api  # noqa: E402

urlpatterns = [
    path("", RedirectView.as_view(pattern_name="annotator:home"), name="root"),
    path("login/", login_throttled(auth_views.LoginView.as_view()), name="login"),
    # The admin's own login form, behind the same limits (staff pages send people there).
    path("admin/login/", login_throttled(admin.site.login), name="admin_login"),
    path("logout/", auth_views.LogoutView.as_view(), name="logout"),
    path("admin/", admin.site.urls),
    path("api/", api.urls),
    path("annotation/", include("annotator.urls")),
    # Join links handed out before the annotator moved under annotation/ keep working.
    path(
        "join/<str:token>/",
        RedirectView.as_view(pattern_name="annotator:join", query_string=True, permanent=True),
        name="join_before_annotation_prefix",
    ),
    path("runs/", include("runs.urls")),
    path("studies/", include("studies.urls")),
    path("s/", include("studies.participant_urls")),
]

handler500 = "common.busy.server_error"
