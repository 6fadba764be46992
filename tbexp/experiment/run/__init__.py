"""The run core: a config prepared into a study (:mod:`.study`), one test within its timeout
(:mod:`.execute`), the process pool (:mod:`.pool`), the model curves (:mod:`.curves`) and one
case over its grid (:mod:`.runner`). Imports :mod:`..config` and :mod:`..cache`."""
