"""The studies: the paper's reproduction, the realism and robust studies, law comparisons, the
speed-gradient design check, and their tables and figures."""
