"""Imported last by tacdata's forkserver, after the modules its workers need.

Workers fork from the forkserver and share its memory copy-on-write. Freezing the objects
imported so far moves them out of the cyclic collector's reach, so a worker's collections do
not touch (and so copy) every page of the imported libraries. The malloc tuning of
:mod:`tacdata.malloc` is applied here too, so that every worker inherits it, and every worker
forked from here dies with the forkserver (:mod:`tacdata.executor.lifeline`).
"""

from __future__ import annotations

import gc

from tacdata.executor.lifeline import bind_forkserver
from tacdata.malloc import keep_freed_memory

keep_freed_memory()
bind_forkserver()
gc.freeze()
