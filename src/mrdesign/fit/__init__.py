"""Identification of Bouc–Wen damper parameters from measured or virtual tests (``mrdesign fit``)."""
