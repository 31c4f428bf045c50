"""The kernel: from the assembled loop to compiled code that runs it.

``loop`` assembles the parts into one closed loop; ``program`` is the sampled-data controller
as one program of named stages; ``codegen`` prints both into the numba template
(``kernel_template.py``), ``cbackend`` translates that into C (``kernel_template.c``), ``engine``
compiles, caches and runs it; ``integrators`` are the methods as Butcher tableaus, ``metrics``
what a batch accumulates, and ``batch`` runs many runs at once.
"""
