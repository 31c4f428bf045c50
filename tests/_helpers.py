import numpy as np


def crossings(x):
    """How many times a recorded signal changes sign."""
    s = np.sign(x)
    s = s[s != 0]
    return int(np.sum(s[1:] != s[:-1]))
