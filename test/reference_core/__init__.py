"""
The straightforward SMNAC core the fast one is checked against (issue 9: a fast core).

Copies of ``smnac_ros/core/smnac.py``, ``rbf.py`` and ``filters.py`` as they were before the
fast core, imported by ``test/test_fast_core.py``; not part of the package.
"""
