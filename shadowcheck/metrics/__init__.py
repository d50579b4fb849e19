"""Pure numpy / scikit-image metrics. No renderer imports here."""
