"""What ptoid makes of recordings: :mod:`.report` (one recording's HTML report folder),
:mod:`.batch` (many recordings, locally or on Dask, with a summary) and :mod:`.regress`
(committed recordings against their truth or stored baselines)."""
