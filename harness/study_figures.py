def study_figures(store, out):
    return []
