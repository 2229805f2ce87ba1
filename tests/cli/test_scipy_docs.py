"""pipelines.cli._scipy_docs: in a fitting ``ptoid`` command SciPy keeps its docstrings as
they are instead of rewriting them at import (0.5 s of a fit)."""

from __future__ import annotations

import pytest
from _fresh import fresh_python
from scipy._lib import _array_api

pytestmark = pytest.mark.skipif(
    not hasattr(_array_api, "xp_capabilities"),
    reason="this SciPy does not rewrite docstrings at import (before 1.16)")


CHECK = """
    import sys
    from pipelines.cli._scipy_docs import keep_scipy_docstrings
    did = keep_scipy_docstrings()
    import scipy.stats, scipy.optimize
    from scipy._lib import _array_api
    doc = scipy.stats.zscore.__doc__ or ""
    tagged = len(_array_api.xp_capabilities_table)
    print(did, "Array API Standard Support" in doc, "Compute the z score" in doc,
          "Examples" in doc, tagged > 100, keep_scipy_docstrings())
"""


def test_docstrings_kept_and_functions_still_tagged():
    # kept: the function's own text, no backend table; the capability table is still
    # filled (SciPy's tests and dispatch read it); a second call sees scipy.stats imported
    assert fresh_python(CHECK) == "True False True True True False"


def test_scipys_own_behaviour_on_request():
    assert fresh_python(CHECK, {"PTOID_SCIPY_DOCS": "1"}) == "False True True True True False"


def test_the_library_does_not_touch_scipy():
    out = fresh_python("""
        import ident.fit, pipelines.analyse, scipy.stats
        print("Array API Standard Support" in (scipy.stats.zscore.__doc__ or ""))
    """)
    assert out == "True"
