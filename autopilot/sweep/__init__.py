"""Robustness studies: many flights from one study file, on this machine or a Dask cluster.

:mod:`.study` reads and checks the file, :mod:`.quantities` and :mod:`.metrics` are the
tables of what can vary and what is measured, :mod:`.flights` flies a chunk,
:mod:`.engines` runs chunks locally or on Dask, :mod:`.report` writes the results.
"""
