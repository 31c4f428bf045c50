"""numba's cache of adaptcomp's kernels: in adaptcomp's own folder, whatever the environment says.

numba chooses where the machine code of a ``cache=True`` function goes by a list of locators,
and the first is ``NUMBA_CACHE_DIR``'s (``numba.core.config.CACHE_DIR``) when that is set;
``NUMBA_CACHE_LOCATOR_CLASSES`` replaces the list.  Either would put the pickles of adaptcomp's
kernels outside its private cache folder (mode 0700) and its checksums, where anybody who can
write that folder can plant code.  The locator here comes first: a function of a kernel module
(``adaptcomp_kernel_<hash>``, loaded by :func:`adaptcomp.engine.kernel` from the cache folder)
is cached in that folder's ``__pycache__``, always; every other function is placed by numba as
before (a user's own NUMBA_CACHE_DIR still holds the user's own functions).
"""

from __future__ import annotations

import contextlib
import os
import threading

__all__ = ["own_cache"]

MODULE_PREFIX = "adaptcomp_kernel_"  # the name engine.kernel gives a kernel module
_LOCK = threading.Lock()
_INSTALLED: list = []


def _locator():
    """The locator class of adaptcomp's kernels, made once (numba is imported only when a kernel loads)."""
    if _INSTALLED:
        return _INSTALLED[0]
    from numba.core import caching

    in_tree = getattr(caching, "InTreeCacheLocator", None) or caching._InTreeCacheLocator

    class KernelCacheLocator(in_tree):
        """A kernel module's functions: cached beside it, in adaptcomp's folder (never numba's choice)."""

        @classmethod
        def from_function(cls, py_func, py_file):
            if not getattr(py_func, "__module__", "").startswith(MODULE_PREFIX) or not os.path.isfile(py_file):
                return None  # not adaptcomp's: numba's other locators decide
            return cls(py_func, py_file)  # its __pycache__ was made private by engine.cache_dir; no fallback

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    impl._locator_classes = [KernelCacheLocator, *impl._locator_classes]
    _INSTALLED.append(KernelCacheLocator)
    return KernelCacheLocator


@contextlib.contextmanager
def own_cache():
    """While a kernel module is executed (its functions decorated, their caches located): adaptcomp's locator
    first, and a ``NUMBA_CACHE_LOCATOR_CLASSES`` list of the environment set aside."""
    from numba.core import config

    with _LOCK:
        _locator()
        saved = config.CACHE_LOCATOR_CLASSES
        config.CACHE_LOCATOR_CLASSES = ""  # the environment's list would skip adaptcomp's locator
        try:
            yield
        finally:
            config.CACHE_LOCATOR_CLASSES = saved
