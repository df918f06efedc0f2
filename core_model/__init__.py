"""GestureLab's numeric core: BEAT formats, skeleton, metrics and the CaMN model.

Nothing in this package imports Django except the small ``runs`` app;
torch is imported only inside the model, training and generation modules.
"""
