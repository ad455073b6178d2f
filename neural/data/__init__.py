"""Data of the neural pathways: NatSGLD tasks, samples, phrasing, gestures, demonstrations,
the kitchen dataset, loaders, preprocessing, embeddings and the NatSGLD / nl2ltl loaders."""
