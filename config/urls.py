"""URL routes: the annotator app at the root, auth views (throttled), the admin."""

from django.contrib import admin
from django.contrib.auth import views as auth_views
from django.urls import include, path

from common.converters import converters_register

# Before the apps' URLconfs are imported below: their routes use <id:…>.
converters_register()

from annotator.api import api  # noqa: E402
from common.login import login_throttled  # noqa: E402

urlpatterns = [
    path("login/", login_throttled(auth_views.LoginView.as_view()), name="login"),
    # The admin's own login form, behind the same limits (staff pages send people there).
    path("admin/login/", login_throttled(admin.site.login), name="admin_login"),
    path("logout/", auth_views.LogoutView.as_view(), name="logout"),
    path("admin/", admin.site.urls),
    path("api/", api.urls),
    path("", include("studies.urls")),
    path("", include("runs.urls")),
    path("", include("annotator.urls")),
]

handler500 = "common.busy.server_error"
