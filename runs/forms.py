from django import forms

from annotator.models import AnnotationProject
from runs.models import ModelRun


class ModelRunForm(forms.Form):
    config = forms.ChoiceField(choices=ModelRun.Config.choices, initial="tiny")
    start = forms.ChoiceField(
        choices=[("scratch", "From scratch"), ("fine_tune", "Fine-tune the active run")],
        initial="scratch",
    )
    epochs = forms.IntegerField(min_value=1, max_value=10000, required=False)
    emotion_project = forms.ModelChoiceField(
        queryset=AnnotationProject.objects.none(),
        required=False,
        help_text="Emotion labels to train with (optional).",
    )

    def __init__(self, *args, project, **kwargs):
        super().__init__(*args, **kwargs)
        self.fields["emotion_project"].queryset = AnnotationProject.objects.filter(
            kind=AnnotationProject.Kind.EMOTION, takes__in=project.takes.all()
        ).distinct()
