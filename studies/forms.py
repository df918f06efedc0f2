"""Forms of the study pages: staff set-up and the participant's demographics."""

from __future__ import annotations

from django import forms
from django.conf import settings

from annotator.models import AnnotationProject, Take
from core_model.stats import power
from runs.models import ModelRun
from studies.models import Participant, Question, Stimulus, Study


class StudyForm(forms.ModelForm):
    class Meta:
        model = Study
        fields = [
            "slug",
            "title",
            "instructions",
            "consent_text",
            "clips_per_participant",
            "attention_checks",
            "max_attention_failures",
            "max_fast_plays",
            "completion_code",
            "screened_out_code",
            "redirect_url",
            "lease_minutes",
            "label_project",
        ]
        widgets = {
            "instructions": forms.Textarea(attrs={"rows": 5}),
            "consent_text": forms.Textarea(attrs={"rows": 5}),
        }

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.fields["label_project"].queryset = AnnotationProject.objects.filter(
            kind=AnnotationProject.Kind.SEMANTIC
        )


class QuestionForm(forms.Form):
    key = forms.SlugField(max_length=50, help_text="e.g. human_likeness")
    prompt = forms.CharField(max_length=500)
    points = forms.TypedChoiceField(choices=Question.Points.choices, coerce=int, initial=5)
    anchors = forms.CharField(
        required=False,
        help_text="Labels separated by '|': one per point, or the lowest and the highest.",
    )
    audio = forms.BooleanField(required=False, initial=True, help_text="Play with sound.")

    def clean_anchors(self) -> list[str]:
        text = self.cleaned_data["anchors"].strip()
        return [part.strip() for part in text.split("|")] if text else []


class StimulusForm(forms.Form):
    method = forms.CharField(
        max_length=100, required=False, help_text="Label in the analysis; default: the kind."
    )
    kind = forms.ChoiceField(choices=Stimulus.Kind.choices)
    take = forms.ModelChoiceField(queryset=Take.objects.order_by("stem"), to_field_name="stem")
    start = forms.FloatField(min_value=0, help_text="Seconds into the take.")
    end = forms.FloatField(min_value=0)
    bvh = forms.FileField(
        required=False,
        help_text="Generated: a BVH of the whole take. Uploaded BVH: one of the window. "
        "Video: optional, for its metrics.",
    )
    video = forms.FileField(required=False, help_text="Video: .mp4, .webm, .mov or .m4v.")
    motion_take = forms.ModelChoiceField(
        queryset=Take.objects.order_by("stem"),
        to_field_name="stem",
        required=False,
        help_text="Mismatched: whose motion to show (default: the next take).",
    )
    sigma = forms.FloatField(
        required=False, min_value=0.01, help_text="Noisy: noise in degrees (default 5)."
    )
    model_run = forms.ModelChoiceField(
        queryset=ModelRun.objects.filter(status=ModelRun.Status.DONE),
        required=False,
        help_text="Generated: a finished model run generates the take (instead of a BVH upload).",
    )

    def clean(self):
        cleaned = super().clean()
        kind = cleaned.get("kind")
        needs_bvh = (Stimulus.Kind.GENERATED, Stimulus.Kind.UPLOADED_BVH)
        from_run = kind == Stimulus.Kind.GENERATED and cleaned.get("model_run")
        if kind in needs_bvh and not cleaned.get("bvh") and not from_run:
            self.add_error("bvh", "this kind needs a BVH file (or, generated, a model run)")
        if kind == Stimulus.Kind.VIDEO and not cleaned.get("video"):
            self.add_error("video", "a video stimulus needs its video file")
        limit = settings.GESTURELAB_MAX_UPLOAD_BYTES
        for name in ("bvh", "video"):
            upload = cleaned.get(name)
            if upload is not None and upload.size > limit:
                self.add_error(name, f"files up to {limit // 2**20} MiB are accepted")
        return cleaned


class DemographicsForm(forms.Form):
    age_range = forms.ChoiceField(
        label="Your age", choices=Participant.AgeRange.choices, widget=forms.RadioSelect
    )
    gender = forms.ChoiceField(
        label="Your gender", choices=Participant.Gender.choices, widget=forms.RadioSelect
    )
    first_language = forms.CharField(label="Your first language", max_length=100)


class PowerForm(forms.Form):
    """The study planner's assumptions and budget (the page's GET form; study_power binds it too)."""

    SOURCES = (
        ("assumed", "Assumed effects (below)"),
        ("pilot", "The study's ratings so far (a pilot), the fields below where it has too few"),
    )

    question = forms.ChoiceField(help_text="The analysis tests each question on its own.")
    source = forms.ChoiceField(choices=SOURCES, initial="assumed", widget=forms.RadioSelect)
    effect_size = forms.FloatField(
        initial=power.DEFAULT_EFFECT_SIZE,
        help_text="Used when no mean is given: adjacent methods (in the order above) differ by "
        "this many rating SDs, √(rater² + clip² + residual²), around the scale's centre.",
    )
    rater_sd = forms.FloatField(
        initial=power.DEFAULT_RATER_SD,
        min_value=0,
        label="Between-participant SD",
        help_text="How much participants' own levels differ (scale points).",
    )
    clip_sd = forms.FloatField(
        initial=power.DEFAULT_CLIP_SD,
        min_value=0,
        label="Between-clip SD",
        help_text="How much clips of one method differ (scale points).",
    )
    residual_sd = forms.FloatField(
        initial=power.DEFAULT_RESIDUAL_SD,
        min_value=0,
        label="Residual SD",
        help_text="The rest: one participant's rating of one clip (scale points).",
    )
    rho_srgr = forms.FloatField(
        initial=power.DEFAULT_RHO_SRGR,
        min_value=-0.99,
        max_value=0.99,
        label="Correlation of clip quality with SRGR",
    )
    rho_l1div = forms.FloatField(
        initial=power.DEFAULT_RHO_L1DIV,
        min_value=-0.99,
        max_value=0.99,
        label="Correlation of clip quality with L1 diversity",
    )
    rho_srgr_l1div = forms.FloatField(
        initial=power.DEFAULT_RHO_SRGR_L1DIV,
        min_value=-0.99,
        max_value=0.99,
        label="Correlation of SRGR with L1 diversity",
    )
    participants = forms.CharField(
        initial=", ".join(str(n) for n in power.DEFAULT_PARTICIPANTS),
        label="Participants to simulate",
        help_text="Numbers of participants analysed, separated by commas.",
    )
    simulations = forms.IntegerField(
        initial=500, min_value=10, help_text="Simulated studies per number of participants."
    )
    seed = forms.IntegerField(initial=0, min_value=0)
    alpha = forms.FloatField(initial=power.ALPHA, min_value=0.001, max_value=0.2, label="α")
    excluded_share = forms.FloatField(
        initial=0.0,
        min_value=0,
        max_value=0.9,
        label="Share excluded",
        help_text="Expected share of participants excluded by attention checks (for the "
        "'recruit' column).",
    )

    MAX_POINTS = 12

    def __init__(self, *args, study: Study, budget: int | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.budget = budget
        self.questions = list(study.questions.order_by("order", "pk"))
        self.fields["question"].choices = [
            (q.key, f"{q.key} ({q.points} points)") for q in self.questions
        ]
        self.methods = sorted(set(study.stimuli.values_list("method", flat=True)))
        self.mean_fields = []
        for i, method in enumerate(self.methods):
            name = f"mean_{i}"
            self.fields[name] = forms.FloatField(
                required=False, label=f"Mean rating: {method}", help_text="scale points"
            )
            self.mean_fields.append(name)
        self.order_fields(["question", "source", *self.mean_fields, "effect_size"])

    @classmethod
    def defaults(cls, study: Study) -> dict[str, str]:
        """Return the form's initial values as the strings a GET would carry."""
        form = cls(study=study)
        data = {
            name: str(field.initial)
            for name, field in form.fields.items()
            if field.initial is not None
        }
        if form.questions:
            data["question"] = form.questions[0].key
        return data

    def clean_participants(self) -> list[int]:
        try:
            grid = sorted({int(part) for part in self.cleaned_data["participants"].split(",")})
        except ValueError:
            raise forms.ValidationError(
                "whole numbers separated by commas, e.g. 10, 20, 40"
            ) from None
        if not grid or grid[0] < 2:
            raise forms.ValidationError("every number of participants must be at least 2")
        if len(grid) > self.MAX_POINTS:
            raise forms.ValidationError(f"at most {self.MAX_POINTS} numbers")
        return grid

    def clean(self):
        cleaned = super().clean()
        given = [cleaned.get(name) for name in self.mean_fields]
        if any(v is not None for v in given) and any(v is None for v in given):
            raise forms.ValidationError("give a mean rating for every method, or none")
        grid, simulations = cleaned.get("participants"), cleaned.get("simulations")
        if self.budget is not None and grid and simulations:
            cost = simulations * sum(grid)
            if cost > self.budget:
                raise forms.ValidationError(
                    f"{simulations} simulations × {sum(grid)} participants = {cost:,} simulated "
                    f"participants, more than this page simulates per request ({self.budget:,}); "
                    "use fewer, or `manage.py study_power` for more"
                )
        return cleaned

    def plan_options(self) -> dict:
        """Return the keyword arguments of studies.planning.study_power."""
        data = self.cleaned_data
        means = [data[name] for name in self.mean_fields]
        return {
            "question": data["question"],
            "source": data["source"],
            "method_means": means if all(v is not None for v in means) else None,
            **{
                name: data[name]
                for name in (
                    "effect_size",
                    "rater_sd",
                    "clip_sd",
                    "residual_sd",
                    "rho_srgr",
                    "rho_l1div",
                    "rho_srgr_l1div",
                    "participants",
                    "simulations",
                    "seed",
                    "alpha",
                    "excluded_share",
                )
            },
        }
