"""What persists between runs: the result cache (:mod:`.results`), the fingerprints in its
keys (:mod:`.fingerprint`), the rerun memo (:mod:`.memo`, :mod:`.memo_key`) and the per-job
locks and process signals (:mod:`.locks`). Imports nothing else of :mod:`tbexp.experiment`."""
