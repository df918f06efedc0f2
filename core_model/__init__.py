"""GestureLab's numeric core: BEAT formats, skeleton, label fusion and agreement, study
statistics, SVG plots, metrics and the CaMN model.

Nothing in this package imports Django or any of the apps (checked by the import contracts in
pyproject.toml); torch is imported only inside the model, training and generation modules.
"""
