"""Cross-validation of cbkit against Pinocchio (installed as ``cbkit.validation``)."""
