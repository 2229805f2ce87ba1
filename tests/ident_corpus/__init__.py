"""Independent validation corpus for ``ident.fit`` (issue 9, item 1).

Recordings made without ptoid's simulator, writers or sensor models: truth from
:mod:`.reference` (solve_ivp / closed-form LTI solutions), sensors and files from
:mod:`.sensors` (python-can and mcap writers), cases from :mod:`.cases`. Build with
``python -m tests.ident_corpus.generate OUTDIR``, score with ``python -m
tests.ident_corpus.score``; the acceptance test is ``test_corpus.py``.
"""
