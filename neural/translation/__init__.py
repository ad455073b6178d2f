"""ltlkit.neural.translation: open-vocabulary instruction→LTL (:func:`ltlkit.translate`).

- :mod:`.data`: lifted pairs (embedded Lang2LTL set, kitchen templates), augmentation, names;
- :mod:`.model`: the lifted seq2seq transformer and the referring-expression tagger;
- :mod:`.train`: ``ltlkit train translator`` and the cached default model;
- :mod:`.pipeline`: recognition, grounding, constrained translation, substitution.
"""
